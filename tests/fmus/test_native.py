"""The native (C) QuadrotorPlant FMU (fmus/native/) and our FMUs in a non-Python host.

* contract: ``fmpy validate`` clean, modelDescription equal to the Python plant's;
* swap: pcstsm-native.ssd differs from pcstsm.ssd only in the plant's source, and the PC&STSM
  system with it reproduces the Python-plant system;
* behaviour: bad input, domain exit, parameters, FMU state, reset, d2_mode, many instances;
* tests/fmus/native_host/host.c, a small C importer, runs TargetTrajectory.fmu (pythonfmu) and the
  native plant outside any Python process with the environment docs/native.md prescribes.

The native FMU is built once per module with ``python -m quadtrack.fmus.native.build -d <tmp>`` in a
subprocess; the Python FMUs come from the session's ``fmu_dir``.
"""

from __future__ import annotations

import csv
import ctypes
import io
import math
import os
import struct
import subprocess
import sys
import sysconfig
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import fmpy
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2FMUstate,
)
from fmpy.validation import validate_fmu
from fmu_helpers import needs_gcc
from tree import ROOT

from quadtrack.contract import DivergenceError, ParameterError, step
from quadtrack.contract.signals import STATE
from quadtrack.fmus.native.build import MODEL_IDENTIFIER
from quadtrack.fmus.reference import input_signal
from quadtrack.orchestration.catalog import files, system_file, variation_files
from quadtrack.orchestration.cosim import System, simulate
from quadtrack.orchestration.fmi import FmuError, FmuFile, FmuInstance, LogBook
from quadtrack.paths import SYSTEMS_DIR
from quadtrack.plant.quadrotor import QUADROTOR_PLANT, Quadrotor, check_state, rk4_step
from quadtrack.plant.target import Target

HOST_C = Path(__file__).resolve().parent / "native_host" / "host.c"
FMI_HEADERS = Path(fmpy.__file__).resolve().parent / "c-code"
OK, WARNING, DISCARD, ERROR, FATAL = range(5)
H = 1e-3

pytestmark = needs_gcc


# -- fixtures -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def native_dir(twins_dir) -> Path:
    """A folder with QuadrotorPlantC.fmu (and the other twins)."""
    return twins_dir


@pytest.fixture(scope="module")
def native_fmu(native_dir) -> Path:
    return native_dir / f"{MODEL_IDENTIFIER}.fmu"


@pytest.fixture(scope="module")
def system_dir(native_dir, fmu_dir, tmp_path_factory) -> Path:
    """The native plant next to the session's Python FMUs (symlinks: the master extracts and
    loads each pythonfmu library once per file and process)."""
    d = tmp_path_factory.mktemp("native_system")
    for f in fmu_dir.glob("*.fmu"):
        (d / f.name).symlink_to(f)
    (d / f"{MODEL_IDENTIFIER}.fmu").symlink_to(native_dir / f"{MODEL_IDENTIFIER}.fmu")
    return d


# -- driving the native FMU directly --------------------------------------------------------------
LOG: list[tuple[str, int, str, str]] = []


def _log(env, instance, status, category, message):
    LOG.append((instance.decode(), int(status), category.decode(), message.decode()))


# a plain ctypes logger (no fmpy proxy: the native FMU escapes '%', its messages are literal);
# module-level so it outlives every instance
_CALLBACKS = fmi2CallbackFunctions()
_CALLBACKS.logger = fmi2CallbackLoggerTYPE(_log)
_CALLBACKS.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
_CALLBACKS.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)


class Plant:
    """One native plant instance: the project's FmuInstance, called through its raw FMI
    functions (``inst.fmi``) so that every call returns its status."""

    def __init__(self, fmu: Path, name: str = "plant"):
        self.inst = FmuInstance(name, FmuFile(fmu), _BOOK)
        self.md = self.inst.file.md
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.name = name
        self.f, self.c = self.inst.fmi, self.inst.c
        self.ins = [self.vr[n] for n in QUADROTOR_PLANT.input_names]
        self.outs = [self.vr[n] for n in QUADROTOR_PLANT.output_names]

    def _vrs(self, names):
        vrs = [self.vr[n] if isinstance(n, str) else n for n in names]
        return (ctypes.c_uint * len(vrs))(*vrs), len(vrs)

    def set(self, **values) -> int:
        vrs, n = self._vrs(values)
        return self.f["fmi2SetReal"](self.c, vrs, n, (ctypes.c_double * n)(*values.values()))

    def set_int(self, **values) -> int:
        vrs, n = self._vrs(values)
        return self.f["fmi2SetInteger"](self.c, vrs, n, (ctypes.c_int * n)(*values.values()))

    def set_inputs(self, u) -> int:
        vrs, n = self._vrs(self.ins)
        return self.f["fmi2SetReal"](self.c, vrs, n, (ctypes.c_double * n)(*u))

    def get(self, *names) -> list[float]:
        vrs, n = self._vrs(names)
        buf = (ctypes.c_double * n)()
        assert self.f["fmi2GetReal"](self.c, vrs, n, buf) == OK
        return list(buf)

    def outputs(self) -> list[float]:
        return self.get(*self.outs)

    def init(self, start_time: float = 0.0, **params) -> None:
        assert self.f["fmi2SetupExperiment"](self.c, 0, 0.0, start_time, 0, 0.0) == OK
        if params:
            assert self.set(**params) == OK
        assert self.f["fmi2EnterInitializationMode"](self.c) == OK
        assert self.f["fmi2ExitInitializationMode"](self.c) == OK

    def step(self, t: float, h: float = H) -> int:
        return self.f["fmi2DoStep"](self.c, t, h, 1)

    def reset(self) -> int:
        return self.f["fmi2Reset"](self.c)

    def get_state(self, state=None) -> fmi2FMUstate:
        state = fmi2FMUstate() if state is None else state
        assert self.f["fmi2GetFMUstate"](self.c, ctypes.byref(state)) == OK
        return state

    def set_state(self, state) -> int:
        return self.f["fmi2SetFMUstate"](self.c, state)

    def free_state(self, state) -> None:
        assert self.f["fmi2FreeFMUstate"](self.c, ctypes.byref(state)) == OK

    def serialize(self, state=None) -> bytes:
        """The serialized form of ``state`` (default: the instance's current state)."""
        own = state is None
        state = self.get_state() if own else state
        size = ctypes.c_size_t()
        assert self.f["fmi2SerializedFMUstateSize"](self.c, state, ctypes.byref(size)) == OK
        buf = ctypes.create_string_buffer(size.value)
        assert self.f["fmi2SerializeFMUstate"](self.c, state, buf, size) == OK
        if own:
            self.free_state(state)
        return buf.raw

    def deserialize(self, blob: bytes, state=None) -> tuple[int, fmi2FMUstate]:
        state = fmi2FMUstate() if state is None else state
        buf = ctypes.create_string_buffer(blob, len(blob))
        return self.f["fmi2DeSerializeFMUstate"](self.c, buf, len(blob),
                                                  ctypes.byref(state)), state

    def messages(self, status=None) -> list[str]:
        return _BOOK.messages(self.name, status)

    def free(self) -> None:
        self.inst.free()  # fmi2Terminate (refused or not) and fmi2FreeInstance; library stays


