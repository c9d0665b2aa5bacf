"""The clocked Python FMI 3.0 controllers (issue 32, item 2): ``<Block>3Clocked.fmu``, the
Python FMU behind the clocked front (fmus/shim/qt_clocked_front.h), which holds event mode,
the clock, its interval and the tick's outputs as the clocked twin (``<Block>C3Clocked.fmu``)
answers them.

fmpy validate finds nothing and the clock's part of the modelDescription is the twin's; the
shipped clocked system of the Python FMUs equals the clocked twins' bit for bit (Gauss-Seidel,
both rate pairs of tests/fmus/test_clocks.py); one controller driven by hand through fmpy's
FMU3Slave, tick by tick, gives the master's outputs; the calls of event mode and the clock
answer in every state as the twin's do (status and line); a tick off the clock's instants is
refused with a line."""

from __future__ import annotations

import ctypes
import shutil
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from fmu_helpers import fmu3_slave, tick_by_hand, value_references

from quadtrack.fmus import clocks, fingerprint
from quadtrack.fmus.blocks import entry
from quadtrack.fmus.build import clocked_current, clocked_filename, clocked_inputs, fmu_filename
from quadtrack.fmus.clocks import BLOCKS, CLOCK_NAME, INTERVAL
from quadtrack.fmus.native.build import CLOCKED_BY_NAME
from quadtrack.orchestration.cosim import System, simulate
from quadtrack.orchestration.fmi import FmuFile
from quadtrack.paths import SYSTEMS_DIR

H = 1e-3
RATES = {"APFPCPositionController": 100.0, "STSMAttitudeController": 500.0}
#: the block every case of the call-in-state matrix runs on in the default tier
MAIN = "STSMAttitudeController"
EXHAUSTIVE = pytest.mark.exhaustive


def _python(fmu_dir: Path, block: str) -> Path:
    return fmu_dir / clocked_filename(block)


def _twin(twins_dir: Path, block: str) -> Path:
    return twins_dir / f"{CLOCKED_BY_NAME[block].model_identifier}.fmu"


@pytest.fixture(scope="module")
def systems(all_dir):
    return {"twins": System.load(SYSTEMS_DIR / "pcstsm-fmi3-clocked.ssd", fmu_dir=all_dir),
            "python": System.load(SYSTEMS_DIR / "pcstsm-fmi3-clocked-python.ssd",
                                  fmu_dir=all_dir)}


# -- what it declares -----------------------------------------------------------------------------
def _clock_part(path: Path) -> dict:
    """The clock's part of a modelDescription: the clock and T_tick elements, the clocked
    variables' (name, variability, clocks), event mode, the initial unknowns' references."""
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    mv = root.find("ModelVariables")
    clocked = [(v.get("name"), v.get("variability"), v.get("clocks")) for v in mv
               if v.get("causality") in ("input", "output")]
    named = {v.get("name"): dict(v.attrib) for v in mv}
    return {"clock": named[CLOCK_NAME], "interval": named[INTERVAL.name], "clocked": clocked,
            "event": root.find("CoSimulation").get("hasEventMode"),
            "initial": [u.get("valueReference")
                        for u in root.find("ModelStructure").iter("InitialUnknown")]}


@pytest.mark.parametrize("block", BLOCKS)
def test_fmpy_validate_finds_nothing_and_the_clock_is_the_twins(fmu_dir, twins_dir, block):
    path = _python(fmu_dir, block)
    assert validate_fmu(str(path)) == []
    assert _clock_part(path) == _clock_part(_twin(twins_dir, block))  # fmus/clocks.py: one part
    f = FmuFile(path)
    assert f.clocks == (CLOCK_NAME,)
    md = read_model_description(str(path))
    assert md.instantiationToken != read_model_description(
        str(fmu_dir / fmu_filename(block, 3))).instantiationToken
    with zipfile.ZipFile(path) as z:  # Linux only: pythonfmu3's Windows library has no clocks
        assert not [n for n in z.namelist() if n.startswith("binaries/x86_64-windows")]


