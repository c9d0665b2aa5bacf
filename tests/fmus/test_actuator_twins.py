"""The plant's actuators (issue 31) in its FMUs: the Python FMUs (FMI 2.0 and 3.0) and their
native C twins give the in-process model's outputs bit for bit in every new mode (rotor limits,
motor lag, body torques, together), open loop and closed loop; the new parameters are in the
modelDescription with their ranges and refused outside them; Model Exchange refuses the rotors
in one line instead of ignoring them."""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest
from fmu_helpers import ERROR, OK, needs_gcc

from quadtrack.fmus.build import fmu_filename
from quadtrack.orchestration.fmi import FmuError, FmuFile, FmuInstance, LogBook
from quadtrack.plant import Quadrotor

pytestmark = needs_gcc

H = 1e-3
N = 300
M, G = 0.5, 9.8
MODES = {
    "ideal": {},
    "rotors": {"actuation": 1},
    "rotors-lag": {"actuation": 1, "tau_motor": 0.02},
    "body": {"torque_frame": 1},
    "all": {"actuation": 1, "tau_motor": 0.004, "torque_frame": 1, "thrust_to_weight": 1.6,
            "d2_mode": 1, "phi0": -0.1},
}


def inputs(t: float) -> list[float]:
    """Commands past what the rotors give, both ways (U1 from −0.5 to 2.5·m·g, torques beyond
    the mixer's limits), fast enough that the attitude stays small over N steps."""
    w = 2 * math.pi
    return [M * G * (1.0 + 1.5 * math.sin(w * 5 * t)), 0.3 * math.sin(w * 20 * t),
            0.2 * math.cos(w * 15 * t), 0.15 * math.sin(w * 10 * t),
            0.05, -0.02, 0.01, 0.1, -0.1, 0.05]


def in_process(params) -> list[list[float]]:
    q = Quadrotor(**params)
    rows = [q.outputs()]
    for k in range(N):
        q.advance(k * H, inputs(k * H), H)
        rows.append(q.outputs())
    return rows


def fmu_run(path, params) -> tuple[list[str], list[list[float]]]:
    inst = FmuInstance("plant", FmuFile(path), LogBook())
    try:
        inst.initialize(0.0, params, inputs=inputs(0.0))
        rows = [inst.get_outputs()]
        for k in range(N):
            inst.set_inputs(inputs(k * H), k * H)
            inst.do_step(k * H, H)
            rows.append(inst.get_outputs((k + 1) * H))
        return list(inst.outputs), rows
    finally:
        inst.free()


@pytest.fixture(scope="module")
def plants(fmu_dir, twins_dir):
    return {"python": fmu_dir / "QuadrotorPlant.fmu", "native": twins_dir / "QuadrotorPlantC.fmu",
            "python3": fmu_dir / fmu_filename("QuadrotorPlant", 3),
            "native3": twins_dir / "QuadrotorPlantC3.fmu"}


@pytest.mark.parametrize("mode", MODES)
def test_every_plant_fmu_equals_the_model_bit_for_bit(mode, plants):
    params = MODES[mode]
    ref = in_process(params)
    sat = [r[16] for r in ref]
    if params.get("actuation") == 1:
        assert 0.0 in sat and 1.0 in sat  # the run saturates, and not always
    else:
        assert set(sat) == {0.0}
    assert max(abs(r[7]) for r in ref) < 1.3 and ref[-1] != ref[0]  # it moves, in its domain
    for route, path in plants.items():
        names, rows = fmu_run(path, params)
        assert names[12:] == ["U1_applied", "U2_applied", "U3_applied", "U4_applied",
                              "saturated"]
        bad = [(k, names[i], a, b) for k, (ra, rb) in enumerate(zip(ref, rows, strict=True))
               for i, (a, b) in enumerate(zip(ra, rb, strict=True)) if a != b]
        assert not bad, (route, bad[:3])


def test_the_modes_differ_from_ideal(plants):
    """Each mode changes the trajectory (so the equalities above compare different runs)."""
    finals = {m: in_process(p)[-1] for m, p in MODES.items()}
    for m in ("rotors", "rotors-lag", "body"):
        assert np.max(np.abs(np.subtract(finals[m][:12], finals["ideal"][:12]))) > 1e-6, m