_UNZIPPED: dict[Path, str] = {}


def _unzipped(fmu: Path) -> str:
    if fmu not in _UNZIPPED:
        d = fmu.parent / f"{fmu.stem}_unzipped"
        with zipfile.ZipFile(fmu) as z:
            z.extractall(d)
        _UNZIPPED[fmu] = str(d)
    return _UNZIPPED[fmu]


@pytest.fixture
def plant(native_fmu, request):
    p = Plant(native_fmu, name=f"plant_{request.node.name}")
    yield p
    p.free()


def refused(p: Plant, call: str, state: str, remedy: str) -> str:
    """The one log line of a call refused in an FMI state (the Python FMUs' wording): the
    hint names ``remedy`` or, for a call that only initialization allows, says it is over."""
    if remedy == "over":
        hint = ("only allowed before fmi2EnterInitializationMode; fmi2Reset starts over"
                if call == "fmi2SetupExperiment" or call == ENTER else
                "initialization is over; fmi2Reset starts over")
    else:
        hint = f"call {remedy} first"
    return f"QuadrotorPlant '{p.name}': {call} is not allowed in state {state} ({hint})"


def in_error(p: Plant, first: str) -> str:
    """The line of a doStep refused in Error: it names the error the instance is stuck on."""
    return (f"QuadrotorPlant '{p.name}': fmi2DoStep is not allowed in state Error (no step "
            f"after the error \"{first}\"; fmi2Reset clears it)")


def fixed(p: Plant, name: str) -> str:
    return (f"QuadrotorPlant '{p.name}': parameter {name} is fixed; it can only be set before "
            "fmi2ExitInitializationMode")


def _python_steps(n, inputs, **params):
    """The in-process Python plant over n steps of H: list of outputs after each step."""
    q = Quadrotor(**params)
    return [step(q, 0.0, inputs(k * H), H) for k in range(n)]


def _ref_inputs(t):
    return input_signal("QuadrotorPlant", t)


# -- contract -------------------------------------------------------------------------------------
def test_fmpy_validate_is_clean(native_fmu):
    assert validate_fmu(str(native_fmu)) == []


def test_fmu_contents_are_built_not_committed(native_fmu):
    names = zipfile.ZipFile(native_fmu).namelist()
    assert f"binaries/{fmpy.platform}/{MODEL_IDENTIFIER}.so" in names
    assert "modelDescription.xml" in names and "sources/plant.c" in names
    assert "sources/fmi2_glue.c" in names and "sources/model_vars.h" in names
    tracked = subprocess.run(["git", "ls-files", "fmus/native"], cwd=ROOT, capture_output=True,
                             text=True).stdout.split()
    assert not [f for f in tracked if f.endswith((".so", ".fmu", ".o", "model_vars.h"))], tracked


def test_model_description_equals_the_python_plants(native_fmu, fmu_dir):
    py = read_model_description(str(fmu_dir / "QuadrotorPlant.fmu"))
    nat = read_model_description(str(native_fmu))
    assert nat.modelName == py.modelName == "QuadrotorPlant"
    assert nat.coSimulation.modelIdentifier == MODEL_IDENTIFIER
    assert nat.coSimulation.canGetAndSetFMUstate and nat.coSimulation.canSerializeFMUstate
    assert not nat.coSimulation.needsExecutionTool
    fields = ("name", "causality", "variability", "initial", "type", "unit", "start", "min",
              "max", "description", "declaredType")
    n = len(py.modelVariables)  # then the Model Exchange derivatives der(x) ... der(psi_dot)
    extra = nat.modelVariables[n:]
    assert [v.name for v in extra] == [f"der({s})" for s in STATE]  # not of U*_applied
    assert [v.derivative.name for v in extra] == list(STATE)
    assert nat.modelExchange.modelIdentifier == MODEL_IDENTIFIER
    for a, b in zip(py.modelVariables, nat.modelVariables[:n], strict=True):
        assert {f: getattr(a, f) for f in fields} == {f: getattr(b, f) for f in fields}, a.name
    assert [u.name for u in nat.unitDefinitions] == [u.name for u in py.unitDefinitions]
    for attr in ("outputs", "initialUnknowns"):
        assert [(u.variable.name, [d.name for d in u.dependencies or []])
                for u in getattr(nat, attr) if not u.variable.name.startswith("der(")] == \
               [(u.variable.name, [d.name for d in u.dependencies or []])
                for u in getattr(py, attr)]


def test_native_system_file_differs_only_in_the_plant_source():
    native = SYSTEMS_DIR / "pcstsm-native.ssd"
    assert native.read_text() == files()["pcstsm-native.ssd"], (
        "python -m quadtrack.orchestration.catalog")
    a = ET.parse(system_file("pcstsm", "ground")).getroot()
    b = ET.parse(native).getroot()
    ea, eb = list(a.iter()), list(b.iter())
    assert len(ea) == len(eb)
    diffs = [(x.get("name"), k, x.get(k), y.get(k)) for x, y in zip(ea, eb, strict=True)
             for k in set(x.attrib) | set(y.attrib) if x.get(k) != y.get(k)]
    assert [(x.tag, x.text) for x in ea] == [(y.tag, y.text) for y in eb]
    assert diffs == [("QuadrotorPlant", "source", "../../fmus/build/QuadrotorPlant.fmu",
                      f"../../fmus/build/{MODEL_IDENTIFIER}.fmu")]


