"""Build the native twins of every block.

``python -m quadtrack.fmus.native.build [-d DIR] [NAME...]``.

Writes ``DIR/<Block>C.fmu`` (default ``fmus/build/``) for each entry of :data:`TWINS`: the
shared FMI glue ``fmi2_glue.c`` and the block's model file (e.g. ``plant.c``) compiled with gcc
against the FMI 2.0 headers fmpy ships (``fmpy/c-code``), as
``binaries/<platform>/<Block>C.so``, with the sources under ``sources/`` (and a
``buildDescription.xml``), so that ``fmpy compile`` rebuilds it. The plant's FMU is both
Co-Simulation and Model Exchange.

Nothing of the contract is written twice. From each block's ``Block`` this module generates

* ``model_vars.h``: value references, names, kinds, tunability, defaults, ranges (and their
  wording, ``Parameter.bounds_text()``), relations and the GUID, which the C code reads;
* ``qt_states.h``: the FMI call sequence of ``quadtrack.fmus.states`` (its states, each call's
  mask and next state, the hints of a refusal), which the glue reads;
* ``modelDescription.xml``: a skeleton in the shape pythonfmu writes, passed through the same
  ``quadtrack.fmus.model_description.rewrite_model_description`` as the Python FMUs, so names,
  causalities, units, start values, min/max, descriptions and ModelStructure are those of
  ``QuadrotorPlant.fmu``.

The value references are the variables' positions in the Block (parameters, calculated
parameters, inputs, outputs), those of the Python FMU; an FMI 3.0 twin has ``time`` next, as its
Python FMU, and the plant's Model Exchange derivatives come last.
The build is deterministic: the GUID is a hash of the C source, the header and the XML.

The system file that uses it, ``orchestration/systems/pcstsm-native.ssd``, is generated with
the others by ``python -m quadtrack.orchestration.catalog`` (fmus/ knows no systems).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import importlib
import math
import shutil
import sys
import uuid
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from quadtrack import process
from quadtrack.contract.signals import STATE
from quadtrack.fmus import clocks, fingerprint, states
from quadtrack.fmus.blocks import entry
from quadtrack.fmus.model_description import (
    TIME_NAME,
    TIME_UNIT,
    describe_time,
    rewrite_model_description,
)
from quadtrack.fmus.reproducible import epoch_text, write_archive
from quadtrack.paths import BUILD_DIR, ROOT
from quadtrack.plant.quadrotor import HALF_PI, QUADROTOR_PLANT
from quadtrack.plant.sensor import MAX_IN_FLIGHT, STATE_HEAD

HERE = Path(__file__).resolve().parent
GLUE = HERE / "fmi2_glue.c"
GLUE3 = HERE / "fmi3_glue.c"
CORE = HERE / "qt_glue.h"
INTERFACE = HERE / "qt_model.h"
#: the checks of a careless host's calls, shared by the core (both FMI versions) and the
#: Python FMUs' front (fmus/shim/)
GUARD = HERE / "qt_guard.h"
HEADER = "model_vars.h"
#: the call sequence of fmus/states.py as C (per FMI version: the names of its states)
STATES_HEADER = "qt_states.h"


@dataclass(frozen=True)
class Twin:
    """A native twin: the Block it implements (``quadtrack.fmus.blocks`` name), its model file, the
    C prefix of the model functions, the size of the model's internal state, whether it also
    offers Model Exchange, and the constants of its Python model module the C code reads
    (``QT_C_<NAME>`` in model_vars.h: numbers and texts written once, in Python)."""

    block_name: str
    source: str
    prefix: str
    nx: int
    me: bool = False
    constants: tuple[str, ...] = ()
    fmi: int = 2  #: the FMI version of its glue (fmi2_glue.c or fmi3_glue.c)
    #: FMI 3.0 only: the clocked variant, with the input clock of fmus/clocks.py
    clocked: bool = False

    @property
    def model_identifier(self) -> str:
        """``<Block>C`` for FMI 2.0, ``<Block>C3`` for FMI 3.0, ``<Block>C3Clocked`` for the
        clocked FMI 3.0 variant (none clash)."""
        if self.fmi == 2:
            return f"{self.block_name}C"
        return f"{self.block_name}C3{clocks.SUFFIX if self.clocked else ''}"

    @property
    def glue(self) -> Path:
        return GLUE if self.fmi == 2 else GLUE3

    @property
    def block(self):
        return entry(self.block_name).block

    @property
    def kind(self) -> str:
        return self.block.kind

    @property
    def ncont(self) -> int:
        """The continuous states of its Model Exchange interface (0 without)."""
        return len(continuous_states(self.block)) if self.me else 0

    def constant_values(self) -> dict[str, float]:
        """``constants`` from the block's model module."""
        module = importlib.import_module(entry(self.block_name).module)
        return {name: getattr(module, name) for name in self.constants}

    @property
    def sources(self) -> list[Path]:
        extra = TEMPLATES.get(self.source, [])
        return [self.glue, HERE / self.source, CORE, INTERFACE, HERE / "lagrange.h", GUARD,
                *extra]