# -- the master ----------------------------------------------------------------------------------
def _same(a, b) -> list[str]:
    assert a.names == b.names
    return [n for n in a.names if not np.array_equal(a[n], b[n])]


@pytest.mark.parametrize("rates", [RATES, {}], ids=["100-500Hz", "equal"])
def test_the_python_clocked_system_equals_the_clocked_twins(systems, rates):
    """Gauss-Seidel: pcstsm-fmi3-clocked-python (every block its FMI 3.0 Python FMU, the
    controllers clocked) gives pcstsm-fmi3-clocked's results bit for bit, every column, every
    row; the slower controller really holds (U1 changes at its 10 ms ticks only)."""
    ref = simulate(systems["twins"], 0.3, step=H, rates=rates)
    got = simulate(systems["python"], 0.3, step=H, rates=rates)
    assert _same(ref, got) == []
    assert got.meta.get("rates", {}) == ref.meta.get("rates", {})
    if rates:
        changes = np.flatnonzero(np.diff(got["U1"])) + 1
        assert len(changes) > 10 and np.all(changes % 10 == 0)


def test_one_python_controller_by_hand_gives_the_masters_outputs(systems, fmu_dir):
    """STSM at 500 Hz through fmpy's FMU3Slave, tick by tick, with the inputs the master's
    run of the Python clocked system recorded: every tick's outputs equal the master's."""
    run = simulate(systems["python"], 0.1, step=H, rates=RATES)
    name = "STSMAttitudeController"
    tick_by_hand(_python(fmu_dir, name), systems["python"].components[name], run,
                 RATES[name], H, every=2)


def test_a_tick_off_the_clocks_instants_is_refused(fmu_dir):
    """The Python model's time is where its last step ended: a tick after skipped ones is
    refused with a line (the twin would take it), the outputs held until then."""
    name = "APFPCPositionController"
    slave, md, log = fmu3_slave(_python(fmu_dir, name), "skip")
    outs = value_references(md, [v.name for v in md.modelVariables if v.causality == "output"])
    slave.enterInitializationMode(startTime=0.0)
    slave.exitInitializationMode()
    y0 = slave.getFloat64(outs)
    slave.updateDiscreteStates()
    slave.enterStepMode()
    for k in range(3):  # three base steps without a tick: the outputs stay
        slave.doStep(k * H, H)
        assert slave.getFloat64(outs) == y0
    slave.enterEventMode()
    slave.setClock(value_references(md, [CLOCK_NAME]), [True])
    with pytest.raises(Exception, match="fmi3UpdateDiscreteStates"):
        slave.updateDiscreteStates()
    assert ("the clock tick ticks at t=0.003 s, but the controller's last step ended at "
            "t=0.0 s" in log[-1]), log
    slave.freeInstance()


def test_without_event_mode_the_fmu_says_what_to_run(fmu_dir):
    with pytest.raises(RuntimeError, match="Failed to instantiate FMU") as err:
        fmu3_slave(_python(fmu_dir, "SMC2Controller"), "plain", event_mode=False)
    assert clocks.NO_EVENT_MODE.format(fmu="SMC2Controller3.fmu") in str(err.value)


def test_a_serialized_state_holds_the_fronts_part(fmu_dir):
    """A state saved in Event Mode with the clock active (the front's part: the state, the
    flag, the times, the held outputs), serialized and read back into a fresh instance, ticks
    as the original does; bytes without the front's part are refused when set, nothing
    changed."""
    name = "SMC2Controller"
    a, md, _ = fmu3_slave(_python(fmu_dir, name), "a")
    b, _, log_b = fmu3_slave(_python(fmu_dir, name), "b")
    ins = value_references(md, [v.name for v in md.modelVariables if v.causality == "input"
                   and v.type != "Clock"])
    outs = value_references(md, [v.name for v in md.modelVariables if v.causality == "output"])
    (clock,) = value_references(md, [CLOCK_NAME])
    for s in (a, b):
        s.enterInitializationMode(startTime=0.0)
        s.exitInitializationMode()
    a.setFloat64(ins, [0.1 * (j + 1) for j in range(len(ins))])
    a.setClock([clock], [True])
    blob = a.serializeFMUState(a.getFMUState())
    a.updateDiscreteStates()
    y = a.getFloat64(outs)
    b.setFMUState(b.deserializeFMUState(blob))
    b.updateDiscreteStates()  # the clock was active in the state: this is the tick
    assert b.getFloat64(outs) == y
    with pytest.raises(Exception, match="fmi3SetFMUState"):
        b.setFMUState(b.deserializeFMUState(blob[8 + 4:]))
    assert "not a valid state of this FMU (it does not start with the clocked front's part)" \
        in log_b[-1]
    a.freeInstance()
    b.freeInstance()