# -- the swap: the whole system -------------------------------------------------------------------
def test_pcstsm_with_native_plant_reproduces_the_python_plant(fmu_dir, system_dir):
    """Ground scenario with the paper's disturbances, 5 s at 1 ms, Gauss-Seidel."""
    sets = variation_files("disturbed")
    py = simulate(System.load(system_file("pcstsm", "ground"), sets, fmu_dir=fmu_dir), 5.0,
                  step=H, mode="gauss-seidel")
    nat_system = System.load(SYSTEMS_DIR / "pcstsm-native.ssd", sets, fmu_dir=system_dir)
    assert nat_system.components["QuadrotorPlant"].fmu.md.coSimulation.modelIdentifier == \
        MODEL_IDENTIFIER
    nat = simulate(nat_system, 5.0, step=H, mode="gauss-seidel")
    assert nat.names == py.names and nat.data.shape == py.data.shape == (5001, len(py.names))
    assert abs(py["d1_x"]).max() > 0.05  # the disturbances are on
    assert abs(py["rho"][-1] - 2.0) < 0.2  # and the quadrotor tracks
    diff = abs(nat.data - py.data).max()
    assert diff <= 1e-9, diff
    assert diff == 0.0  # same libm, same operation order, no FMA contraction: bit for bit


# -- behaviour ------------------------------------------------------------------------------------
def test_outputs_after_initialization_are_the_initial_state(plant):
    plant.init(start_time=2.5, x0=1.0, y0=-2.0, z0=3.0, phi0=-0.3, theta0=0.1, psi0=-3.0)
    assert plant.outputs()[:12] == [1.0, -2.0, 3.0, 0.0, 0.0, 0.0, -0.3, 0.1, -3.0, 0.0, 0.0,
                                    0.0]
    status = ctypes.c_double()
    assert plant.f["fmi2GetRealStatus"](plant.c, 2, ctypes.byref(status)) == OK  # last time
    assert status.value == 2.5


def test_defaults_in_and_after_initialization(plant):
    assert plant.f["fmi2SetupExperiment"](plant.c, 0, 0.0, 0.0, 0, 0.0) == OK
    assert plant.f["fmi2EnterInitializationMode"](plant.c) == OK
    assert plant.outputs() == Quadrotor().outputs()
    assert plant.f["fmi2ExitInitializationMode"](plant.c) == OK
    assert plant.outputs() == Quadrotor().outputs()
    assert plant.get("m", "g", "Ixx") == [0.5, 9.8, 0.004]


@pytest.mark.parametrize("d2_mode", [0, 1])
def test_steps_equal_the_python_plant_bit_for_bit(plant, d2_mode):
    assert plant.set_int(d2_mode=d2_mode) == OK
    plant.init(m=0.65, Ixx=0.0052)

    def inputs(t):  # with d2_mode=1, d2 is a torque: scale it to one of the same effect
        u = _ref_inputs(t)
        return u if d2_mode == 0 else u[:7] + [0.004 * a for a in u[7:]]

    ref = _python_steps(1500, inputs, m=0.65, Ixx=0.0052, d2_mode=d2_mode)
    for k in range(1500):
        assert plant.set_inputs(inputs(k * H)) == OK
        assert plant.step(k * H) == OK
        assert plant.outputs() == ref[k], k


def test_d2_mode_changes_how_d2_enters(native_fmu):
    rates = []
    for mode in (0, 1):
        p = Plant(native_fmu, f"d2_{mode}")
        assert p.set_int(d2_mode=mode) == OK
        p.init(phi0=0.0, theta0=0.0)
        assert p.set_inputs([4.9, 0, 0, 0, 0, 0, 0, 0.5, 0, 0]) == OK
        assert p.step(0.0, 0.01) == OK
        rates.append(p.get("phi_dot")[0])
        p.free()
    assert rates[0] == pytest.approx(0.5 * 0.01, rel=1e-9)  # an angular acceleration
    assert rates[1] == pytest.approx(0.5 / 0.004 * 0.01, rel=1e-9)  # a torque, / Ixx


@pytest.mark.parametrize("value, text", [(math.nan, "nan"), (math.inf, "inf"),
                                         (-math.inf, "-inf")])
def test_non_finite_input_is_an_error_with_a_log(plant, value, text):
    plant.init()
    assert plant.step(0.0) == OK
    before = plant.get("U2")
    state = plant.outputs()
    assert plant.set(U1=4.9, U2=value) == OK  # as the Python plant: checked when used
    assert plant.get("U2") != before
    assert plant.step(H) == ERROR
    (msg,) = plant.messages(ERROR)
    assert msg == f"QuadrotorPlant '{plant.name}' at t=0.001 s: input U2={text} is not finite"
    assert plant.outputs() == state  # the step was not taken
    assert plant.step(H) == ERROR  # no step until reset
    assert plant.messages(ERROR)[-1] == in_error(plant, msg)
    assert plant.reset() == OK
    plant.init()
    assert plant.step(0.0) == OK


@pytest.mark.parametrize("name, value", [("m", -1.0), ("Ixx", 0.0), ("phi0", 2.0),
                                         ("psi0", 4.0), ("z0", math.nan), ("g", math.inf)])
def test_parameter_out_of_range_is_an_error_naming_it(plant, name, value):
    with pytest.raises(ParameterError) as py:  # the Python plant's wording
        QUADROTOR_PLANT.resolve({name: value})
    assert plant.f["fmi2SetupExperiment"](plant.c, 0, 0.0, 0.0, 0, 0.0) == OK
    assert plant.f["fmi2EnterInitializationMode"](plant.c) == OK
    default = plant.get(name)
    assert plant.set(**{name: value}) == ERROR
    assert plant.get(name) == default
    (msg,) = plant.messages(ERROR)
    assert msg == f"QuadrotorPlant '{plant.name}' at t=0 s: {py.value}; the value was not " \
        "applied"
    assert plant.f["fmi2ExitInitializationMode"](plant.c) == ERROR  # refuses to run
    assert plant.messages(ERROR)[-1] == refused(plant, "fmi2ExitInitializationMode", "Error",
                                                "fmi2Reset")


def test_integer_parameter_checked(plant):
    with pytest.raises(ParameterError) as py:
        QUADROTOR_PLANT.resolve({"d2_mode": 2})
    assert plant.set_int(d2_mode=2) == ERROR
    assert str(py.value) in plant.messages(ERROR)[0]
    assert plant.reset() == OK
    for value in (1.0, 1.5):  # through fmi2SetReal: the wrong type, whatever the value
        assert plant.set(d2_mode=value) == ERROR
        assert plant.messages(ERROR)[-1] == (
            f"QuadrotorPlant '{plant.name}': fmi2SetReal: value reference "
            f"{plant.vr['d2_mode']} is the Integer d2_mode, not a Real")
        assert plant.reset() == OK


