"""The shipped system files (orchestration/systems/), their short names, and the one generator
that writes them from the block contracts and the scenario table, so that they cannot drift.

Systems (short name = file name without ``.ssd``; :func:`shipped` lists them with one line each):

* ``pcstsm``, ``smc2``: the two systems of docs/interfaces.md, wired by name, the ground case
  bound; ``pcstsm-aerial``, ``smc2-aerial``: the same with the aerial case;
* ``pcstsm-native``: ``pcstsm`` with the plant's source its native C twin (fmus/native/);
  ``pcstsm-native-all``, ``smc2-native-all``: every block's source its native C twin;
* ``pcstsm-fmi3``: ``pcstsm`` with every block's source its FMI 3.0 Python FMU
  (``<Block>3.fmu``, docs/fmus.md); ``pcstsm-fmi3-native``: every block's source its FMI 3.0
  native twin (``<Block>C3.fmu``, docs/native.md; no Python in the loop);
  ``pcstsm-fmi3-clocked``: ``pcstsm-fmi3-native`` with the controllers clocked
  (``<Block>C3Clocked.fmu``: an input clock ticked in Event Mode, docs/fmus.md);
  ``pcstsm-fmi3-clocked-python``: ``pcstsm-fmi3`` with the controllers clocked
  (``<Block>3Clocked.fmu``, the Python FMUs behind the clocked front of fmus/shim/);
* ``pcstsm-sensed``, ``smc2-sensed`` (and ``-aerial``): the sensed systems of fmus/blocks.py
  (:mod:`.sensors`); ``pcstsm-sensed-native-all``: ``pcstsm-sensed`` with every block's source
  its native C twin (the sensor and the estimator included: no Python in the loop);
* ``pcstsm-rotors``, ``smc2-rotors`` (and ``-aerial``): the paper's systems with real rotors
  (the plant's values of :data:`~.scenarios.ACTUATIONS` bound inline: docs/model.md §2.7);
  ``pcstsm-rotors-native-all``, ``smc2-rotors-native-all`` (and ``-aerial``): the same, every
  block's source its native C twin;
* ``pcstsm-pid``: STSM replaced by three vendor PID FMUs; ``pcstsm-gust``: a Modelica ramp as
  the x force (both need the third-party FMUs, docs/thirdparty.md).

Parameter sets: ``ground.ssv``, ``aerial.ssv`` (the case: initial state, target path);
``disturbed.ssv``, ``heavy.ssv``, ``light.ssv`` (the variations, applied on top);
``tilt-limit.ssv`` (APF&PC's tilt limit, :data:`~.scenarios.TILT_LIMIT`; PC&STSM only);
``sensor-<grade>.ssv`` (the sensor grades of the sensed systems).

Every file is written by :func:`files` through :func:`~quadtrack.orchestration.cosim.ssp.ssd_text`
and ``ssv_text``; ``python -m quadtrack.orchestration.catalog`` rewrites them and
tests/fmus/test_master.py checks they are current.
"""

from __future__ import annotations

from pathlib import Path

from quadtrack.contract.errors import UsageError
from quadtrack.controllers import APFPC_POSITION_CONTROLLER, STSM_ATTITUDE_CONTROLLER
from quadtrack.fmus import blocks as registry
from quadtrack.paths import BUILD_DIR, SYSTEMS_DIR
from quadtrack.plant import PAPER_DISTURBANCE, QUADROTOR_PLANT, TARGET_TRAJECTORY

from ..cosim.output import clash_problem, file_problem, write_text
from ..cosim.results import did_you_mean
from ..cosim.ssp import relocated_ssd_text, ssd_text, ssv_text
from .scenarios import ACTUATIONS, CASES, CONTROLLERS, TILT_LIMIT, VARIATIONS, scenario
from .sensors import ESTIMATOR, GRADES, SENSOR, sensed_name, sensed_system

#: a component's FMU, relative to SYSTEMS_DIR (a wheel install reads the FMUs from BUILD_DIR)
FMU_SOURCE = "../../fmus/build/{}.fmu"

#: one line per controller and per variant of a shipped system, for :func:`shipped`
_CONTROLLER_LINE = {"pcstsm": "PC&STSM (APF&PC position, STSM attitude)",
                    "smc2": "2-SMC (the second-order sliding mode baseline)"}