#: the template headers a model file includes beyond the shared ones (their arithmetic on
#: double for the twin, on the batched runner's lanes with -DQT_LANES: qt_lanes.h)
TEMPLATES = {"plant.c": [HERE / "plant_rk4.h", HERE / "qt_lanes.h"],
             "stsm.c": [HERE / "stsm_law.h", HERE / "qt_lanes.h"]}

TWINS = (
    # the plant's state: 12 rigid-body states (its Model Exchange states), the applied U1..U4
    # and saturated flag, the rotors' four ω² (Quadrotor.get_state())
    Twin("QuadrotorPlant", "plant.c", "plant", 21, me=True),
    Twin("TargetTrajectory", "target.c", "target", 0),
    Twin("PaperDisturbance", "disturbance.c", "disturbance", 0),
    Twin("APFPCPositionController", "apfpc.c", "apfpc", 8,
         constants=("STARTUP_NOTE", "NOT_FINITE")),
    Twin("STSMAttitudeController", "stsm.c", "stsm", 16),
    Twin("SMC2Controller", "smc2.c", "smc2", 4, constants=("STARTUP_NOTE", "NOT_FINITE")),
    # the state of TargetSensor.get_state(): its head and the largest queue it allows
    Twin("TargetSensor", "sensor.c", "sensor", STATE_HEAD + 5 * (MAX_IN_FLIGHT + 2),
         constants=("TIME_EPS", "MAX_IN_FLIGHT", "STATE_HEAD")),
    Twin("TargetEstimator", "estimator.c", "estimator", 31, constants=("AGE_EPS",)),
)
#: The FMI 3.0 twins: the same blocks, model files and state, under fmi3_glue.c.
TWINS3 = tuple(dataclasses.replace(t, fmi=3) for t in TWINS)
TWIN_BY_NAME = {t.block_name: t for t in TWINS}
TWIN3_BY_NAME = {t.block_name: t for t in TWINS3}
#: The clocked FMI 3.0 controllers (fmus/clocks.py): the controllers' FMI 3.0 twins with an
#: input clock; separate FMUs, because FMI 3.0 requires event mode of an FMU with clocks.
TWINS3_CLOCKED = tuple(dataclasses.replace(t, clocked=True) for t in TWINS3
                       if t.block_name in clocks.BLOCKS)
CLOCKED_BY_NAME = {t.block_name: t for t in TWINS3_CLOCKED}
PLANT = TWINS[0]
MODEL_IDENTIFIER = PLANT.model_identifier  # the plant's (tests, pcstsm-native.ssd)
BLOCK = QUADROTOR_PLANT

#: gcc flags. -ffp-contract=off: no fused multiply-add, so every product and sum is rounded as
#: in Python (results bit for bit equal to plant/quadrotor.py); no -ffast-math for the same
#: reason. -fvisibility=hidden: only the FMI functions (FMI2_Export) are exported.
CFLAGS = ["-std=c99", "-O2", "-fPIC", "-ffp-contract=off", "-fno-fast-math",
          "-fvisibility=hidden", "-Wall", "-Wextra", "-pedantic"]
#: -z nodelete: the library stays mapped when a host unloads it, so a call after
#: fmi2FreeInstance/fmi3FreeInstance (fmpy's freeInstance also unloads the library) finds the
#: code and its handle registry (qt_guard.h) and is refused instead of jumping into unmapped
#: memory. Both FMI versions link alike.
LDFLAGS = ["-shared", "-Wl,-z,defs", "-Wl,-z,nodelete", "-lm"]

PLACEHOLDER = "@GUID@"
KINDS = ("QT_PARAM_REAL", "QT_PARAM_INTEGER", "QT_CALCULATED", "QT_INPUT", "QT_OUTPUT",
         "QT_DERIVATIVE", "QT_INDEPENDENT", "QT_CLOCK")
C_KIND = {"plant": "QT_PLANT", "source": "QT_SOURCE", "controller": "QT_CONTROLLER"}


def continuous_states(block) -> tuple:
    """The outputs of ``block`` that are Model Exchange states (the plant's 12, not its
    applied thrusts, which only a step makes)."""
    return tuple(sig for sig in block.outputs if sig.name in STATE)