def test_misuse_is_an_error(plant):
    assert plant.set(x=1.0) == ERROR  # an output
    assert "x is an output" in plant.messages(ERROR)[-1]
    plant.reset()
    plant.init()
    assert plant.step(0.0, 0.0) == ERROR
    assert "communication step size 0.0 must be positive and finite" in plant.messages(ERROR)[-1]
    plant.reset()
    plant.init()
    vrs = (ctypes.c_uint * 1)(999)
    assert plant.f["fmi2GetReal"](plant.c, vrs, 1, (ctypes.c_double * 1)()) == ERROR
    assert plant.messages(ERROR)[-1].endswith("fmi2GetReal: value reference 999 does not exist")
    assert plant.step(0.0) == ERROR  # in Error like any refused call


# -- the FMI 2.0 call sequence ---------------------------------------------------------------------
STATES = ("Instantiated", "InitializationMode", "StepComplete", "Terminated", "Error")
ENTER, EXIT, RESET = "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Reset"
OVER = "over"  # refused after initialization: "... fmi2Reset starts over"
FIXED = "fixed"
T0 = 0.40625  # a start time no value of the FMU has: it marks its place in a serialized state


def _setup(p):
    return p.f["fmi2SetupExperiment"](p.c, 0, 0.0, T0, 0, 0.0)


def _get_x(p):
    vrs, buf = (ctypes.c_uint * 1)(p.vr["x"]), (ctypes.c_double * 1)()
    return p.f["fmi2GetReal"](p.c, vrs, 1, buf)


#: call -> (its FMI function, what it does in each of STATES): a state name = allowed and the
#: state it leads to; an FMI function = refused, with "(call <that> first)"; FIXED = refused
#: as a fixed parameter.
MATRIX = {
    "setupExperiment": ("fmi2SetupExperiment", _setup,
                        ("Instantiated", OVER, OVER, RESET, RESET)),
    "enter": (ENTER, lambda p: p.f[ENTER](p.c), ("InitializationMode", OVER, OVER, RESET, RESET)),
    "exit": (EXIT, lambda p: p.f[EXIT](p.c), (ENTER, "StepComplete", OVER, RESET, RESET)),
    "doStep": ("fmi2DoStep", lambda p: p.step(T0 + H),
               (EXIT, EXIT, "StepComplete", RESET, RESET)),
    "terminate": ("fmi2Terminate", lambda p: p.f["fmi2Terminate"](p.c),
                  (EXIT, EXIT, "Terminated", RESET, "Terminated")),
    "set input": ("fmi2SetReal", lambda p: p.set(U1=4.5),
                  ("Instantiated", "InitializationMode", "StepComplete", RESET, RESET)),
    "set parameter": ("fmi2SetReal", lambda p: p.set(m=0.6),
                      ("Instantiated", "InitializationMode", FIXED, RESET, RESET)),
    "set Integer parameter": ("fmi2SetInteger", lambda p: p.set_int(d2_mode=1),
                              ("Instantiated", "InitializationMode", FIXED, RESET, RESET)),
    "get": ("fmi2GetReal", _get_x,
            (ENTER, "InitializationMode", "StepComplete", "Terminated", "Error")),
    "reset": (RESET, lambda p: p.reset(), ("Instantiated",) * 5),
}


def _layout(p: Plant) -> dict[str, int]:
    """Byte offsets in the serialized state, found from the values (not restated from C):
    ``phase`` follows the start time, which follows the time (``State`` in the C source)."""
    assert _setup(p) == OK
    blob = p.serialize()
    at = blob.rfind(struct.pack("<d", T0))
    assert at > 0 and blob.find(struct.pack("<d", T0)) == at - 8  # time, start time
    return {"phase": at + 8}


def _phase(p: Plant, layout) -> str:
    return STATES[struct.unpack_from("<i", p.serialize(), layout["phase"])[0]]


def _bring(p: Plant, state: str) -> None:
    """From Instantiated (after setupExperiment(T0)) into ``state`` the ordinary way."""
    if state == "Instantiated":
        return
    assert p.f[ENTER](p.c) == OK
    if state == "InitializationMode":
        return
    assert p.f[EXIT](p.c) == OK and p.set(U1=4.9) == OK and p.step(T0) == OK
    if state == "Terminated":
        assert p.f["fmi2Terminate"](p.c) == OK
    elif state == "Error":
        assert p.set(U2=math.nan) == OK and p.step(T0 + H) == ERROR  # a model failure


def _masked(blob: bytes, layout) -> bytes:
    """The blob without the FMI state and the first error's text: the five flags after the
    state, then the text (``State`` in fmus/native/fmi2_glue.c)."""
    at = layout["phase"]
    return blob[:at] + blob[at + 4:at + 24]


@pytest.mark.parametrize("call", list(MATRIX))
@pytest.mark.parametrize("state", STATES)
def test_call_sequence(plant, native_fmu, state, call):
    """Every call in every state: allowed (OK, the next state) or refused (fmi2Error, one log
    line, nothing changed, Error, doStep refused), then fmi2Reset gives a working instance."""
    layout = _layout(plant)
    _bring(plant, state)
    assert _phase(plant, layout) == state
    function, do, outcomes = MATRIX[call]
    expected = outcomes[STATES.index(state)]
    before, errors = plant.serialize(), len(plant.messages(ERROR))
    status = do(plant)
    after, new = plant.serialize(), plant.messages(ERROR)[errors:]
    if expected in STATES:
        assert (status, new) == (OK, [])
        assert _phase(plant, layout) == expected
        if call == "get" or (call == "setupExperiment" and expected == state):
            assert after == before  # reading, or setting up the same experiment again
        return
    assert status == ERROR
    if expected == FIXED:
        line = fixed(plant, "m" if "Real" in function else "d2_mode")
    elif function == "fmi2DoStep" and state == "Error":
        line = in_error(plant, plant.messages(ERROR)[errors - 1])  # the error of _bring
    else:
        line = refused(plant, function, state, expected)
    assert new == [line]
    assert _masked(after, layout) == _masked(before, layout)  # nothing but the state changed
    assert _phase(plant, layout) == "Error"
    assert plant.step(T0 + H) == ERROR  # in Error: no step
    first = plant.messages(ERROR)[errors - 1] if state == "Error" else new[0]
    assert plant.messages(ERROR)[errors + 1:] == [in_error(plant, first)]
    assert _masked(plant.serialize(), layout) == _masked(before, layout)
    assert plant.reset() == OK
    fresh = Plant(native_fmu, "fresh")
    assert plant.serialize() == fresh.serialize()  # as right after instantiation
    fresh.free()
    plant.init()
    u = [4.9, 1e-3, 0, 0, 0, 0, 0, 0, 0, 0]
    assert plant.set_inputs(u) == OK and plant.step(0.0) == OK
    assert plant.outputs() == step(Quadrotor(), 0.0, u, H)


