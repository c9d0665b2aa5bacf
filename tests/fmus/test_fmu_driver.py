"""The one FMU driver, orchestration/fmi/ (issue 10): what FmuFile and FmuInstance offer the
tests and any other host besides the master's loop: FMUs opened from an unzip folder, one loaded
library shared by the instances of a file (and unloaded on request), logging off, FMI statuses
instead of exceptions, and the conveniences by name and by position.

The driver's status classes and value conversion are tested on the native plant in
tests/fmus/test_native.py (``test_fmu_instance_*``).
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import pytest
from fmu_helpers import needs_front, needs_gcc

from quadtrack.contract import step
from quadtrack.controllers.apfpc import APFPC
from quadtrack.fmus.reference import input_signal
from quadtrack.orchestration.fmi import (
    FmuDiscard,
    FmuError,
    FmuFatal,
    FmuFile,
    FmuInstance,
    LogBook,
    archive,
    logbook,
)
from quadtrack.plant.quadrotor import QUADROTOR_PLANT, Quadrotor
from quadtrack.plant.target import Target

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
H = 1e-3
PLANT = "QuadrotorPlant"


def _extract(fmu: Path, folder: Path) -> Path:
    with zipfile.ZipFile(fmu) as z:
        z.extractall(folder)
    return folder


def _run_plant(inst: FmuInstance, steps: int, t0: float = 0.0) -> list[list[float]]:
    """``steps`` steps of h = 1 ms on the reference inputs; the outputs after each."""
    out = []
    for k in range(steps):
        t = t0 + k * H
        inst.set_inputs(input_signal(PLANT, t), t)
        inst.do_step(t, H)
        out.append(inst.get_outputs(t + H))
    return out


def _model_run(model, steps: int, t0: float = 0.0) -> list[list[float]]:
    return [step(model, t0 + k * H, input_signal(PLANT, t0 + k * H), H) for k in range(steps)]


# -- an FMU from its unzip folder ------------------------------------------------------------------
def test_an_unzip_folder_is_used_in_place(fmu_dir, tmp_path):
    folder = _extract(fmu_dir / f"{PLANT}.fmu", tmp_path / "plant")
    extracted = dict(archive._EXTRACTED)
    f = FmuFile(folder)
    assert f.unzipdir == folder.resolve() and archive._EXTRACTED == extracted  # no copy
    assert f.md.modelName == PLANT and f.inputs == QUADROTOR_PLANT.input_names
    assert f.outputs == QUADROTOR_PLANT.output_names
    assert set(f.parameters) == set(QUADROTOR_PLANT.parameter_names)
    with FmuInstance("folder", f) as inst:
        inst.initialize(0.0, {"m": 0.6, "z0": 2.0})
        assert inst.get_outputs()[2] == 2.0
        assert _run_plant(inst, 50) == _model_run(Quadrotor(m=0.6, z0=2.0), 50)  # bit for bit
        assert inst.messages() == []


@pytest.mark.parametrize(("drop", "match"), [
    ("binaries/linux64/QuadrotorPlant.so",
     "no binaries/linux64/QuadrotorPlant.so in the folder"),
    ("resources/slavemodule.txt", "pythonfmu FMU without resources/slavemodule.txt"),
    ("modelDescription.xml", "a folder without modelDescription.xml"),
])
def test_a_damaged_unzip_folder_is_a_one_line_error(fmu_dir, tmp_path, drop, match):
    folder = _extract(fmu_dir / f"{PLANT}.fmu", tmp_path / "plant")
    (folder / drop).unlink()
    with pytest.raises(FmuError, match=match) as info:
        FmuFile(folder)
    assert "\n" not in str(info.value)


def test_a_pythonfmu_folder_with_a_space_is_refused_not_loaded(fmu_dir, tmp_path):
    """pythonfmu decodes only %20 in its resources URI: such a folder would crash the host."""
    folder = _extract(fmu_dir / f"{PLANT}.fmu", tmp_path / "with space")
    with pytest.raises(FmuError, match="plain ASCII folders without"):
        FmuFile(folder)


# -- one library for the instances of a file -------------------------------------------------------
def test_instances_of_one_file_share_its_library_and_keep_their_own_state(fmu_dir):
    f = FmuFile(fmu_dir / f"{PLANT}.fmu")
    a = FmuInstance("a", f)
    b = FmuInstance("b", f)
    try:
        assert f.live == 2
        assert a.slave.dll is b.slave.dll is f.load().dll  # loaded once
        assert a.fmi["fmi2DoStep"] is b.fmi["fmi2DoStep"]  # one function table
        assert a.c != b.c  # two components
        a.initialize(0.0, {"m": 0.5})
        b.initialize(0.0, {"m": 0.8, "z0": 2.0})
        ya, yb = [], []
        for k in range(100):  # interleaved
            t = k * H
            for inst, out in ((a, ya), (b, yb)):
                inst.set_inputs(input_signal(PLANT, t))
                inst.do_step(t, H)
                out.append(inst.get_outputs())
        assert ya == _model_run(Quadrotor(m=0.5), 100)
        assert yb == _model_run(Quadrotor(m=0.8, z0=2.0), 100)
        with pytest.raises(FmuError, match=r"2 instance\(s\) still use its library"):
            f.unload()
    finally:
        a.free()
        b.free(unload=True)  # the last one: the library goes, but pythonfmu's stays loaded
    assert f.live == 0 and not a.alive and not b.alive


def test_a_pythonfmu_library_is_dropped_not_unloaded_and_loads_again(fmu_dir):
    f = FmuFile(fmu_dir / f"{PLANT}.fmu")
    first = f.load()
    with FmuInstance("one", f) as inst:
        inst.initialize()
        y1 = _run_plant(inst, 20)
    assert f.unload() is False and not f.loaded  # not dlclosed: pythonfmu libraries stay
    assert f.load() is not first  # a new handle and function table
    with FmuInstance("two", f) as inst:
        inst.initialize()
        assert _run_plant(inst, 20) == y1 == _model_run(Quadrotor(), 20)
    assert f.unload() is False and f.unload() is False  # nothing loaded: nothing to do


@needs_gcc
def test_a_native_library_is_unloaded_and_loads_again(twins_dir):
    f = FmuFile(twins_dir / f"{PLANT}C.fmu")
    results = []
    for i in range(3):
        inst = FmuInstance(f"native{i}", f)
        inst.initialize(0.0, {"m": 0.7})
        results.append(_run_plant(inst, 20))
        inst.free(unload=True)  # dlclosed: the next instance loads it again
        assert f.live == 0 and not f.loaded
    assert results == [_model_run(Quadrotor(m=0.7), 20)] * 3
    assert f.unload() is False  # already unloaded


@needs_gcc
def test_an_instance_left_after_fatal_keeps_the_library(twins_dir):
    f = FmuFile(twins_dir / f"{PLANT}C.fmu")
    inst = FmuInstance("fatal", f)
    with pytest.raises(FmuFatal):  # no FMU call answers Fatal here: the driver's bookkeeping
        inst.check(FATAL, "fmi2DoStep", 0.0)
    inst.free(unload=True)  # leaked (pythonfmu would free twice), so the library stays
    assert not inst.alive and f.live == 1 and f.loaded
    with pytest.raises(FmuError, match=r"1 instance\(s\) still use its library"):
        f.unload()


@needs_front
# -- logging off -----------------------------------------------------------------------------------
@pytest.mark.parametrize("logging_on", [True, False])
def test_logging_off_still_delivers_errors_and_discards(fmu_dir, logging_on):
    """loggingOn reaches fmi2Instantiate; our FMUs log nothing below Discard, and what they
    log at Discard or worse reaches the host either way (the FMI front, docs/fmus.md)."""
    calls = []
    f = FmuFile(fmu_dir / f"{PLANT}.fmu")
    inst = FmuInstance("quiet", f, fmi_logger=calls.append, logging_on=logging_on)
    try:
        assert calls[0].startswith("fmi2Instantiate(") and f"loggingOn={logging_on})" in calls[0]
        inst.initialize(0.0, {"phi0": 0.0, "theta0": 0.0})
        assert inst.status_of(inst.set_values, {"m": 0.6}) == ERROR  # fixed after init
        assert inst.status_of(inst.reset) == OK
        inst.initialize(0.0, {"phi0": 0.0, "theta0": 0.0})
        inst.set_inputs([4.9, 0.0, 1000.0] + [0.0] * 7)  # U3 = 1 kN·m: θ leaves its range
        assert inst.status_of(inst.do_step, 0.0, 1e-2) == DISCARD
        got = [(s, m.split(":")[0]) for s, _, m in inst.logbook.entries["quiet"]]
        assert got == [(ERROR, "QuadrotorPlant 'quiet'"),
                       (DISCARD, "QuadrotorPlant 'quiet' step t=0 s, h=0.01 s discarded")]
    finally:
        inst.free()


@needs_front
# -- statuses instead of exceptions ----------------------------------------------------------------
def test_status_of_gives_each_fmi_status_and_raises_what_is_not_one(fmu_dir):
    with FmuInstance("status", fmu_dir / f"{PLANT}.fmu") as inst:
        # a refused call answers Error and puts the instance in Error (docs/fmus.md)
        assert inst.status_of(inst.do_step, 0.0, H) == ERROR
        (refusal,) = inst.messages(ERROR)
        assert refusal.startswith("QuadrotorPlant 'status': fmi2DoStep is not allowed in state "
                                  "Instantiated (call fmi2ExitInitializationMode first)")
        assert inst.status_of(inst.setup, 0.0) == ERROR  # in Error now
        assert inst.status_of(inst.reset) == OK
        inst.logbook.clear("status")
        assert inst.messages() == [] and "status" not in inst.logbook.worst
        assert inst.status_of(inst.initialize, 0.0, {"m": 0.55}) == OK
        assert inst.status_of(inst.get_values, ["m", "d2_mode"]) == OK
        assert inst.status_of(inst.check, WARNING, "a call", 0.0) == WARNING  # passes
        with pytest.raises(FmuDiscard) as exc:  # what status_of turns into a number
            inst.set_inputs([4.9, 50.0] + [0.0] * 8)
            inst.do_step(0.0, 0.05)
        assert exc.value.status == DISCARD and "left |phi| < pi/2" in str(exc.value)
        assert inst.status_of(inst.do_step, 0.0, 0.05) == DISCARD
        assert inst.status_of(inst.do_step, 0.0, H) == OK  # a Discard leaves it usable
        # no FMI status to give: an unknown name, a wrong type, a wrong count of inputs
        with pytest.raises(FmuError, match="status has no variable 'mass'"):
            inst.status_of(inst.set_values, {"mass": 1.0})
        with pytest.raises(FmuError, match=r"status\.d2_mode is an Integer; 0\.5 is not"):
            inst.status_of(inst.set_values, {"d2_mode": 0.5})
        with pytest.raises(FmuError, match="status has 10 inputs; 2 values given"):
            inst.status_of(inst.set_inputs, [1.0, 2.0])
        assert inst.messages() == [inst.messages(DISCARD)[0]] * 2  # the two Discards only


@needs_front
# -- conveniences ----------------------------------------------------------------------------------
def test_values_of_one_type_go_in_one_call(fmu_dir):
    """set_values/get_values make one call per FMI type, so that a relation between two
    values is checked on both (our FMUs apply a call whole or not at all)."""
    calls = []
    name = "APFPCPositionController"
    with FmuInstance("apf", fmu_dir / f"{name}.fmu", fmi_logger=calls.append) as inst:
        u = input_signal(name, 0.0)
        inst.initialize(0.0, inputs=u)
        calls.clear()
        inst.set_values({"k": 12.0, "rho_d": 2.5})  # tunable: one fmi2SetReal with both
        assert [c.split("(")[0] for c in calls] == ["fmi2SetReal"]
        assert "nvr=2" in calls[0] and "value=[12.0, 2.5]" in calls[0]
        calls.clear()
        values = inst.get_values(["rho_d", "k", "b"])
        assert [c.split("(")[0] for c in calls] == ["fmi2GetReal"]
        assert values[:2] == [2.5, 12.0] and values[2] == APFPC(k=12.0, rho_d=2.5).b
        # a pair that breaks rho_min < rho_d is refused whole: k keeps 12
        assert inst.status_of(inst.set_values, {"k": 11.0, "rho_d": 0.5}) == ERROR
        assert inst.get_values(["k", "rho_d"]) == [12.0, 2.5]


def test_initialize_with_inputs_and_serialized_state_into_another_instance(fmu_dir):
    name = "APFPCPositionController"
    f = FmuFile(fmu_dir / f"{name}.fmu")
    u = input_signal(name, 0.25)
    params = {"rho_d": 1.7}
    with FmuInstance("a", f) as a, FmuInstance("b", f) as b:
        assert a.inputs == f.inputs and a.outputs == f.outputs and a.parameters == f.parameters
        a.initialize(0.25, params, inputs=u)  # inputs set in initialization mode
        model = APFPC(**params)
        assert a.get_outputs() == model.outputs(0.25, u)
        for k in range(200):
            t = 0.25 + k * H
            a.set_inputs(input_signal(name, t))
            a.do_step(t, H)
            model.advance(t, input_signal(name, t), H)
        saved = a.get_state()
        blob = a.serialize(saved)
        a.free_state(saved)
        assert json.loads(blob.rstrip(b"\0"))["version"] == 2
        b.initialize(0.0, params)
        state = b.deserialize(blob)
        b.set_state(state)
        b.free_state(state)
        t = 0.25 + 200 * H
        for inst in (a, b):
            inst.set_inputs(input_signal(name, t))
            inst.do_step(t, H)
        model.advance(t, input_signal(name, t), H)
        assert a.get_outputs() == b.get_outputs() == model.outputs(t + H, input_signal(name, t))


@needs_front
def test_an_instance_without_a_logbook_has_its_own_and_closes_it(fmu_dir):
    inst = FmuInstance("own", fmu_dir / "TargetTrajectory.fmu")
    key = inst.logbook.key
    assert key in logbook._SINKS
    inst.initialize()
    assert inst.status_of(inst.exit_initialization_mode) == ERROR
    inst.free()
    assert key not in logbook._SINKS  # closed with the instance
    assert len(inst.messages(ERROR)) == 1  # still readable
    assert "fmi2ExitInitializationMode is not allowed in state StepComplete" in \
        inst.messages(ERROR)[0]
    shared = LogBook()
    try:
        with FmuInstance("in_shared", fmu_dir / "TargetTrajectory.fmu", shared) as inst:
            inst.initialize(0.5)
            y = inst.get_outputs()
        assert shared.key in logbook._SINKS  # a book passed in is the caller's to close
        assert y == Target().outputs(0.5)
    finally:
        shared.close()


def test_the_loop_calls_hold_the_gil_for_pythonfmu_fmus_only(fmu_dir, twins_dir):
    """The raw calls of the master's loop (``FmuInstance.raw``) keep the GIL for pythonfmu
    FMUs (``fmu.keeps_gil``) and release it for the others; statuses still come through them
    as return values: a refused step answers fmi2Error, a diverging one fmi2Discard, and the
    instance logs why."""
    import ctypes

    pythonapi = ctypes._FUNCFLAG_PYTHONAPI
    py = FmuInstance("py", fmu_dir / f"{PLANT}.fmu")
    native = FmuInstance("c", twins_dir / f"{PLANT}C.fmu")
    try:
        assert all(type(f)._flags_ & pythonapi for f in py.raw)
        assert not any(type(f)._flags_ & pythonapi for f in native.raw)
        for inst in (py, native):
            inst.initialize(0.0)
            assert inst.raw.do_step(inst.c, 0.0, H, 1) == OK
            assert inst.get_outputs()[2] < 1.5  # no thrust: z fell from z0 = 1.5 m
        assert py.raw.do_step(py.c, H, -1.0, 1) == ERROR
        assert any("communication step size -1.0" in m for m in py.messages(ERROR))
        py.reset()
        py.initialize(0.0, {"phi0": 1.5})
        u = (ctypes.c_double * 10)(*([0.0] * 4 + [0.0] * 3 + [1e4, 0.0, 0.0]))
        ivr = py.refs(py.inputs)
        assert py.raw.set_real(py.c, ivr, 10, u) == OK
        assert py.raw.do_step(py.c, 0.0, 0.01, 1) == DISCARD  # φ leaves |φ| < π/2
        assert any("discarded" in m for m in py.messages(DISCARD))
    finally:
        py.free()
        native.free()