# -- the call sequence of event mode and the clock, against the twin ----------------------------
#: the states a case starts in, each reached by these calls after instantiation
PATHS = {
    "Instantiated": [],
    "InitializationMode": ["init"],
    "EventMode": ["init", "exit"],
    "StepMode": ["init", "exit", "step_mode"],
    "Terminated": ["init", "exit", "terminate"],
    "Error": ["init", "exit", "step_mode", "step_mode"],  # fmi3EnterStepMode twice: refused
}


def _vrs(*vrs):
    return (ctypes.c_uint32 * len(vrs))(*vrs)


def _interval(slave, clock) -> tuple[float, int]:
    """fmi3GetIntervalDecimal of the clock: (interval s, qualifier)."""
    interval, qualifier = (ctypes.c_double * 1)(), (ctypes.c_int * 1)()
    slave.getIntervalDecimal(_vrs(clock), interval, qualifier)
    return interval[0], qualifier[0]


def _shift(slave, clock) -> float:
    shift = (ctypes.c_double * 1)()
    slave.getShiftDecimal(_vrs(clock), shift)
    return shift[0]


def _calls(md):
    """name -> f(slave): every call of event mode and the clock, and the others whose answer
    the front gives for the clocked FMU (T_tick, fmi3DoStep, initialization)."""
    clock, interval = value_references(md, [CLOCK_NAME, INTERVAL.name])
    out = value_references(md, [v.name for v in md.modelVariables if v.causality == "output"])[:1]
    ins = value_references(md, [v.name for v in md.modelVariables if v.causality == "input"
                   and v.type != "Clock"])[:1]
    return {
        "init": lambda s: s.enterInitializationMode(startTime=0.0),
        "exit": lambda s: s.exitInitializationMode(),
        "step_mode": lambda s: s.enterStepMode(),
        "event_mode": lambda s: s.enterEventMode(),
        "set_clock": lambda s: s.setClock([clock], [True]),
        "get_clock": lambda s: s.getClock([clock]),
        "update": lambda s: s.updateDiscreteStates(),
        "interval": lambda s: _interval(s, clock),
        "shift": lambda s: _shift(s, clock),
        "set_interval": lambda s: s.setIntervalDecimal(_vrs(clock), (ctypes.c_double * 1)(0.01)),
        "do_step": lambda s: s.doStep(0.0, H),
        "set_T_tick": lambda s: s.setFloat64([interval], [0.002]),
        "bad_T_tick": lambda s: s.setFloat64([interval], [0.0]),
        "get_T_tick": lambda s: s.getFloat64([interval]),
        "get_output": lambda s: s.getFloat64(out),
        "terminate": lambda s: s.terminate(),
        # a careless host's calls, checked by the front's guard (qt_guard.h) as the twin's
        "float_of_clock": lambda s: s.getFloat64([clock]),
        "unknown_vr": lambda s: s.getFloat64([999]),
        "clock_of_float": lambda s: s.setClock([interval], [True]),
        "set_input": lambda s: s.setFloat64(ins, [1.0]),
    }