def variables(block=BLOCK, me: bool = False, fmi: int = 2,
              clocked: bool = False) -> list[tuple[int, str, str, float, object]]:
    """``(value reference, name, kind, start, Parameter or Signal)`` in runtime.py's order:
    parameters, calculated parameters, inputs, outputs, for ``fmi`` 3 the independent variable
    ``time`` (kind QT_INDEPENDENT, no Parameter or Signal): the value references of the Python
    FMU; then with ``me`` the derivatives ``der(<state>)`` of the Model Exchange interface;
    with ``clocked`` (FMI 3.0) the clock's interval parameter and the clock (kind QT_CLOCK),
    fmus/clocks.py."""
    rows = []
    for p in block.parameters:
        kind = "QT_PARAM_INTEGER" if p.kind == "Integer" else "QT_PARAM_REAL"
        rows.append((len(rows), p.name, kind, float(p.default), p))
    for sig, _ in block.calculated:
        rows.append((len(rows), sig.name, "QT_CALCULATED", 0.0, sig))
    for sig in block.inputs:
        rows.append((len(rows), sig.name, "QT_INPUT", float(sig.start), sig))
    for sig in block.outputs:
        rows.append((len(rows), sig.name, "QT_OUTPUT", 0.0, sig))
    for _, name, _, _, _ in rows:
        if not (name.isascii() and name.isidentifier()):
            raise ValueError(f"{block.name}: variable name {name!r} is not a C identifier")
        if fmi == 3 and name == TIME_NAME:
            raise ValueError(f"{block.name}: {name!r} is FMI 3.0's independent variable")
    if fmi == 3:  # the table has a row for it, so the derivatives' rows are their references
        rows.append((len(rows), TIME_NAME, "QT_INDEPENDENT", 0.0, None))
    if me:
        for sig in continuous_states(block):
            rows.append((len(rows), f"der({sig.name})", "QT_DERIVATIVE", 0.0, sig))
    if clocked:
        rows.append((len(rows), clocks.INTERVAL.name, "QT_PARAM_REAL",
                     float(clocks.INTERVAL.default), clocks.INTERVAL))
        rows.append((len(rows), clocks.CLOCK_NAME, "QT_CLOCK", 0.0, None))
    return rows


def _c_double(x: float) -> str:
    if not math.isfinite(x):
        raise ValueError(f"{x!r} is not a finite C constant")
    return repr(float(x))  # shortest round-trip decimal: the compiler reads back the same double


def _c_constant(x) -> str:
    """A Python int, float or str constant as C text."""
    if isinstance(x, str):
        return _c_string(x)
    return str(x) if isinstance(x, int) else _c_double(x)


def _c_string(text: str) -> str:
    if not text.isascii() or any(c in text for c in '"\\\n'):
        raise ValueError(f"{text!r} cannot be a plain C string literal")
    return f'"{text}"'


def _array(ctype: str, name: str, items, size: str = "QT_NVR") -> str:
    items = list(items) or ["0"]  # ISO C has no empty arrays
    return f"static const {ctype} {name}[{size}] = {{\n    " + ",\n    ".join(items) + "\n};"


def _param(r, attr, default="0"):
    """``attr(parameter)`` of row ``r`` if it is a parameter, else ``default`` (C text)."""
    return attr(r[4]) if r[2].startswith("QT_PARAM") else default


def _bound_arrays(rows, end: str) -> tuple[str, str, str]:
    """QT_HAS_<END>, QT_<END>, QT_<END>_OPEN for ``end`` in (min, max)."""
    def value(p):
        return getattr(p, end)

    tag = end.upper()
    return (
        _array("int", f"QT_HAS_{tag}", (_param(r, lambda p: str(int(value(p) is not None)))
                                       for r in rows)),
        _array("double", f"QT_{tag}", (_param(r, lambda p: _c_double(
            value(p) if value(p) is not None else 0.0), "0.0") for r in rows)),
        _array("int", f"QT_{tag}_OPEN", (_param(r, lambda p: str(int(getattr(p, end + "_open"))))
                                        for r in rows)),
    )


def type_table(rows) -> str:
    """QT_TYPE: the FMI type of each value reference, 'R' (Real; FMI 3.0 Float64) or 'I'
    (Integer; Int32), which qt_guard.h checks every get and set against (in the twins of both
    FMI versions and in the Python FMUs' front)."""
    letter = {"QT_PARAM_INTEGER": "'I'", "QT_CLOCK": "'K'"}
    return _array("char", "QT_TYPE", (letter.get(r[2], "'R'") for r in rows))