def test_the_new_parameters_are_described_with_their_ranges(plants):
    import fmpy

    md = fmpy.read_model_description(str(plants["native"]))
    v = {x.name: x for x in md.modelVariables}
    assert (v["actuation"].type, v["actuation"].start) == ("Integer", "0")
    assert (v["torque_frame"].type, v["torque_frame"].start) == ("Integer", "0")
    assert v["tau_motor"].unit == "s"
    assert (float(v["tau_motor"].min), float(v["tau_motor"].start)) == (0.0, 0.0)
    assert float(v["thrust_to_weight"].start) == 2.0
    assert (v["omega_max"].causality, v["omega_max"].unit) == ("calculatedParameter", "rad/s")
    assert v["saturated"].causality == "output"
    assert [x.name for x in md.modelVariables if x.derivative is not None][:1] == ["der(x)"]
    assert len(md.derivatives) == 12
    assert fmpy.validation.validate_fmu(str(plants["native"])) == []


@pytest.mark.parametrize("route", ["python", "native", "python3", "native3"])
@pytest.mark.parametrize("name,bad", [("actuation", 2), ("torque_frame", -1),
                                      ("tau_motor", -0.5), ("thrust_to_weight", 0.0)])
def test_out_of_range_values_are_refused_by_every_fmu(route, name, bad, plants):
    inst = FmuInstance("plant", FmuFile(plants[route]), LogBook())
    try:
        with pytest.raises(FmuError, match=name):
            inst.initialize(0.0, {name: bad}, inputs=inputs(0.0))
    finally:
        inst.free()


def test_omega_max_is_calculated_alike(plants):
    want = math.sqrt(1.7 * 0.6 * 9.8 / (4.0 * 3.13e-5))
    for route, path in plants.items():
        inst = FmuInstance("plant", FmuFile(path), LogBook())
        try:
            inst.initialize(0.0, {"thrust_to_weight": 1.7, "m": 0.6}, inputs=inputs(0.0))
            assert inst.get_values(["omega_max"]) == [want], route
        finally:
            inst.free()


@pytest.mark.slow
@pytest.mark.parametrize("case", ["ground", "aerial"])
def test_closed_loop_with_rotors_native_all_equals_python_bit_for_bit(case, fmu_dir, twins_dir,
                                                                      tmp_path):
    """PC&STSM with real rotors, a motor lag and body torques, 1 s at 1 ms: the all-native
    system records what the Python system records, and the paper's controller does ask for
    more than the rotors give."""
    from quadtrack.orchestration.catalog import native_system_file, parameter_path, system_file
    from quadtrack.orchestration.cosim import System, simulate

    for f in (*fmu_dir.glob("*.fmu"), *twins_dir.glob("*.fmu")):
        (tmp_path / f.name).symlink_to(f)
    start = {"QuadrotorPlant.actuation": 1, "QuadrotorPlant.tau_motor": 0.01,
             "QuadrotorPlant.torque_frame": 1}
    py = simulate(System.load(system_file("pcstsm", case), start_values=start,
                              fmu_dir=fmu_dir), 1.0, step=H)
    nat = simulate(System.load(native_system_file("pcstsm"), [parameter_path(case)],
                               start_values=start, fmu_dir=tmp_path), 1.0, step=H)
    assert nat.names == py.names and "saturated" in py.names
    assert py.data.shape == (1001, len(py.names))
    assert np.array_equal(nat.data, py.data)
    assert py["saturated"].max() == 1.0


def test_model_exchange_refuses_the_rotors_in_one_line(twins_dir):
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Model

    path = twins_dir / "QuadrotorPlantC.fmu"
    f_ = FmuFile(path)
    book = LogBook()
    holder = FmuInstance("holder", f_, book)  # for the extraction and the logger callbacks
    md = read_model_description(str(path))
    me = FMU2Model(guid=md.guid, unzipDirectory=str(f_.unzipdir), instanceName="me",
                   modelIdentifier=md.modelExchange.modelIdentifier)
    me.instantiate(callbacks=book.callbacks, loggingOn=True)
    f, c = me._functions, me.component
    vr = {v.name: v.valueReference for v in md.modelVariables}
    assert f["fmi2SetupExperiment"](c, 0, 0.0, 0.0, 0, 0.0) == OK
    assert f["fmi2SetInteger"](c, (ctypes.c_uint * 1)(vr["actuation"]), 1,
                               (ctypes.c_int * 1)(1)) == OK
    assert f["fmi2EnterInitializationMode"](c) == OK
    assert f["fmi2ExitInitializationMode"](c) == OK
    assert f["fmi2EnterContinuousTimeMode"](c) == OK
    dx = (ctypes.c_double * 12)()
    assert f["fmi2GetDerivatives"](c, dx, 12) == ERROR
    assert book.of("me")[-1] == ("[Error] QuadrotorPlant 'me' at t=0 s: actuation=1 (rotors) is "
                                 "available in Co-Simulation only, not Model Exchange")
    me.freeInstance()
    holder.free()