def test_issue_9_fixed_parameter_after_500_steps(native_fmu):
    """The issue's scenario: 500 steps of 1 ms with U1 = 6 N, then fmi2SetReal(m = 0.5), the
    value m already has. Refused; it must not re-initialize the state from z0 and friends."""
    p = Plant(native_fmu, "plant")
    errors = len(p.messages(ERROR))  # "plant" may have logged in another test
    p.init()
    u = [6.0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
    q = Quadrotor()
    for k in range(500):
        assert p.set_inputs(u) == OK and p.step(k * H) == OK
        ref = step(q, 0.0, u, H)
    xz = p.get("x", "z", "vz")
    assert p.outputs() == ref  # the Python plant, bit for bit
    # the attitude stays at its initial tilt, so the acceleration is constant (eq. 1)
    x0, _, z0, _, _, _, phi, theta, psi = Quadrotor().outputs()[:9]
    k = 6.0 / 0.5
    ax = k * (math.cos(psi) * math.sin(theta) * math.cos(phi) + math.sin(psi) * math.sin(phi))
    az = k * math.cos(theta) * math.cos(phi) - 9.8
    t = 0.5
    assert xz == pytest.approx([x0 + ax * t**2 / 2, z0 + az * t**2 / 2, az * t], rel=1e-9)
    assert az > 1.0  # climbing
    assert p.set(m=0.5) == ERROR
    assert p.messages(ERROR)[errors:] == [
        "QuadrotorPlant 'plant': parameter m is fixed; it can only be set before "
        "fmi2ExitInitializationMode"]
    assert p.get("x", "z", "vz") == xz
    assert p.outputs() == ref
    assert p.step(500 * H) == ERROR
    assert p.messages(ERROR)[-1] == in_error(p, p.messages(ERROR)[-2])
    assert p.get("x", "z", "vz") == xz
    assert p.reset() == OK
    p.init(m=0.6)  # now it may be set
    assert p.get("m") == [0.6]
    p.free()


# -- serialized states from elsewhere ------------------------------------------------------------
def _value_at(blob: bytes, value: float) -> int:
    """The one offset of the double ``value`` in ``blob``."""
    b = struct.pack("<d", value)
    at = blob.find(b)
    assert at >= 0 and blob.find(b, at + 1) < 0, value
    return at


def _values_at(blob: bytes, value: float) -> list[int]:
    """Every offset of the double ``value`` in ``blob``."""
    b, out, at = struct.pack("<d", value), [], -1
    while (at := blob.find(b, at + 1)) >= 0:
        out.append(at)
    return out


def _put(blob: bytes, at: int, fmt: str, value) -> bytes:
    b = bytearray(blob)
    struct.pack_into(fmt, b, at, value)
    return bytes(b)


def _garbage(blob: bytes, p: Plant, layout) -> dict[str, tuple[bytes, str]]:
    """Corrupted copies of ``blob`` (a state of ``p`` after a few steps, see the test) and
    what the FMU must say about each."""
    out = p.outputs()
    # the state is held twice: as the outputs (by value reference) and as the model's state
    (z_out, z), (_, phi) = _values_at(blob, out[2]), _values_at(blob, out[6])
    m = _value_at(blob, 0.6171875)
    t = _value_at(blob, T0 + 2 * H + H)  # as doStep(T0 + 2 H, H) computes it
    version = 8  # after the 8-byte tag: version, size of the state, the GUID (40 bytes)
    return {
        "empty": (b"", "not a serialized QuadrotorPlantC state (0 bytes)"),
        "truncated": (blob[:-1], f"not a serialized QuadrotorPlantC state ({len(blob) - 1} "
                                 "bytes)"),
        "too long": (blob + b"\0", f"({len(blob) + 1} bytes)"),
        "tag": (b"X" + blob[1:], f"not a serialized QuadrotorPlantC state ({len(blob)} bytes)"),
        "old version": (_put(blob, version, "<I", 1), "serialized state version 1/"),
        "size field": (_put(blob, version + 4, "<I", len(blob)), "serialized state version 3/"),
        "GUID": (_put(blob, version + 9, "<B", 0x21), "of another FMU (GUID differs)"),
        "all ones": (blob[:56] + b"\xff" * (len(blob) - 56), "magic number is wrong"),
        "NaN output": (_put(blob, z_out, "<d", math.nan), "output z is not finite"),
        "NaN state": (_put(blob, z, "<d", math.nan), "state z=nan is not finite"),
        "phi out of domain": (_put(blob, phi, "<d", 2.0), "state phi=2 rad left |phi| < pi/2"),
        "negative m": (_put(blob, m, "<d", -1.0), "parameter m=-1.0 is not > 0"),
        "NaN time": (_put(blob, t, "<d", math.nan), "the time is not finite"),
        "unknown FMI state": (_put(blob, layout["phase"], "<i", 7),
                              "state code 7 is not an FMI state"),
        "negative FMI state": (_put(blob, layout["phase"], "<i", -1),
                               "state code -1 is not an FMI state"),
    }


def test_corrupt_serialized_states_are_refused_and_change_nothing(plant, native_fmu):
    layout = _layout(plant)
    assert plant.f[ENTER](plant.c) == OK
    assert plant.set(m=0.6171875) == OK and plant.f[EXIT](plant.c) == OK
    for k in range(3):
        assert plant.set_inputs([4.9, 0.0123456789, 0, 0, 0, 0, 0, 0, 0, 0]) == OK
        assert plant.step(T0 + k * H) == OK
    good = plant.serialize()
    saved = plant.get_state()  # deserializing into it must not touch it when refused
    cases = _garbage(good, plant, layout)
    for kind, (blob, text) in cases.items():
        errors = len(plant.messages(ERROR))
        status, state = plant.deserialize(blob, saved)
        new = plant.messages(ERROR)[errors:]
        assert status == ERROR, kind
        assert len(new) == 1 and text in new[0], (kind, new)
        assert new[0].startswith(f"QuadrotorPlant '{plant.name}': "), new
        assert state.value == saved.value
        assert plant.serialize(saved) == good, kind  # the target state is as it was
        assert plant.serialize() == good, kind  # and so is the instance
    # still usable: it steps, and the good blob is accepted
    assert plant.step(T0 + 3 * H) == OK
    status, back = plant.deserialize(good)
    assert status == OK and plant.serialize(back) == good
    # after a reset too, and the rejection works the same there
    assert plant.reset() == OK
    errors = len(plant.messages(ERROR))
    assert plant.deserialize(cases["negative m"][0], back)[0] == ERROR
    assert len(plant.messages(ERROR)) == errors + 1
    plant.init()
    assert plant.step(0.0) == OK
    assert plant.set_state(back) == OK and plant.serialize() == good
    other = Plant(native_fmu, "other")  # a good blob in another instance
    status, copy = other.deserialize(good)
    assert status == OK and other.set_state(copy) == OK and other.serialize() == good
    for s in (saved, back):
        plant.free_state(s)
    other.free_state(copy)
    other.free()


def test_a_serialized_state_is_checked_value_by_value(plant, native_fmu):
    """d2_mode (an Integer, stored as a double like runtime.py's values) out of its choices
    or not integral."""
    layout = _layout(plant)
    assert plant.f[ENTER](plant.c) == OK and plant.set(m=0.6171875) == OK
    one = plant.serialize()
    vr = plant.vr  # the values are stored by value reference, so d2_mode's slot is at
    slot = _value_at(one, 0.6171875) + 8 * (vr["d2_mode"] - vr["m"])
    assert one[slot:slot + 8] == struct.pack("<d", 0.0)
    assert plant.deserialize(_put(one, slot, "<d", 5.0))[0] == ERROR
    assert plant.messages(ERROR)[-1].endswith(
        "corrupt serialized state: parameter d2_mode=5.0 is not one of 0, 1; it was not read")
    assert plant.deserialize(_put(one, slot, "<d", 0.5))[0] == ERROR
    assert plant.messages(ERROR)[-1].endswith("parameter d2_mode=0.5 is not an integer; it was "
                                              "not read")
    assert plant.deserialize(_put(one, slot, "<d", 1.0))[0] == OK
    assert _phase(plant, layout) == "InitializationMode"  # usable, unchanged


def test_fmpy_simulate_with_a_bad_start_value_fails_cleanly(native_fmu, tmp_path):
    """``fmpy simulate QuadrotorPlantC.fmu --start-values m -1``: exits non-zero, not by a
    signal, with the FMU's message."""
    fmpy_cli = Path(sys.executable).parent / "fmpy"
    proc = subprocess.run([str(fmpy_cli), "simulate", str(native_fmu), "--stop-time", "1",
                           "--start-values", "m", "-1"], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)
    assert proc.returncode == 1, (proc.returncode, proc.stderr)  # < 0 would be a signal
    out = proc.stdout + proc.stderr
    assert (f"QuadrotorPlant '{MODEL_IDENTIFIER}' at t=0 s: parameter m=-1.0 must be > 0; "
            "the value was not applied") in out
    assert "fmi2SetReal failed with status 3 (error)" in out
    assert not list(tmp_path.iterdir())  # no result file


def test_our_master_reports_its_errors_with_percent_intact(native_fmu):
    """Through quadtrack.orchestration.fmi (fmpy's formatting logger proxy): '%' in a message
    survives."""
    inst = FmuInstance("plant%d", FmuFile(native_fmu), _BOOK)
    with pytest.raises(FmuError, match=r"parameter m=-1.0 must be > 0; the value was not"):
        inst.set_start({"m": -1.0})
    assert any("QuadrotorPlant 'plant%d' at t=0 s" in line for line in _BOOK.of("plant%d"))
    inst.free()


def test_wrong_guid_refuses_to_instantiate(native_fmu):
    """fmi2Instantiate with a GUID that is not the FMU's (FmuInstance always passes the
    modelDescription's, so the raw call of its table): NULL, and a log line naming both."""
    md = read_model_description(str(native_fmu))
    other = Plant(native_fmu, "right_guid")
    uri = (other.inst.file.unzipdir / "resources").as_uri().encode()
    c = other.f["fmi2Instantiate"](b"wrong_guid", 1, b"{not-the-guid}", uri,
                                   ctypes.byref(_CALLBACKS), 0, 1)
    other.free()
    assert c is None  # NULL: fmpy's instantiate() says "Failed to instantiate model"
    assert any(i == "wrong_guid" and md.guid in m for i, _, _, m in LOG)


def test_leaving_the_domain_discards_the_step_and_keeps_the_state(plant):
    plant.init()
    u_ok = [4.9, 0, 0, 0, 0, 0, 0, 0, 0, 0]
    assert plant.set_inputs(u_ok) == OK and plant.step(0.0) == OK
    before = plant.outputs()
    u = [4.9, 50.0, 0, 0, 0, 0, 0, 0, 0, 0]  # a roll torque that flips it within one step
    with pytest.raises(DivergenceError) as py:
        check_state(rk4_step(before, u, 0.05, 0.5, 9.8, 0.004, 0.004, 0.008))
    assert plant.set_inputs(u) == OK
    assert plant.step(H, 0.05) == DISCARD
    assert plant.outputs() == before  # bit for bit
    (msg,) = plant.messages(DISCARD)
    assert msg == (f"QuadrotorPlant '{plant.name}' step t=0.001 s, h=0.05 s discarded: "
                   f"{py.value}")
    assert "left |phi| < pi/2" in msg
    assert plant.set_inputs(u_ok) == OK and plant.step(H) == OK  # a retry is allowed


def test_non_finite_state_discards_the_step(plant):
    plant.init()
    before = plant.outputs()
    u = [1e308, 0, 0, 0, 0, 0, 0, 0, 0, 0]
    with pytest.raises(DivergenceError) as py:
        check_state(rk4_step(before, u, H, 0.5, 9.8, 0.004, 0.004, 0.008))
    assert plant.set_inputs(u) == OK
    assert plant.step(0.0) == DISCARD
    assert plant.outputs() == before
    assert plant.messages(DISCARD)[0].endswith(str(py.value))
    assert "is not finite" in str(py.value)


def test_fmu_state_round_trip_bit_for_bit(plant, native_fmu):
    plant.init()
    for k in range(100):
        plant.set_inputs(_ref_inputs(k * H))
        assert plant.step(k * H) == OK
    state = plant.get_state()

    def run(p):
        for k in range(100, 300):
            p.set_inputs(_ref_inputs(k * H))
            assert p.step(k * H) == OK
        return p.outputs() + p.get(*p.ins)

    first = run(plant)
    assert plant.set_state(state) == OK
    assert plant.outputs() != first[:12]
    assert run(plant) == first
    # serialized: into bytes, back into a state, into another instance
    size = ctypes.c_size_t()
    assert plant.f["fmi2SerializedFMUstateSize"](plant.c, state, ctypes.byref(size)) == OK
    buf = ctypes.create_string_buffer(size.value)
    assert plant.f["fmi2SerializeFMUstate"](plant.c, state, buf, size) == OK
    other = Plant(native_fmu, "state_copy")
    copy = fmi2FMUstate()
    assert other.f["fmi2DeSerializeFMUstate"](other.c, buf, size, ctypes.byref(copy)) == OK
    assert other.set_state(copy) == OK
    assert run(other) == first
    # a corrupt buffer is refused
    bad = ctypes.create_string_buffer(buf.raw[:8] + b"\xff" * (size.value - 8))
    junk = fmi2FMUstate()
    assert other.f["fmi2DeSerializeFMUstate"](other.c, bad, size, ctypes.byref(junk)) == ERROR
    other.free_state(copy)
    other.free()


def test_fmu_state_restores_after_an_error_and_is_reusable(plant):
    plant.init()
    state = plant.get_state()
    assert plant.set(U1=math.nan) == OK and plant.step(0.0) == ERROR
    assert plant.step(0.0) == ERROR  # in Error
    assert plant.set_state(state) == OK  # FMI 2.0: an error can be undone from a saved state
    assert plant.step(0.0) == OK
    again = plant.get_state(state)  # hand the old state back for reuse
    assert again.value == state.value
    plant.free_state(state)
    assert state.value is None


def test_reset_returns_to_just_instantiated(plant, native_fmu):
    plant.init(z0=5.0, m=0.7)
    for k in range(50):
        plant.set_inputs(_ref_inputs(k * H))
        plant.step(k * H)
    plant.set(U1=math.nan)
    assert plant.reset() == OK
    fresh = Plant(native_fmu, "fresh")
    assert plant.serialize() == fresh.serialize()  # the whole state, byte for byte
    for p in (plant, fresh):
        p.init(z0=2.0)
        for k in range(200):
            p.set_inputs(_ref_inputs(k * H))
            assert p.step(k * H) == OK
    assert plant.outputs() == fresh.outputs()
    fresh.free()


def test_many_instances(native_fmu):
    """200 instantiate/initialize/step/state/free cycles on one library, then 20 library
    load/unload cycles through FmuFile (a native FMU is dlclosed; pythonfmu FMUs are not, see
    fmu.py)."""
    md = read_model_description(str(native_fmu))
    first = Plant(native_fmu, "cycles")
    f = first.f
    for i in range(200):
        c = f["fmi2Instantiate"](f"cycle{i}".encode(), 1, md.guid.encode(), b"file:///",
                                 ctypes.byref(_CALLBACKS), 0, 0)
        assert c
        assert f["fmi2SetupExperiment"](c, 0, 0.0, 0.0, 0, 0.0) == OK
        assert f["fmi2EnterInitializationMode"](c) == OK
        assert f["fmi2ExitInitializationMode"](c) == OK
        assert f["fmi2DoStep"](c, 0.0, H, 1) == OK
        s = fmi2FMUstate()
        assert f["fmi2GetFMUstate"](c, ctypes.byref(s)) == OK
        assert f["fmi2FreeFMUstate"](c, ctypes.byref(s)) == OK
        f["fmi2FreeInstance"](c)
    first.free()
    f = FmuFile(native_fmu)
    for _ in range(20):
        inst = FmuInstance("reload", f, _BOOK)  # loads the library again
        inst.initialize()
        inst.do_step(0.0, H)
        inst.free()  # fmi2Terminate, fmi2FreeInstance
        assert f.unload()  # dlclosed


# -- a non-Python host -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    exe = tmp_path_factory.mktemp("host") / "host"
    proc = subprocess.run(["gcc", "-std=c99", "-D_DEFAULT_SOURCE", "-O2", "-Wall", "-Wextra",
                           "-Werror", f"-I{FMI_HEADERS}", "-o", str(exe), str(HOST_C), "-ldl"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe


def python_host_env() -> dict[str, str]:
    """What a non-Python process needs to run our pythonfmu FMUs (docs/native.md)."""
    libdir, lib = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY")
    libpython = Path(libdir or "") / (lib or "")
    if not str(lib).endswith(".so") or not libpython.is_file():
        pytest.skip(f"this Python has no shared libpython ({libpython})")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "LD_"))}
    env["PATH"] = f"{Path(sys.prefix) / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}"
    env["LD_PRELOAD"] = str(libpython)
    env["OPENBLAS_NUM_THREADS"] = "1"
    return env