def _variable_tables(rows, rel, by_name) -> list[str]:
    """The per-variable C arrays (name, kind, start, bounds, choices) and the relations."""
    def choices(r):
        return list(r[4].choices or ()) if r[2] == "QT_PARAM_INTEGER" else []

    return [
        _array("char *const", "QT_NAME", (_c_string(r[1]) for r in rows)),
        _array("int", "QT_KIND", (r[2] for r in rows)),
        type_table(rows),
        _array("int", "QT_TUNABLE", (_param(r, lambda p: str(int(p.tunable))) for r in rows)),
        _array("double", "QT_START", (_c_double(r[3]) for r in rows)),
        *(a for end in ("min", "max") for a in _bound_arrays(rows, end)),
        _array("char *const", "QT_BOUNDS", (_param(r, lambda p: _c_string(p.bounds_text()),
                                                   '""') for r in rows)),
        _array("int", "QT_NCHOICES", (_param(r, lambda p: str(len(p.choices or ())))
                                      for r in rows)),
        "static const int QT_CHOICES[QT_NVR][QT_MAXCHOICES] = {\n    "
        + ",\n    ".join("{" + ", ".join(str(int(k)) for k in (choices(r) or [0])) + "}"
                          for r in rows)
        + "\n};",
        _array("int", "QT_REL_LEFT", (str(by_name[x.left]) for x in rel), "QT_NRELATIONS + 1"),
        _array("int", "QT_REL_RIGHT", (str(by_name[x.right]) for x in rel), "QT_NRELATIONS + 1"),
        _array("int", "QT_REL_STRICT", (str(int(x.op == "<")) for x in rel),
               "QT_NRELATIONS + 1"),
    ]


def header_text(twin: Twin = PLANT, guid: str = PLACEHOLDER) -> str:
    """The C header the glue and the model file include, generated from the Block."""
    block = twin.block
    rows = variables(block, twin.me, twin.fmi, twin.clocked)
    by_name = {r[1]: r[0] for r in rows}

    def first(kind):
        vrs = [r[0] for r in rows if r[2] == kind]
        if vrs != list(range(vrs[0], vrs[0] + len(vrs))) if vrs else False:
            raise ValueError(f"{block.name}: {kind} value references are not consecutive")
        return (vrs[0] if vrs else 0), len(vrs)

    in_first, n_in = first("QT_INPUT")
    out_first, n_out = first("QT_OUTPUT")
    der_first, _ = first("QT_DERIVATIVE")
    params = [r for r in rows if r[2].startswith("QT_PARAM")]
    maxchoices = max([len(p[4].choices or ()) for p in params] + [1])
    rel = block.relations
    for x in rel:
        if x.op not in ("<", "<="):
            raise ValueError(f"{block.name}: relation {x} is not < or <=")
    lines = [
        f"/* generated by fmus/native/build.py from the {block.name} Block: do not edit */",
        "#ifndef MODEL_VARS_H",
        "#define MODEL_VARS_H",
        "",
        f"#define QT_MODEL_IDENTIFIER {_c_string(twin.model_identifier)}",
        f"#define QT_BLOCK_NAME {_c_string(block.name)}",
        f"#define QT_GUID {_c_string(guid)}",
        f"#define QT_PREFIX {twin.prefix}",
        f"#define QT_BLOCK_KIND {C_KIND[twin.kind]}",
        f"#define QT_NX {twin.nx}",
        f"#define QT_NCONT {twin.ncont}",
        *(["#define QT_HAS_ME 1", f"#define QT_DERIVATIVE_FIRST {der_first}"] if twin.me else []),
        f"#define QT_HALF_PI {_c_double(HALF_PI)}",
        *(f"#define QT_C_{name} {_c_constant(v)}" for name, v in twin.constant_values().items()),
        f"#define QT_NVR {len(rows)}",
        f"#define QT_INPUT_FIRST {in_first}",
        f"#define QT_NINPUTS {n_in}",
        f"#define QT_OUTPUT_FIRST {out_first}",
        f"#define QT_NOUTPUTS {n_out}",
        f"#define QT_MAXCHOICES {maxchoices}",
        f"#define QT_NRELATIONS {len(rel)}",
        "",
        "enum { " + ", ".join(KINDS) + " };",
        "",
    ]
    if twin.fmi == 3:  # FMI 3.0's independent variable, read from the time, never set
        lines += [f"#define QT_TIME_VR {by_name[TIME_NAME]}", ""]
    if twin.clocked:  # the input clock and its interval (fmus/clocks.py)
        lines += clock_defines(by_name, dataclasses.replace(twin, clocked=False).model_identifier
                               + ".fmu")
    lines += [f"#define VR_{name} {vr}" for vr, name, _, _, _ in rows if name.isidentifier()]
    lines += ["", *_variable_tables(rows, rel, by_name), "", "#endif", ""]
    return "\n".join(lines)


def clock_defines(by_name: dict[str, int], unclocked_fmu: str) -> list[str]:
    """The C defines of the input clock (fmus/clocks.py) for the clocked twin's model_vars.h
    and the clocked Python FMU's front_vars.h: its value reference, its interval parameter's,
    the shift, and the line that refuses an instantiation without event mode, naming
    ``unclocked_fmu``, the same controller without a clock."""
    return ["#define QT_CLOCKED 1", f"#define QT_CLOCK_VR {by_name[clocks.CLOCK_NAME]}",
            f"#define QT_INTERVAL_VR {by_name[clocks.INTERVAL.name]}",
            f"#define QT_SHIFT {_c_double(clocks.SHIFT)}",
            f"#define QT_NO_EVENT_MODE {_c_string(clocks.NO_EVENT_MODE.format(fmu=unclocked_fmu))}",
            f"#define QT_CLOCK_FIXED {_c_string(clocks.FIXED_WORDS)}", ""]