_VARIANT_LINE = {
    "": "",
    "native": ", the plant as its native C twin",
    "native-all": ", every block a native C twin (no Python in the loop)",
    "fmi3": ", every block its FMI 3.0 Python FMU",
    "fmi3-native": ", every block its FMI 3.0 native C twin (no Python in the loop)",
    "rotors": ", real rotors (rotor limits, docs/model.md §2.7)",
    "rotors-native-all": ", real rotors (rotor limits, docs/model.md §2.7), every block a "
                         "native C twin (no Python in the loop)",
    "fmi3-clocked": ", every block its FMI 3.0 native C twin, the controllers with an input "
                    "clock ticked in Event Mode (T_tick, or --rate)",
    "fmi3-clocked-python": ", every block its FMI 3.0 Python FMU, the controllers with an input "
                           "clock ticked in Event Mode (T_tick, or --rate)",
    "sensed": ", the target seen through a sensor and an estimator",
    "sensed-native-all": ", the target seen through a sensor and an estimator, every block a "
                         "native C twin (no Python in the loop)",
    "pid": ", STSM replaced by three vendor PID FMUs (third-party FMUs: set up once with "
           "`python -m quadtrack.orchestration.thirdparty vendor-fmus`)",
    "gust": ", a Modelica ramp gust as the x force (third-party FMUs: set up once with "
            "`python -m quadtrack.orchestration.thirdparty vendor-fmus`)",
}

#: The set-up step of the third-party FMUs, which `quadtrack build` does not make
#: (docs/thirdparty.md): qfmu's PIDs and the OpenModelica ramp, from a separate environment.
VENDOR_SETUP = "python -m quadtrack.orchestration.thirdparty vendor-fmus"


def case_suffix(case: str) -> str:
    """The file-name suffix of ``case``: none for ground, ``-aerial`` for aerial."""
    return "" if case == "ground" else "-aerial"


def connections_by_name(blocks) -> list[tuple[str, str, str, str]]:
    """Connections by name: each input from the one block that outputs the same name
    (:func:`fmus.blocks.connections` without links)."""
    return registry.connections(blocks)


def _connectors(block):
    c = {n: ("input", "Real") for n in block.input_names}
    c.update({n: ("output", "Real") for n in block.output_names})
    c.update({p.name: ("parameter", p.kind) for p in block.parameters})
    return c


def components(blocks, sources: dict[str, str] | None = None,
               values: dict[str, dict] | None = None) -> list[tuple]:
    """The ``ssd_text`` component entries of ``blocks``: each named after its block, its FMU
    ``FMU_SOURCE`` of the block's name (or of ``sources[block name]``, another FMU with the
    same contract), its connectors from the block, inline values ``values[block name]``
    (none by default)."""
    sources, values = sources or {}, values or {}
    return [(b.name, FMU_SOURCE.format(sources.get(b.name, b.name)), _connectors(b),
             dict(values.get(b.name, {}))) for b in blocks]


def flat(params: dict[str, dict[str, float]]) -> dict[str, float]:
    """``{component: {name: value}}`` as ``{"component.name": value}``."""
    return {f"{comp}.{k}": v for comp, vals in params.items() for k, v in vals.items()}


def _parameter_sets() -> dict[str, str]:
    """The cases and the variations (mass/inertia scaling and disturbance do not depend on the
    case; the target and the initial state do)."""
    out = {f"{case}.ssv": ssv_text(case, flat(scenario(case, "nominal").params))
           for case in CASES}
    base = scenario("ground", "nominal").params
    for var in VARIATIONS:
        if var == "nominal":
            continue
        changed = {comp: {k: v for k, v in vals.items() if base.get(comp, {}).get(k) != v}
                   for comp, vals in scenario("ground", var).params.items()}
        changed.pop("TargetTrajectory", None)
        changed["QuadrotorPlant"] = {k: v for k, v in changed.get("QuadrotorPlant", {}).items()
                                     if k in ("m", "Ixx", "Iyy", "Izz")}
        out[f"{var}.ssv"] = ssv_text(var, flat({k: v for k, v in changed.items() if v}))
    out["tilt-limit.ssv"] = ssv_text("tilt-limit", flat(TILT_LIMIT))
    out.update({f"sensor-{grade}.ssv": ssv_text(f"sensor-{grade}",
                                                 flat({SENSOR: sensor, ESTIMATOR: estimator}))
                for grade, (sensor, estimator) in GRADES.items()})
    return out