def _run_host(host, unzipdir, md, n, vrs, env, sets=()):
    cmd = [str(host), str(unzipdir), md.coSimulation.modelIdentifier, md.guid, repr(H), str(n),
           *[a for s in sets for a in s], *[str(v) for v in vrs]]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)


def _rows(stdout: str) -> list[list[float]]:
    rows = list(csv.reader(io.StringIO(stdout)))
    return [[float(x) for x in r] for r in rows[1:]]


def test_c_host_runs_a_pythonfmu_fmu(host, fmu_dir, tmp_path):
    """TargetTrajectory.fmu (pythonfmu) in a C process: the same numbers as in Python."""
    fmu = fmu_dir / "TargetTrajectory.fmu"
    unzipdir = tmp_path / "tt"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(unzipdir)
    md = read_model_description(str(fmu))
    outs = [v for v in md.modelVariables if v.causality == "output"]
    n = 2000
    proc = _run_host(host, unzipdir, md, n, [v.valueReference for v in outs], python_host_env())
    assert proc.returncode == 0, proc.stderr
    rows = _rows(proc.stdout)
    assert len(rows) == n + 1
    assert rows == _in_fmpy(fmu, n, outs)  # the same FMU in this (Python) process
    target = Target()
    for k, row in enumerate(rows):
        t = 0.0 if k == 0 else (k - 1) * H + H  # the FMU's time after doStep((k-1)h, h)
        assert row[0] == pytest.approx(k * H, abs=1e-12)
        assert row[1:] == target.outputs(t), k  # the model's own numbers, bit for bit
        analytic = [t, math.sin(t), 0, 1, math.cos(t), 0, 0, -math.sin(t), 0]
        assert row[1:] == pytest.approx(analytic, abs=1e-12)