def _description(twin: Twin) -> str:
    version = "" if twin.fmi == 2 else "FMI 3.0, "
    return f"{twin.block.description} (native C, {version}model identifier {twin.model_identifier})"


def _skeleton(twin: Twin, guid: str) -> bytes:
    """modelDescription.xml as pythonfmu would write it for this Block (before the rewrite)."""
    block = twin.block
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": block.name, "guid": guid,
        "description": _description(twin),
        "generationTool": "quadtrack fmus/native/build.py (gcc)",
        "variableNamingConvention": "structured", "author": "quadtrack", "license": "MIT",
    })
    common = {"modelIdentifier": twin.model_identifier, "needsExecutionTool": "false",
              "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUstate": "true",
              "canSerializeFMUstate": "true", "canNotUseMemoryManagementFunctions": "true",
              "providesDirectionalDerivative": "false"}
    interfaces = []
    if twin.me:
        interfaces.append(ET.SubElement(root, "ModelExchange", {
            **common, "completedIntegratorStepNotNeeded": "false"}))
    interfaces.append(ET.SubElement(root, "CoSimulation", {
        **common, "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false"}))
    for element in interfaces:
        src = ET.SubElement(element, "SourceFiles")
        for f in twin.sources:
            if f.suffix == ".c":
                ET.SubElement(src, "File", name=f.name)
    cats = ET.SubElement(root, "LogCategories")
    for status in ("Warning", "Discard", "Error", "Fatal"):
        ET.SubElement(cats, "Category", name=f"logStatus{status}",
                      description=f"Log messages with fmi2{status} status.")
    ET.SubElement(cats, "Category", name="logAll", description="Log all messages.")
    mv = ET.SubElement(root, "ModelVariables")
    index = {}
    for vr, name, kind, start, _ in variables(twin.block, twin.me):
        attrs = {"name": name, "valueReference": str(vr)}
        if kind.startswith("QT_PARAM"):
            attrs.update(causality="parameter", variability="fixed")
        elif kind == "QT_CALCULATED":
            attrs.update(causality="calculatedParameter", variability="fixed",
                         initial="calculated")
        elif kind == "QT_INPUT":
            attrs.update(causality="input", variability="continuous")
        elif kind == "QT_OUTPUT":
            attrs.update(causality="output", variability="continuous", initial="calculated")
        else:
            attrs.update(causality="local", variability="continuous", initial="calculated")
        index[name] = len(index) + 1
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        if kind == "QT_PARAM_INTEGER":
            ET.SubElement(sv, "Integer", start=str(int(start)))
        elif kind in ("QT_OUTPUT", "QT_CALCULATED"):
            ET.SubElement(sv, "Real")
        elif kind == "QT_DERIVATIVE":
            ET.SubElement(sv, "Real", derivative=str(index[name[4:-1]]))
        else:  # pythonfmu's format; the rewrite replaces the parameters' with exact decimals
            ET.SubElement(sv, "Real", start=f"{start:.16g}")
    ET.SubElement(root, "ModelStructure")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def model_description(twin: Twin = PLANT, guid: str = PLACEHOLDER) -> bytes:
    """The FMU's modelDescription.xml: the skeleton through quadtrack.fmus.build's rewrite (plus,
    for Model Exchange, the derivatives in ModelStructure); for an FMI 3.0 twin that FMI 2.0
    description translated (:func:`fmi3_description`)."""

    if twin.fmi == 3:
        return fmi3_description(model_description(
            dataclasses.replace(twin, fmi=2, clocked=False), guid), twin, guid)

    text = rewrite_model_description(_skeleton(twin, guid), twin.block)
    if not twin.me:
        return text
    root = ET.fromstring(text)
    ms = root.find("ModelStructure")
    index = {sv.get("name"): i for i, sv in
             enumerate(root.find("ModelVariables").findall("ScalarVariable"), start=1)}
    ders = ET.Element("Derivatives")
    states = continuous_states(twin.block)
    for s in states:  # each derivative depends on the states and all inputs
        deps = [index[n.name] for n in states] + [index[n] for n in twin.block.input_names]
        ET.SubElement(ders, "Unknown", index=str(index[f"der({s.name})"]),
                      dependencies=" ".join(map(str, sorted(deps))))
    ms.insert(1, ders)
    init = ms.find("InitialUnknowns")
    for s in states:
        ET.SubElement(init, "Unknown", index=str(index[f"der({s.name})"]))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


#: FMI 2.0 interface attributes and their FMI 3.0 names (the others have none in FMI 3.0).
_FMI3_COMMON = {"modelIdentifier": "modelIdentifier", "needsExecutionTool": "needsExecutionTool",
                "canBeInstantiatedOnlyOncePerProcess": "canBeInstantiatedOnlyOncePerProcess",
                "canGetAndSetFMUstate": "canGetAndSetFMUState",
                "canSerializeFMUstate": "canSerializeFMUState",
                "providesDirectionalDerivative": "providesDirectionalDerivative"}