def _swapped(text: str, blocks, stem) -> str:
    """The system file ``text`` with the source of every component of ``blocks`` the FMU named
    ``stem(block)`` (without ``.fmu``) instead of the block's own, nothing else changed."""
    for b in blocks:
        old = f'source="{FMU_SOURCE.format(b.name)}"'
        new = f'source="{FMU_SOURCE.format(stem(b))}"'
        if text.count(old) != 1:
            raise ValueError(f"{b.name}: {text.count(old)} occurrences of {old}, expected 1")
        text = text.replace(old, new)
    return text


def native_all_text(text: str, blocks, fmi: int = 2, clocked: bool = False) -> str:
    """The system file ``text`` with the source of every component of ``blocks`` its native
    twin's (fmus/native/) of FMI version ``fmi`` (``<Block>C.fmu``, ``<Block>C3.fmu``; with
    ``clocked`` a controller's clocked FMI 3.0 variant, ``<Block>C3Clocked.fmu``), nothing
    else changed."""
    from quadtrack.fmus.native.build import (  # when writing only
        CLOCKED_BY_NAME,
        TWIN3_BY_NAME,
        TWIN_BY_NAME,
    )

    twins = {2: TWIN_BY_NAME, 3: TWIN3_BY_NAME}[fmi]
    if clocked:
        twins = {**twins, **CLOCKED_BY_NAME}
    return _swapped(text, blocks, lambda b: twins[b.name].model_identifier)


def fmi3_text(text: str, blocks, clocked: bool = False) -> str:
    """The system file ``text`` with the source of every component of ``blocks`` its FMI 3.0
    Python FMU (``<Block>3.fmu``; with ``clocked`` a controller's clocked variant,
    ``<Block>3Clocked.fmu``), nothing else changed: the same variables, so the same
    connectors, connections and parameter sets."""
    from quadtrack.fmus import clocks  # the FMU build's names, when writing only
    from quadtrack.fmus.build import clocked_filename, fmu_filename

    def name(b) -> str:
        if clocked and b.name in clocks.BLOCKS:
            return clocked_filename(b.name).removesuffix(".fmu")
        return fmu_filename(b.name, 3).removesuffix(".fmu")

    return _swapped(text, blocks, name)


#: Vendor PID connections: (our output, PID input) per axis, and the torque it drives.
PID_AXES = {"PIDRoll": ("phi_d", "phi", "phi_dot", "U2"),
            "PIDPitch": ("theta_d", "theta", "theta_dot", "U3"),
            "PIDYaw": ("psi_d", "psi", "psi_dot", "U4")}


_PID_CONNECTORS = {**{f"u{i}": ("input", "Real") for i in (1, 2, 3)}, "y1": ("output", "Real"),
                   "x1_start": ("parameter", "Real"),
                   **{f"u{i}_start": ("parameter", "Real") for i in (1, 2, 3)}}


#: The gust of pcstsm-gust.ssd: a Modelica ramp of the x force d1_x (0.3 N over 1 s from 1 s).
GUST = {"ramp.height": 0.3, "ramp.duration": 1.0, "ramp.startTime": 1.0, "ramp.offset": 0.0}


_RAMP_CONNECTORS = {"out": ("output", "Real"),
                    **{k: ("parameter", "Real") for k in GUST}}


def _vendor_files() -> dict[str, str]:
    """File name -> text of ``pcstsm-pid.ssd`` (STSM replaced by the qfmu PIDs, wired by SSP
    connections from our names to theirs) and ``pcstsm-gust.ssd`` (PC&STSM with the Modelica
    ramp as the force d1_x in place of the paper's); both bind the ground case.
    They need the third-party FMUs (docs/thirdparty.md) to run."""
    ours = (TARGET_TRAJECTORY, PAPER_DISTURBANCE, QUADROTOR_PLANT, APFPC_POSITION_CONTROLLER)
    comps = components(ours)
    conns = connections_by_name(ours)
    for pid, (ref, meas, rate, torque) in PID_AXES.items():
        comps.append((pid, FMU_SOURCE.format(pid), _PID_CONNECTORS, {"x1_start": 0.0}))
        conns += [("APFPCPositionController", ref, pid, "u1"), ("QuadrotorPlant", meas, pid, "u2"),
                  ("QuadrotorPlant", rate, pid, "u3"), (pid, "y1", "QuadrotorPlant", torque)]
    out = {"pcstsm-pid.ssd": ssd_text("pcstsm-pid", comps, conns, bound_ssv="ground.ssv")}
    blocks = (*ours, STSM_ATTITUDE_CONTROLLER)
    comps = components(blocks)
    comps.append(("GustRamp", FMU_SOURCE.format("ramp"), _RAMP_CONNECTORS, dict(GUST)))
    conns = [c for c in connections_by_name(blocks) if c[2:] != ("QuadrotorPlant", "d1_x")]
    conns.append(("GustRamp", "out", "QuadrotorPlant", "d1_x"))
    out["pcstsm-gust.ssd"] = ssd_text("pcstsm-gust", comps, conns, bound_ssv="ground.ssv")
    return out