def _in_fmpy(fmu, n, outs):
    """time + outputs after init and each doStep, the FMU loaded in this process by fmpy (via
    quadtrack.orchestration.fmi: one extraction per file and process, the library never
    unloaded)."""
    inst = FmuInstance("in_fmpy", FmuFile(fmu), _BOOK)
    vrs = (ctypes.c_uint * len(outs))(*[v.valueReference for v in outs])
    buf = (ctypes.c_double * len(outs))()
    inst.initialize(0.0)
    rows = []
    for k in range(n + 1):
        if k:
            inst.do_step((k - 1) * H, H)
        inst.get_real(vrs, buf, k * H)
        rows.append([k * H, *buf])
    inst.free()
    return rows


# lives as long as the process (fmpy's logger proxy keeps the last one); Plant reads it back
_BOOK = LogBook(keep=100_000)


def test_c_host_needs_libpython_for_pythonfmu(host, fmu_dir, tmp_path):
    fmu = fmu_dir / "TargetTrajectory.fmu"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp_path / "tt")
    md = read_model_description(str(fmu))
    env = python_host_env()
    del env["LD_PRELOAD"]
    proc = _run_host(host, tmp_path / "tt", md, 1, [0], env)
    assert proc.returncode == 3 and "undefined symbol: _Py" in proc.stderr