_FMI3_TYPE = {"Real": "Float64", "Integer": "Int32"}


def fmi3_description(md2: bytes, twin: Twin, guid: str) -> bytes:
    """The FMI 3.0 modelDescription.xml of ``twin`` from its FMI 2.0 one ``md2``, element for
    element, so that names, causalities, variabilities, units, starts, ranges, descriptions
    and dependencies stay the FMI 2.0 twin's: Real becomes Float64, Integer Int32;
    ModelStructure names value references instead of indices. ``time`` (the independent
    variable FMI 3.0 requires) is added as the Python FMU has it (fmus/model_description.py):
    right after the block's own variables, whose value references stay the FMI 2.0 twin's,
    so the plant's Model Exchange derivatives come after it (:func:`variables`)."""
    old = ET.fromstring(md2)
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": old.get("modelName"), "instantiationToken": guid,
        "description": _description(twin),
        **{k: old.get(k) for k in ("generationTool", "variableNamingConvention", "author",
                                   "license")}})
    for tag, extra in (("ModelExchange", {"needsCompletedIntegratorStep": "true"}),
                       ("CoSimulation", {"canHandleVariableCommunicationStepSize": "true",
                                         "hasEventMode": "false",
                                         "providesIntermediateUpdate": "false",
                                         "mightReturnEarlyFromDoStep": "false"})):
        element = old.find(tag)
        if element is not None:
            ET.SubElement(root, tag, {**{new: element.get(k) for k, new in _FMI3_COMMON.items()},
                                      "modelIdentifier": twin.model_identifier, **extra})
    units = ET.SubElement(root, "UnitDefinitions")
    for name in sorted({u.get("name") for u in old.iterfind("UnitDefinitions/Unit")}
                       | {TIME_UNIT}):
        ET.SubElement(units, "Unit", name=name)
    cats = ET.SubElement(root, "LogCategories")
    for cat in old.find("LogCategories"):
        ET.SubElement(cats, "Category", name=cat.get("name"),
                      description=cat.get("description").replace("fmi2", "fmi3"))
    mv = ET.SubElement(root, "ModelVariables")
    svs = {sv.get("name"): sv for sv in old.find("ModelVariables").findall("ScalarVariable")}
    rows = variables(twin.block, twin.me, fmi=3, clocked=twin.clocked)
    vr = {name: str(r) for r, name, _, _, _ in rows}
    vr_of_index = {i: vr[name] for i, name in enumerate(svs, start=1)}
    for _, name, kind, _, _ in rows:
        if kind == "QT_INDEPENDENT":
            describe_time(ET.SubElement(mv, "Float64", name=name, valueReference=vr[name],
                                        causality="independent", variability="continuous"))
            continue
        if twin.clocked and name in (clocks.CLOCK_NAME, clocks.INTERVAL.name):
            continue  # added with the clock's other parts (clocks.add_clock)
        sv = svs[name]
        (typ,) = list(sv)
        attrs = {"name": name, "valueReference": vr[name],
                 **{k: sv.get(k) for k in ("description", "causality", "variability",
                                           "initial") if sv.get(k) is not None}}
        for k, v in typ.attrib.items():
            attrs[k] = vr_of_index[int(v)] if k == "derivative" else v
        ET.SubElement(mv, _FMI3_TYPE[typ.tag], attrs)
    ms = ET.SubElement(root, "ModelStructure")

    def unknowns(section: str, tag: str) -> None:
        for u in old.find("ModelStructure").findall(f"{section}/Unknown"):
            attrs = {"valueReference": vr_of_index[int(u.get("index"))]}
            if u.get("dependencies") is not None:
                attrs["dependencies"] = " ".join(vr_of_index[int(i)]
                                                 for i in u.get("dependencies").split())
            ET.SubElement(ms, tag, attrs)

    unknowns("Outputs", "Output")
    unknowns("Derivatives", "ContinuousStateDerivative")
    unknowns("InitialUnknowns", "InitialUnknown")
    if twin.clocked:  # the clock's part, written once for the twins and the Python FMUs
        clocks.add_clock(root, int(vr[clocks.INTERVAL.name]), int(vr[clocks.CLOCK_NAME]))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def digest_guid(chunks) -> str:
    """The GUID (FMI 3.0: instantiation token) of an FMU made of ``chunks`` (bytes, in a
    fixed order): a UUID of the sha256 of their concatenation, so it changes exactly when
    one of them does. The rule of every FMU ``quadtrack build`` makes (fmus/reproducible.py)."""
    h = hashlib.sha256()
    for chunk in chunks:
        h.update(chunk)
    return "{" + str(uuid.UUID(bytes=h.digest()[:16], version=5)) + "}"


