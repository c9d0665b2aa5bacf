"""The assembled PC&STSM system as one FMU, ``QuadrotorTracking.fmu`` in the FMU folder: fmpy's
container FMU around the block FMUs, built from the same SSP system file the master reads; and
``QuadrotorTracking3.fmu``, an FMI 3.0 container around the FMI 3.0 block FMUs
(``pcstsm-fmi3.ssd``), the same numbers bit for bit.

The container's doStep copies each connection (get from the source FMU, set into the
destination) in the order of its configuration, then steps every component. With our
feedthrough controllers that computes their outputs from the inputs just set, so listing the
connections in causal order of their sources makes the container run exactly our Gauss-Seidel
schedule (:mod:`quadtrack.orchestration.cosim.schedule`); tests/fmus/test_master.py holds the two
to 1e-9.

Parameters of the container are the blocks' parameters, named ``Component.parameter``
(``QuadrotorPlant.m``), with the system's values as start values; outputs are every block
output under its contract name.

Platforms: fmpy ships its container library for linux64, win64 and darwin64, but the FMU runs
only where every component has a binary too, so the assembled FMU keeps the container library
of those platforms alone (:func:`common_platforms`): ``fmpy info`` lists what it can run on.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import attrs
import fmpy
from fmpy.container_fmu.cli import create_container_fmu
from fmpy.container_fmu.config import Component as CComponent
from fmpy.container_fmu.config import Configuration
from fmpy.container_fmu.config import Connection as CConnection
from fmpy.model_description import (
    CoSimulation,
    DefaultExperiment,
    ModelDescription,
    ModelVariable,
    Unit,
    Unknown,
)

from quadtrack.contract.errors import RunError, UsageError
from quadtrack.fmus.native.build import digest_guid
from quadtrack.fmus.reproducible import read_members, write_archive
from quadtrack.paths import BUILD_DIR

from ..cosim import System
from ..fmi import to_fmi

NAME = "QuadrotorTracking"
DEFAULT_OUT = BUILD_DIR / f"{NAME}.fmu"
#: the FMI 3.0 container, of pcstsm-fmi3.ssd (every component an FMI 3.0 FMU)
NAME3 = "QuadrotorTracking3"
#: what fmpy 0.3's create_container_fmu packs by mistake: it zips its folder into an archive
#: inside that same folder, so the FMU held a part of itself (read by nothing; its bytes
#: differed from build to build)
STRAY_MEMBER = "Container.zip"
#: the instantiation token the container is packed with, then replaced by its digest (sealed)
TOKEN_PLACEHOLDER = "{00000000-0000-0000-0000-000000000000}"


class NoCommonPlatform(RunError):
    """The components of a system have no binary platform in common: no container can run."""


def common_platforms(paths) -> list[str]:
    """The binary platforms (``linux64``, ``win64``, ...) every FMU of ``paths`` (archives or
    folders) has a binary for, sorted; sources (``c-code``) do not count."""
    sets = [set(fmpy.supported_platforms(str(p))) - {"c-code"} for p in paths]
    return sorted(set.intersection(*sets)) if sets else []


#: the platform folder names of FMI 3.0 and their FMI 2.0 names, as fmpy's
#: ``supported_platforms`` reports them (for FMI 3.0 FMUs too) and its container writes them
FMI3_PLATFORMS = {"x86_64-linux": "linux64", "x86_64-windows": "win64",
                  "x86_64-darwin": "darwin64", "aarch64-darwin": "darwin64"}


def keep_platforms(fmu: Path, platforms) -> None:
    """Rewrite the archive ``fmu`` without its own ``binaries/<platform>/`` of any platform not
    in ``platforms`` (FMI 2.0 names; an FMI 3.0 folder counts by its FMI 2.0 name, see
    :data:`FMI3_PLATFORMS`; the components' binaries under ``resources/`` are theirs) and
    without :data:`STRAY_MEMBER`, reproducibly, its token :func:`sealed`."""
    keep = set(platforms) | {f3 for f3, f2 in FMI3_PLATFORMS.items() if f2 in platforms}
    part = fmu.with_name(fmu.name + ".part")
    members = []
    for name, data in read_members(fmu):
        parts = name.split("/")
        if parts[0] == "binaries" and len(parts) > 1 and parts[1] and parts[1] not in keep:
            continue
        if name == STRAY_MEMBER:
            continue
        members.append((name, data))
    write_archive(part, sealed(members))  # fixed times and order: fmus/reproducible.py
    part.replace(fmu)


def sealed(members) -> list[tuple[str, bytes]]:
    """The container's ``members`` ((name, bytes)) with :data:`TOKEN_PLACEHOLDER` replaced,
    in modelDescription.xml and fmpy's resources/container.json (the two places fmpy writes
    it), by the digest of every member as it is (fmus/native/build.py digest_guid, the rule
    of every FMU we build): the same components and configuration, the same token."""
    token = digest_guid(b"%s\0%s\0" % (name.encode(), data) for name, data in sorted(members))
    holders = ("modelDescription.xml", "resources/container.json")
    return [(name, data.replace(TOKEN_PLACEHOLDER.encode(), token.encode())
             if name in holders else data) for name, data in members]


def _values(system: System, comp, v: ModelVariable):
    given = system.components[comp.name].parameters.get(v.name)
    if given is None:
        return v.start
    return repr(to_fmi(v, given))


def build_container(system: System, out: Path = DEFAULT_OUT, step: float = 1e-3,
                    stop_time: float = 20.0, name: str = NAME,
                    description: str | None = None) -> Path:
    """Write the container FMU of ``system`` to ``out`` (model name ``name``), with the
    container library of the components' common platforms only; returns its path. An FMI 3.0
    container when every component is an FMI 3.0 FMU (fmpy's container runs either version's
    components), else FMI 2.0."""
    clocked = [n for n, c in system.components.items() if c.fmu.clocks]
    if clocked:  # fmpy 0.3.32's container instantiates them without event mode, then aborts
        raise UsageError(f"{name}: {', '.join(clocked)} have clocks; fmpy's container cannot "
                         "tick them (it has no event mode, and aborts the process on such a "
                         "component): assemble their unclocked FMUs (<Block>C3.fmu)")
    fmi3 = all(c.fmu.api.version == "3.0" for c in system.components.values())
    real, integer = ("Float64", "Int32") if fmi3 else ("Real", "Integer")
    components = {}
    for cname in system.order:  # (not `name`: that is the container's model name)
        c = system.components[cname]
        components[cname] = CComponent(name=cname, filename=c.fmu.path,
                                       modelDescription=c.fmu.md)
    variables = [ModelVariable(type=real, variability="continuous", causality="independent",
                               name="time", description="simulation time",
                               unit="s" if fmi3 else None)]
    mappings = {}
    outputs = []
    # an output two components have (a sensed system's target_*) is named Component.variable,
    # as in the master's record
    column = {(c, v): col for col, c, v in system.output_columns()}
    for cname in system.order:
        comp = system.components[cname]
        for v in comp.fmu.md.modelVariables:
            if v.causality == "parameter":
                cv = ModelVariable(type={"Real": real, "Float64": real, "Integer": integer,
                                         "Int32": integer}.get(v.type, v.type),
                                   variability="fixed", causality="parameter",
                                   name=f"{cname}.{v.name}", start=_values(system, comp, v),
                                   description=v.description, initial="exact")
            elif v.causality == "output":
                cv = ModelVariable(type=real, variability="continuous", causality="output",
                                   name=column[(cname, v.name)], description=v.description,
                                   initial="calculated")
                outputs.append(cv)
            else:
                continue
            if v.type in ("Real", "Float64") and v.unit:
                cv.unit = v.unit
            variables.append(cv)
            mappings[cv] = [(components[cname], v)]
    connections = []
    for src in system.order:  # causal order of the sources: Gauss-Seidel (module docstring)
        for se, sc, ee, ec in system.desc.connections:
            if se != src:
                continue
            vs = attrs.evolve(system.components[se].fmu.variables[sc], type="Float64")
            vd = attrs.evolve(system.components[ee].fmu.variables[ec], type="Float64")
            connections.append(CConnection(components[se], [vs], components[ee], [vd]))
    md = ModelDescription(
        fmiVersion="3.0" if fmi3 else "2.0", modelName=name,
        instantiationToken=TOKEN_PLACEHOLDER,  # the digest of the archive, once packed (sealed)
        description=description or "PC&STSM quadrotor target tracking: target, disturbance, "
                                   "plant, APF&PC and STSM FMUs in one container (Gauss-Seidel, "
                                   "fixed step)",
        generationTool="quadtrack (fmpy container FMU)",
        variableNamingConvention="structured",
        coSimulation=CoSimulation(modelIdentifier="container_fmu",
                                  canHandleVariableCommunicationStepSize=True,
                                  fixedInternalStepSize=step),
        defaultExperiment=DefaultExperiment(startTime="0", stopTime=repr(stop_time),
                                            stepSize=repr(step)),
        modelVariables=variables,
        unitDefinitions=[Unit(name=u) for u in sorted({v.unit for v in variables if v.unit})],
    )
    index = {id(v): i + 1 for i, v in enumerate(variables)}
    md.outputs = [Unknown(index=index[id(v)], variable=v) for v in outputs]
    md.initialUnknowns = [Unknown(index=index[id(v)], variable=v) for v in outputs]
    config = Configuration(parallelDoStep=False, modelDescription=md,
                           components=list(components.values()), connections=connections,
                           variableMappings=mappings)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="quadtrack_container_") as t:
        unzip = Path(t) / "unzip"  # create_container_fmu deletes and recreates this folder
        unzip.mkdir()
        tmp_fmu = Path(t) / f"{name}.fmu"
        create_container_fmu(config, unzip, tmp_fmu)
        platforms = common_platforms(c.filename for c in components.values())
        if not platforms:
            raise NoCommonPlatform(f"{name}: the components have no binary platform in "
                                   f"common; no container FMU can run them")
        keep_platforms(tmp_fmu, platforms)
        shutil.move(str(tmp_fmu), out)
    return out