def _system_files() -> dict[str, str]:
    """Every shipped ``.ssd``: the registered systems (fmus/blocks.py) in both cases, their
    native variants, and the systems with third-party blocks."""
    from quadtrack.fmus.native.build import MODEL_IDENTIFIER  # the native plant's file name

    out = {}
    for system, entries in registry.systems().items():
        comps = components([e.block for e in entries])
        for case in CASES:
            name = f"{system}{case_suffix(case)}"
            out[f"{name}.ssd"] = ssd_text(name, comps, registry.wiring(system),
                                          bound_ssv=f"{case}.ssv")
    blocks = [e.block for e in registry.system("pcstsm")]
    out["pcstsm-native.ssd"] = ssd_text(
        "pcstsm", components(blocks, {"QuadrotorPlant": MODEL_IDENTIFIER}),
        registry.wiring("pcstsm"), bound_ssv="ground.ssv")
    for system in CONTROLLERS:  # the paper's systems, every block native
        blocks = [e.block for e in registry.system(system)]
        out[f"{system}-native-all.ssd"] = native_all_text(out[f"{system}.ssd"], blocks)
    out.update(_actuated_files())
    sensed = sensed_name("pcstsm", "ground")  # and the sensed one, the sensor's twin included
    blocks = [e.block for e in registry.system(sensed_system("pcstsm"))]
    out[f"{sensed}-native-all.ssd"] = native_all_text(out[f"{sensed}.ssd"], blocks)
    blocks = [e.block for e in registry.system("pcstsm")]
    out["pcstsm-fmi3.ssd"] = fmi3_text(out["pcstsm.ssd"], blocks)
    out["pcstsm-fmi3-native.ssd"] = native_all_text(out["pcstsm.ssd"], blocks, fmi=3)
    out["pcstsm-fmi3-clocked.ssd"] = native_all_text(out["pcstsm.ssd"], blocks, fmi=3,
                                                     clocked=True)
    out["pcstsm-fmi3-clocked-python.ssd"] = fmi3_text(out["pcstsm.ssd"], blocks, clocked=True)
    out.update(_vendor_files())
    return out


def actuated_name(controller: str, actuation: str, case: str = "ground",
                  native: bool = False) -> str:
    """The short name of ``controller``'s shipped system with ``actuation`` (not ideal) in
    ``case``: ``pcstsm-rotors``, ``smc2-rotors-native-all-aerial``."""
    return f"{controller}-{actuation}{'-native-all' if native else ''}{case_suffix(case)}"


def _actuated_files() -> dict[str, str]:
    """The paper's systems with each actuation but ideal (:data:`~.scenarios.ACTUATIONS`), in
    both cases, over the Python FMUs and over the native twins: the plant's values bound
    inline, nothing else changed."""
    out = {}
    for actuation, plant in ACTUATIONS.items():
        if not plant:
            continue
        for system in CONTROLLERS:
            blocks = [e.block for e in registry.system(system)]
            comps = components(blocks, values={"QuadrotorPlant": plant})
            for case in CASES:
                name = actuated_name(system, actuation, case)
                text = ssd_text(name, comps, registry.wiring(system), bound_ssv=f"{case}.ssv")
                out[f"{name}.ssd"] = text
                native = actuated_name(system, actuation, case, native=True)
                out[f"{native}.ssd"] = native_all_text(text, blocks)
    return out


def files() -> dict[str, str]:
    """File name -> text of every shipped system file (.ssd and .ssv)."""
    return {**_parameter_sets(), **_system_files()}