def guid_of(twin: Twin = PLANT) -> str:
    """A GUID that changes exactly when the C sources, the header or the XML change."""
    return digest_guid([*(f.read_bytes() for f in twin.sources),
                        header_text(twin, PLACEHOLDER).encode(),
                        states.c_header(twin.fmi).encode(), model_description(twin, PLACEHOLDER)])


def build_description(twin: Twin) -> str:
    """sources/buildDescription.xml (FMI 3.0 style, read by fmpy's compile): the two C files
    with the flags that keep the results bit for bit."""
    files = "\n".join(f'    <SourceFile name="{f.name}"/>' for f in twin.sources
                      if f.suffix == ".c")
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiBuildDescription fmiVersion="3.0">\n'
            f'  <BuildConfiguration modelIdentifier="{twin.model_identifier}">\n'
            f'   <SourceFileSet language="C99" compilerOptions="-ffp-contract=off">\n'
            f'{files}\n    <PreprocessorDefinition name="QT_TWIN" value="1"/>\n'
            f'   </SourceFileSet>\n  </BuildConfiguration>\n</fmiBuildDescription>\n')


def fmi_headers() -> Path:
    """fmpy's copy of the FMI 2.0 and 3.0 headers (fmi2Functions.h, fmi3Functions.h, ...)."""
    import fmpy

    d = Path(fmpy.__file__).resolve().parent / "c-code"
    for header in ("fmi2Functions.h", "fmi3Functions.h"):
        if not (d / header).is_file():
            raise FileNotFoundError(f"no {header} in {d} (fmpy installation?)")
    return d


def platform(fmi: int = 2) -> str:
    """The binaries folder of this machine: FMI 2.0's ``linux64``, FMI 3.0's ``x86_64-linux``
    (on x86-64 Linux)."""
    import fmpy

    return fmpy.platform if fmi == 2 else fmpy.platform_tuple


def compile_library(src_dir: Path, out: Path, twin: Twin = PLANT, cc: str = "gcc") -> None:
    """Compile the glue and the model file in ``src_dir`` (next to the generated header) into
    ``out``."""
    cmd = [cc, *CFLAGS, f"-I{src_dir}", f"-I{fmi_headers()}", "-o", str(out),
           *(str(src_dir / f.name) for f in twin.sources if f.suffix == ".c"), *LDFLAGS]
    proc = process.run_child(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling {twin.model_identifier} failed:\n$ {' '.join(cmd)}\n"
                           f"{proc.stdout}{proc.stderr}")
    if proc.stderr.strip():  # warnings: show them, they are bugs to fix
        print(proc.stderr, file=sys.stderr)


def write_sources(twin: Twin, directory: Path, guid: str | None = None) -> list[Path]:
    """The twin's C sources and generated header in ``directory``; returns their paths."""
    directory.mkdir(parents=True, exist_ok=True)
    out = []
    for f in twin.sources:
        shutil.copy2(f, directory / f.name)
        out.append(directory / f.name)
    (directory / HEADER).write_text(header_text(twin, guid or guid_of(twin)))
    (directory / STATES_HEADER).write_text(states.c_header(twin.fmi))
    out += [directory / HEADER, directory / STATES_HEADER]
    return out


def build(dest: Path = BUILD_DIR, cc: str = "gcc", twin: Twin = PLANT) -> Path:
    """Write ``dest/<Block>C.fmu``; returns its path."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    guid = guid_of(twin)
    md = model_description(twin, guid)
    ident = twin.model_identifier
    lib_name = f"{ident}.so"
    fmu = dest / f"{ident}.fmu"
    with process.temporary_directory(prefix="quadtrack_native_") as t:
        tmp = Path(t)
        files = write_sources(twin, tmp, guid)
        compile_library(tmp, tmp / lib_name, twin, cc)
        part = fmu.with_suffix(".fmu.part")
        # fixed member times and order: the same sources, the same bytes (fmus/reproducible.py)
        write_archive(part, [("modelDescription.xml", md),
                             (f"binaries/{platform(twin.fmi)}/{lib_name}",
                              (tmp / lib_name).read_bytes()),
                             *((f"sources/{f.name}", f.read_bytes()) for f in files),
                             ("sources/buildDescription.xml", build_description(twin).encode())])
        part.replace(fmu)
    return fmu


def inputs(twin: Twin, cc: str = "gcc") -> str:
    """The fingerprint (:mod:`quadtrack.fmus.fingerprint`) of what ``twin`` is built from:
    its C sources, this build and the modules it generates the header and description from
    (the block's model module and its imports, the plant's and the sensor's constants, the
    call sequence, the modelDescription writer), fmpy's FMI headers, the compiler, and the
    build time of the archive's members (SOURCE_DATE_EPOCH: fmus/reproducible.py)."""
    from importlib.metadata import version

    core = ("quadtrack.contract", "quadtrack.plant", "quadtrack.controllers")
    files = [*twin.sources, Path(__file__), Path(states.__file__),
             HERE.parent / "model_description.py",
             *fingerprint.module_closure(entry(twin.block_name).module, core),
             *fingerprint.module_closure("quadtrack.plant.quadrotor", core),
             *fingerprint.module_closure("quadtrack.plant.sensor", core)]
    return fingerprint.fingerprint(files, (f"fmi {twin.fmi}", f"fmpy {version('fmpy')}",
                                           fingerprint.compiler_version(cc), epoch_text()))