def _answer(slave, log, call) -> tuple[str, str]:
    """(status word, the log line after the instance's name) of one call."""
    n = len(log)
    try:
        value = call(slave)
        status = "OK"
    except Exception as exc:  # fmpy raises on Error
        value, status = None, str(exc).split(":")[0]
    line = log[-1].split("': ", 1)[-1] if len(log) > n else ""
    return status if value is None else f"{status} {value!r}", line


CALL_NAMES = ("event_mode", "step_mode", "set_clock", "get_clock", "update", "interval", "shift",
              "set_interval", "do_step", "set_T_tick", "bad_T_tick", "get_T_tick", "get_output",
              "set_input", "init", "exit", "float_of_clock", "unknown_vr", "clock_of_float")
#: the lines the Python front cannot word as the twin (the slave's prefix, documented)
DIFFERS = {"bad_T_tick"}


def _cases():
    out = []
    for block in BLOCKS:
        marks = () if block == MAIN else EXHAUSTIVE
        out.append(pytest.param(block, marks=marks, id=block))
    return out


@pytest.mark.parametrize("block", _cases())
def test_event_mode_calls_in_every_state_answer_as_the_twin(fmu_dir, twins_dir, block):
    """Every call of event mode and the clock (and T_tick, fmi3DoStep, initialization) in
    every state: the Python clocked FMU answers with the twin's status, value and line."""
    made = {}
    for which, path in (("python", _python(fmu_dir, block)), ("twin", _twin(twins_dir, block))):
        slave, md, log = fmu3_slave(path, "c")
        calls = _calls(md)
        for state, path_calls in PATHS.items():
            for name in CALL_NAMES:
                slave.reset()
                for step in path_calls:
                    _answer(slave, log, calls[step])
                made[which, state, name] = _answer(slave, log, calls[name])
        slave.freeInstance()
    py = {k[1:]: v for k, v in made.items() if k[0] == "python"}
    # what the answers are (fmus/states.py's words; the interval T_tick, new in initialization)
    assert py["EventMode", "do_step"][1] == ("fmi3DoStep is not allowed in state EventMode "
                                             "(initialization is over; fmi3Reset starts over)")
    assert py["StepMode", "set_clock"][1] == ("fmi3SetClock is not allowed in state StepMode "
                                              "(call fmi3EnterEventMode first)")
    assert py["InitializationMode", "interval"][0] == f"OK {(INTERVAL.default, 2)!r}"
    assert py["EventMode", "interval"][0] == f"OK {(INTERVAL.default, 1)!r}"
    assert py["StepMode", "do_step"] == (f"OK {(False, False, False, H)!r}", "")
    assert py["EventMode", "set_T_tick"][1] == ("parameter T_tick is fixed; it can only be set "
                                                "before fmi3ExitInitializationMode")
    assert py["Instantiated", "bad_T_tick"][1] == ("parameter T_tick=0.0 must be > 0; the value "
                                                   "was not applied")
    diffs = [(state, name, made["python", state, name], made["twin", state, name])
             for state in PATHS for name in CALL_NAMES
             if made["python", state, name] != made["twin", state, name]
             and not (name in DIFFERS and made["python", state, name][0]
                      == made["twin", state, name][0])]
    assert diffs == []


# -- the incremental build -----------------------------------------------------------------------
def test_the_clocked_fmu_is_rebuilt_when_its_python_fmu_is(fmu_dir, tmp_path):
    """Its fingerprint covers the FMI 3.0 Python FMU it is made from: current as built, stale
    when that FMU changed."""
    from quadtrack.fmus.build import c_compiler

    cc = c_compiler()
    spec = entry(MAIN)
    for name in (fmu_filename(MAIN, 3), clocked_filename(MAIN)):
        shutil.copy(fmu_dir / name, tmp_path / name)
    fingerprint.record(tmp_path / clocked_filename(MAIN), clocked_inputs(spec, tmp_path, cc))
    assert clocked_current(spec, tmp_path, cc)
    with zipfile.ZipFile(tmp_path / fmu_filename(MAIN, 3), "a") as z:
        z.writestr("documentation/x.txt", "changed")
    assert not clocked_current(spec, tmp_path, cc)