def write(directory: Path = SYSTEMS_DIR) -> list[Path]:
    """Write every shipped system file into ``directory``; their paths."""
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in files().items():
        paths.append(write_text(directory / name, text))  # the one writer
    return paths


def _describe(short: str) -> str:
    controller, _, rest = short.partition("-")
    case = "aerial target" if rest.endswith("aerial") else "ground target"
    variant = rest.removesuffix("aerial").rstrip("-")
    return f"{_CONTROLLER_LINE[controller]}{_VARIANT_LINE[variant]}; {case}"


def shipped() -> dict[str, str]:
    """Short name -> one line, of every shipped system, sorted by name."""
    names = sorted(n.removesuffix(".ssd") for n in _system_files())
    return {n: _describe(n) for n in names}


def parameter_sets() -> tuple[str, ...]:
    """The short names of the shipped parameter sets (``heavy``, ``sensor-poor``, ...)."""
    return tuple(sorted(n.removesuffix(".ssv") for n in _parameter_sets()))


def _variation_line(variation: str) -> str:
    mass, disturbance = VARIATIONS[variation]
    parts = [] if mass == 1.0 else [f"the plant's m, Ixx, Iyy, Izz ×{mass:g} (the controllers "
                                    "keep the nominal values)"]
    if disturbance:
        parts.append(f"the paper's disturbances d1, d2 (PaperDisturbance.scale {disturbance:g})")
    return "; ".join(parts) + "; applied on top of a case"


def _grade_line(grade: str) -> str:
    sensor, _ = GRADES[grade]
    return (f"sensor grade {grade}: {sensor['rate_hz']:g} Hz, σ {sensor['sigma_m'] * 100:g} cm, "
            f"latency {sensor['latency_s'] * 1000:g} ms, {sensor['dropout']:.0%} dropout, the "
            "estimator tuned to it (sensed systems only)")


def parameter_set_lines() -> dict[str, str]:
    """Short name -> one line, of every shipped parameter set, sorted by name."""
    lines = {case: f"the {case} case: the quadrotor's initial state and the target's path "
                   f"(bound by every {case} system)" for case in CASES}
    lines.update({v: _variation_line(v) for v in VARIATIONS if v != "nominal"})
    lines["tilt-limit"] = ("APF&PC's tilt limit: " + ", ".join(
        f"{c}.{k} {v:g}" for c, vals in TILT_LIMIT.items() for k, v in vals.items())
        + " rad (docs/model.md §3.10; PC&STSM systems only); applied on top of a case")
    lines.update({f"sensor-{g}": _grade_line(g) for g in GRADES})
    if set(lines) != set(parameter_sets()):
        raise ValueError(f"parameter set lines {sorted(lines)} != files {parameter_sets()}")
    return dict(sorted(lines.items()))


def _named(name, suffix: str, known, what: str) -> Path:
    """The path of ``name``: a shipped file's short name (or its file name), else a path.
    ``known()`` gives the short names; it is called only for a name without a folder (it
    generates every shipped file's text: a tenth of a second that a path does not need)."""
    text = str(name)
    stem = text.removesuffix(suffix)
    bare = not Path(text).parent.parts
    if bare and stem in known():
        return SYSTEMS_DIR / f"{stem}{suffix}"
    path = Path(name)
    if not path.exists():
        raise UsageError(f"{text!r} is neither a shipped {what} nor an existing file"
                         f"{did_you_mean(stem, known())}; the "
                         f"shipped ones: {', '.join(known())}")
    return path


def system_path(system) -> Path:
    """The file of ``system``: a shipped system's short name (``"pcstsm"``, ...) or the path of
    an ``.ssd`` or ``.fmu``. UsageError for a name that is neither."""
    return _named(system, ".ssd", shipped, "system")


def parameter_path(name) -> Path:
    """The file of a parameter set: a shipped set's short name (``"heavy"``) or a path."""
    return _named(name, ".ssv", parameter_sets, "parameter set")


def is_shipped(path) -> bool:
    """True if ``path`` is a shipped system file (its FMUs come from BUILD_DIR)."""
    try:
        return Path(path).resolve().parent == SYSTEMS_DIR.resolve()
    except OSError:
        return False