def test_c_host_runs_the_native_plant_without_python(host, native_fmu):
    md = read_model_description(str(native_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    u = [0.5 * 9.8 * 1.02, 1e-4, -2e-4, 3e-5, 0.01, -0.02, 0.0, 2e-4, 0.0, -3e-4]
    sets = [("-r", f"{vr[n]}={v!r}") for n, v in zip(QUADROTOR_PLANT.input_names, u, strict=True)]
    sets += [("-r", f"{vr['m']}=0.5"), ("-r", f"{vr['z0']}=2.0"), ("-i", f"{vr['d2_mode']}=1")]
    outs = [vr[n] for n in QUADROTOR_PLANT.output_names]
    env = {"PATH": "/usr/bin:/bin"}  # nothing of Python
    proc = _run_host(host, _unzipped(native_fmu), md, 1000, outs, env, sets)
    assert proc.returncode == 0, proc.stderr
    rows = _rows(proc.stdout)
    q = Quadrotor(z0=2.0, d2_mode=1)
    assert rows[0][1:] == q.outputs()
    for row in rows[1:]:
        assert row[1:] == step(q, 0.0, u, H)


def test_bench_step_costs_run(native_fmu, fmu_dir):
    from quadtrack.orchestration.bench.native import step_costs

    costs = step_costs({"py": fmu_dir / "QuadrotorPlant.fmu", "c": native_fmu}, 1, 50)
    assert all(min(c.values()) > 0 for c in costs.values()) and len(costs["c"]) == 3


# -- the project's FMU driver on the native plant: statuses and values in one place ----------------
def test_fmu_instance_tells_discard_error_and_fatal_apart(native_fmu):
    from quadtrack.orchestration.fmi import FmuDiscard, FmuFatal

    inst = FmuInstance("driver_status", FmuFile(native_fmu), _BOOK)
    try:
        inst.initialize(0.0, {"m": 0.5})
        inst.set_values({"U1": 4.9})
        inst.do_step(0.0, H)
        before = inst.get_values(QUADROTOR_PLANT.output_names)
        inst.set_values({"U2": 50.0})  # flips it within one long step: the plant discards it
        with pytest.raises(FmuDiscard) as discard:
            inst.do_step(H, 0.05)
        assert discard.value.status == DISCARD and not inst.fatal
        assert "answered Discard to fmi2DoStep(0.001, 0.05) at t=0.001 s" in str(discard.value)
        assert "left |phi| < pi/2" in str(discard.value)  # the FMU's own log line
        assert inst.get_values(QUADROTOR_PLANT.output_names) == before  # usable, state kept
        with pytest.raises(FmuError) as error:  # a fixed parameter after initialization
            inst.set_values({"m": 0.6}, t=H)
        assert error.value.status == ERROR and not isinstance(error.value, FmuDiscard)
        assert "answered Error to setting m=0.6 at t=0.001 s" in str(error.value)
        assert "parameter m is fixed" in str(error.value)
        with pytest.raises(FmuFatal) as fatal:  # no FMU call answers Fatal here: the class map
            inst.check(4, "fmi2DoStep", 0.002)
        assert fatal.value.status == 4 and inst.fatal  # free() must now leave it alone
        assert inst.check(1, "fmi2GetReal", 0.0) == 1  # a Warning passes
    finally:
        inst.fatal = False  # the native plant survives a Fatal we only pretended
        inst.free()


def test_fmu_instance_converts_values_by_their_type(native_fmu):
    inst = FmuInstance("driver_values", FmuFile(native_fmu), _BOOK)
    try:
        inst.setup(0.0, {"d2_mode": 1.0, "m": 1})  # Integer from a float, Real from an int
        inst.call("enterInitializationMode", 0.0)  # values can be read from here on
        assert inst.get_values(["d2_mode", "m"]) == [1, 1.0]
        assert type(inst.get_values(["d2_mode"])[0]) is int
        with pytest.raises(FmuError, match=r"driver_values\.d2_mode is an Integer; 0.5 is not"):
            inst.set_values({"d2_mode": 0.5})
        with pytest.raises(FmuError, match="driver_values has no variable 'mass'"):
            inst.set_values({"mass": 1.0})
        assert inst.get_values(["d2_mode"]) == [1]  # the refused values changed nothing
    finally:
        inst.free()