def current(twin: Twin, dest: Path = BUILD_DIR, cc: str = "gcc") -> bool:
    """True if ``dest`` holds ``twin``'s FMU built from its present inputs (:func:`inputs`)."""
    return fingerprint.is_current(Path(dest) / f"{twin.model_identifier}.fmu", inputs(twin, cc))


def build_all(dest: Path = BUILD_DIR, cc: str = "gcc", names=None,
              versions=(2, 3), force: bool = True) -> list[Path]:
    """Every twin (or those of the Blocks ``names``) of each FMI version in ``versions``;
    returns the paths of the FMUs built. Without ``force`` a twin whose inputs have not
    changed since its FMU was built (:func:`current`) is not built again."""
    tables = {2: TWIN_BY_NAME, 3: TWIN3_BY_NAME}
    blocks = names or list(TWIN_BY_NAME)
    twins = [tables[v][n] for v in versions for n in blocks]
    if 3 in versions:  # the clocked controllers next to their FMI 3.0 twins
        twins += [CLOCKED_BY_NAME[n] for n in blocks if n in CLOCKED_BY_NAME]
    built = []
    for twin in twins:
        if force or not current(twin, dest, cc):
            fp = inputs(twin, cc)
            built.append(build(dest, cc, twin))
            fingerprint.record(built[-1], fp)
    return built


def build_floor(out: Path, cc: str = "gcc") -> Path:
    """The benchmark's floor (fmus/native/floor.c): one C program linking every twin's model
    file directly, compiled with the FMUs' flags. Returns ``out``."""
    out = Path(out)
    with process.temporary_directory(prefix="quadtrack_floor_") as t:
        objects = []
        for twin in TWINS:
            d = Path(t) / twin.prefix
            write_sources(twin, d, PLACEHOLDER)
            obj = d / f"{twin.prefix}.o"
            cmd = [cc, *CFLAGS, f"-I{d}", "-c", "-o", str(obj), str(d / twin.source)]
            proc = process.run_child(cmd, capture_output=True, text=True)
            if proc.returncode != 0 or proc.stderr.strip():
                raise RuntimeError(f"compiling {twin.source} for the floor failed:\n"
                                   f"$ {' '.join(cmd)}\n{proc.stdout}{proc.stderr}")
            objects.append(str(obj))
        cmd = [cc, *CFLAGS, f"-I{HERE}", "-o", str(out), str(HERE / "floor.c"), *objects, "-lm"]
        proc = process.run_child(cmd, capture_output=True, text=True)
        if proc.returncode != 0 or proc.stderr.strip():
            raise RuntimeError(f"compiling the floor failed:\n$ {' '.join(cmd)}\n"
                               f"{proc.stdout}{proc.stderr}")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m quadtrack.fmus.native.build",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("names", nargs="*", help=f"Blocks (default all: {', '.join(TWIN_BY_NAME)})")
    ap.add_argument("-d", "--dest", type=Path, default=BUILD_DIR, help="output folder")
    ap.add_argument("--cc", default="gcc", help="C compiler (default gcc)")
    ap.add_argument("--fmi", type=int, choices=(2, 3), action="append",
                    help="FMI version (default both: <Block>C.fmu and <Block>C3.fmu)")
    ap.add_argument("--force", action="store_true",
                    help="build every twin, also those whose inputs have not changed")
    args = ap.parse_args(argv)
    unknown = [n for n in args.names if n not in TWIN_BY_NAME]
    if unknown:
        ap.error(f"unknown block(s) {', '.join(unknown)}; known: {', '.join(TWIN_BY_NAME)}")
    if shutil.which(args.cc) is None:
        print(f"error: the C compiler {args.cc!r} is not on PATH: the native twins are C "
              "(install gcc, or name another compiler with --cc)", file=sys.stderr)
        return 1
    versions = tuple(args.fmi or (2, 3))
    built = build_all(args.dest, args.cc, args.names, versions, force=args.force)
    for path in built:
        print(f"built {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}")
    names = args.names or list(TWIN_BY_NAME)
    expected = len(names) * len(versions) + (3 in versions) * sum(n in CLOCKED_BY_NAME
                                                                   for n in names)
    kept = expected - len(built)
    if kept:
        print(f"{kept} twin(s) current (their inputs have not changed): not built again")
    return 0


if __name__ == "__main__":
    sys.exit(process.main_guarded(main))