def load(system, parameters=(), start_values=None, start_source: str = "start values"):
    """The checked :class:`~quadtrack.orchestration.cosim.system.System` of ``system`` (a short
    name, a path to an ``.ssd`` or ``.fmu``, or a System, returned as it is), with the
    parameter sets ``parameters`` (short names or ``.ssv`` paths, applied in order) and
    ``start_values`` (``{"Component.name": value}``, from ``start_source``: named in errors)
    applied. A shipped system takes its FMUs from BUILD_DIR. UsageError (SystemFileError,
    ParameterError) for any problem."""
    from ..cosim.system import System  # the FMI layer: not for the in-process route

    if isinstance(system, System):
        if parameters or start_values:
            raise UsageError("parameters and start values are applied when a system is "
                             "loaded; give its name or path instead of a System")
        return system
    path = system_path(system)
    if path.suffix.lower() == ".fmu":
        if parameters:
            raise UsageError("parameter sets (.ssv) apply to a system file (.ssd), not an FMU")
        return System.single_fmu(path, start_values, start_source)
    sets = [parameter_path(p) for p in parameters]
    fmu_dir = BUILD_DIR if is_shipped(path) else None
    if fmu_dir is not None:
        _vendor_fmus_there(path)
    return System.load(path, sets, start_values, fmu_dir=fmu_dir, start_source=start_source)


def vendor_fmus() -> tuple[str, ...]:
    """The file names of the third-party FMUs the shipped systems use (pcstsm-pid's PIDs,
    pcstsm-gust's ramp), which only :data:`VENDOR_SETUP` makes."""
    return (*(f"{name}.fmu" for name in PID_AXES), "ramp.fmu")


def _vendor_fmus_there(path: Path) -> None:
    """UsageError naming the set-up step when the shipped system ``path`` uses third-party
    FMUs that are not in the FMU folder yet (the FMU layer's own hint, `make fmus`, would
    not make them)."""
    from ..cosim.ssp import read_ssd

    wanted = {c.source.name for c in read_ssd(path).components} & set(vendor_fmus())
    missing = sorted(n for n in wanted if not (BUILD_DIR / n).is_file())
    if missing:
        raise UsageError(f"{path.stem} runs third-party FMUs that `make fmus` does not build "
                         f"({', '.join(missing)} not in {BUILD_DIR}): set them up once with "
                         f"`{VENDOR_SETUP}` (a separate venv with qfmu and gemseo-fmu from "
                         "PyPI, and gcc; docs/thirdparty.md)")


def swap(system, component: str, fmu, out, mapping=None, *, accept_units: bool = False,
         block: str | None = None) -> Path:
    """Write ``out`` (an ``.ssd``): the system ``system`` (a shipped system's short name or an
    ``.ssd`` path) with the component ``component`` running the FMU ``fmu`` instead, every
    other file referred to by absolute path, so that ``out`` runs from any folder. The
    component keeps its name (its connections and parameter sets address it by name).

    ``mapping`` (``{"their_name": "our_name"}``) renames the component's end of its
    connections to the FMU's own names, for an FMU not written against our contract
    (docs/swap.md). Before anything is written the FMU is checked against the block it
    replaces (``block``, default: the component's name when it is a registered block;
    :func:`.fit.check`): a connected signal the FMU lacks, of another causality or type, or
    (unless ``accept_units``) of another declared unit is a UsageError with the check's
    table. The written system is then loaded once: any other mismatch raises a
    SystemFileError naming it. Returns ``out``."""
    from quadtrack.fmus import blocks as registry

    from ..cosim.ssp import read_ssd
    from ..cosim.system import System
    from . import fit

    path = system_path(system)
    if path.suffix.lower() != ".ssd":
        raise UsageError(f"{path}: a block is swapped in a system file (.ssd)")
    variables = fit.fmu_variables(fmu)
    mapping = fit.check_mapping(mapping)
    desc = read_ssd(path)
    names = [c.name for c in desc.components]
    if component not in names:
        raise UsageError(f"{path.name}: no component {component!r}"
                         f"{did_you_mean(component, names)}; its components: "
                         f"{', '.join(names)}")
    wired = {c for a, ca, b, cb in desc.connections for e, c in ((a, ca), (b, cb))
             if e == component}
    block = block or (component if component in registry.registered() else None)
    if block is not None:
        check = fit.check(fmu, block, mapping)
        stops = [r for r in check.problems(wired)
                 if not (accept_units and r.verdict == "unit")]
        if stops:
            raise fit.FitError(f"{Path(fmu).name} does not fit {block} as {component} of "
                               f"{path.name}: {len(stops)} connected signal(s) "
                               f"{', '.join(f'{r.ours} ({r.verdict})' for r in stops)}",
                               check.table())
    else:
        for theirs in mapping:
            if theirs not in variables:
                raise UsageError(f"mapping {theirs}={mapping[theirs]}: {Path(fmu).name} has "
                                 f"no variable {theirs!r}{did_you_mean(theirs, variables)}")
    kinds = ("input", "output", "parameter")
    connectors = {n: (c, t) for n, (c, t, _) in variables.items()
                  if c in kinds and t in ("Real", "Integer", "Boolean")}
    renames = {component: {ours: theirs for theirs, ours in mapping.items()}}
    text = relocated_ssd_text(path, {component: fmu}, {component: connectors},
                              fmu_dir=BUILD_DIR if is_shipped(path) else None,
                              renames=renames)
    out = Path(out)
    if out.suffix.lower() != ".ssd":
        raise UsageError(f"out={str(out)!r}: the swapped system is written as a .ssd file")
    sources = [path, fmu, *_bound_files(path)]
    problem = clash_problem([("out", out)], sources)
    if problem:  # never over a file the system reads (its own .ssd, an .ssv, the FMU)
        raise UsageError(problem)
    out.parent.mkdir(parents=True, exist_ok=True)  # a new folder for it is made
    problem = file_problem(out, "out", sources, input_suffixes=())
    if problem:
        raise UsageError(problem)
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(text)
    try:
        System.load(tmp)  # every connection and parameter checked against the new FMU
    except UsageError as exc:
        raise type(exc)(str(exc).replace(str(tmp), str(out))) from None
    finally:
        tmp.unlink(missing_ok=True)
    write_text(out, text)  # the one writer: atomic, a link's target, the umask
    return out


def _bound_files(path: Path) -> list[Path]:
    """The .ssv files and FMUs the system file ``path`` names (its inputs besides itself)."""
    from ..cosim.ssp import read_ssd

    try:
        desc = read_ssd(path)
    except UsageError:
        return []  # the swap itself reports what is wrong with the file
    return [*desc.files, *(c.source for c in desc.components)]


def system_file(controller: str, case: str = "ground", actuation: str = "ideal") -> Path:
    """The .ssd of ``controller`` (pcstsm | smc2), ``case`` (ground | aerial) and
    ``actuation`` (:data:`~.scenarios.ACTUATIONS`)."""
    if controller not in CONTROLLERS:
        raise UsageError(f"unknown controller {controller!r}; choose from "
                         f"{', '.join(CONTROLLERS)}")
    if case not in CASES:
        raise UsageError(f"unknown case {case!r}; choose from {', '.join(CASES)}")
    if actuation not in ACTUATIONS:
        raise UsageError(f"unknown actuation {actuation!r}; choose from "
                         f"{', '.join(ACTUATIONS)}")
    if actuation != "ideal":
        return SYSTEMS_DIR / f"{actuated_name(controller, actuation, case)}.ssd"
    return SYSTEMS_DIR / f"{controller}{case_suffix(case)}.ssd"


def native_system_file(controller: str) -> Path:
    """The all-native .ssd of ``controller`` (pcstsm | smc2), ground case."""
    system_file(controller)  # UsageError for an unknown controller
    return SYSTEMS_DIR / f"{controller}-native-all.ssd"


def sensed_file(controller: str, case: str = "ground") -> Path:
    """The sensed .ssd of ``controller`` (pcstsm | smc2) and ``case`` (ground | aerial)."""
    return SYSTEMS_DIR / f"{sensed_name(controller, case)}.ssd"


def variation_files(variation: str) -> list[Path]:
    """The .ssv files to apply for ``variation`` (none for nominal)."""
    if variation not in VARIATIONS:
        raise UsageError(f"unknown variation {variation!r}; choose from {', '.join(VARIATIONS)}")
    return [] if variation == "nominal" else [SYSTEMS_DIR / f"{variation}.ssv"]


def grade_file(grade: str) -> Path:
    """The .ssv of the sensor grade ``grade`` (:data:`~.sensors.GRADES`)."""
    if grade not in GRADES:
        raise UsageError(f"unknown sensor grade {grade!r}; choose from {', '.join(GRADES)}")
    return SYSTEMS_DIR / f"sensor-{grade}.ssv"

