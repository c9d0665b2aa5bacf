"""The FMI 2.0 Co-Simulation call sequence of every Python FMU (issue 9), and the same for its
FMI 3.0 FMU (issue 23): which call is allowed in which state, what a refused call does
(status, the one log line, nothing changed, no step until fmi2Reset), tunable parameters
between steps, and corrupted serialized states.

The expected messages are written out here on purpose (not imported from fmus/runtime.py):
they are the contract the native plant shares. They are written in FMI 2.0 names; an FMI 3.0
FMU says the same in its names (:func:`spoken`), and has no fmi3SetupExperiment.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from fmu_helpers import ERROR, OK, status_of, unzipped

from quadtrack.controllers.apfpc import APFPC
from quadtrack.controllers.stsm import STSM
from quadtrack.fmus.blocks import entries, entry
from quadtrack.fmus.reference import START, STEP, input_signal, reference_run
from quadtrack.orchestration.fmi import FmuFile, FmuInstance

NAMES = [s.name for s in entries()]
VERSIONS = (2, 3)
I, N, S, T, E = "Instantiated", "InitializationMode", "StepComplete", "Terminated", "Error"
STATES = (I, N, S, T, E)

# per block: a fixed parameter, a tunable parameter (each with a valid new value), an output
FIXED = {"QuadrotorPlant": ("m", 0.6), "APFPCPositionController": ("rho_max", 6.0),
         "STSMAttitudeController": ("Ixx", 0.005), "SMC2Controller": ("variant", 0)}
TUNABLE = {"TargetTrajectory": ("x_amp", 0.5), "PaperDisturbance": ("scale", 0.5),
           "APFPCPositionController": ("k", 12.0), "STSMAttitudeController": ("k1", 0.7),
           "SMC2Controller": ("eta1", 2.0)}
GARBAGE = b"\x00not json at all\xff"

ALL = set(STATES)
ALLOWED = {
    "setupExperiment": {I}, "enterInitializationMode": {I}, "exitInitializationMode": {N},
    "doStep": {S}, "set_fixed": {I, N}, "set_tunable": {I, N, S}, "set_input": {I, N, S},
    "set_output": set(), "get": {N, S, T, E}, "terminate": {S, E}, "reset": ALL,
    "getFMUstate": ALL - {T}, "setFMUstate": ALL - {T}, "set_garbage_state": set(),
}
# the state an allowed call leaves the instance in (default: where it was)
NEXT = {("enterInitializationMode", I): N, ("exitInitializationMode", N): S,
        ("terminate", S): T, ("terminate", E): T, ("setFMUstate", I): S, ("setFMUstate", N): S,
        ("setFMUstate", E): S, **{("reset", s): I for s in STATES}}
FMI_CALL = {"setupExperiment": "fmi2SetupExperiment",
            "enterInitializationMode": "fmi2EnterInitializationMode",
            "exitInitializationMode": "fmi2ExitInitializationMode", "doStep": "fmi2DoStep",
            "set_fixed": "fmi2SetReal", "set_tunable": "fmi2SetReal", "set_input": "fmi2SetReal",
            "set_output": "fmi2SetReal", "get": "fmi2GetReal", "terminate": "fmi2Terminate",
            "getFMUstate": "fmi2GetFMUstate", "setFMUstate": "fmi2SetFMUstate",
            "set_garbage_state": "fmi2SetFMUstate"}
BEFORE = "only allowed before fmi2EnterInitializationMode; fmi2Reset starts over"
HINT = {
    I: {"exitInitializationMode": "call fmi2EnterInitializationMode first",
        "get": "call fmi2EnterInitializationMode first",
        "doStep": "call fmi2ExitInitializationMode first",
        "terminate": "call fmi2ExitInitializationMode first"},
    N: {"setupExperiment": BEFORE, "enterInitializationMode": BEFORE,
        "doStep": "call fmi2ExitInitializationMode first",
        "terminate": "call fmi2ExitInitializationMode first"},
    S: {"setupExperiment": BEFORE, "enterInitializationMode": BEFORE,
        "exitInitializationMode": "initialization is over; fmi2Reset starts over"},
}


def _applicable(name: str, call: str) -> bool:
    block = entry(name).block
    return {"set_fixed": name in FIXED, "set_tunable": name in TUNABLE,
            "set_input": bool(block.inputs)}.get(call, True)


CASES = [(v, n, s, c) for v in VERSIONS for n in NAMES for s in STATES for c in ALLOWED
         if _applicable(n, c) and not (v == 3 and c == "setupExperiment")]

# FMI 3.0's names where they are not FMI 2.0's with fmi3 for fmi2
FMI3_NAMES = {"fmi2SetReal": "fmi3SetFloat64", "fmi2GetReal": "fmi3GetFloat64",
              "fmi2SetInteger": "fmi3SetInt32", "fmi2GetInteger": "fmi3GetInt32",
              "fmi2GetFMUstate": "fmi3GetFMUState", "fmi2SetFMUstate": "fmi3SetFMUState",
              "StepComplete": "StepMode"}


def spoken(text: str, fmi: int) -> str:
    """``text`` (FMI 2.0 names) as an FMU of FMI version ``fmi`` says it."""
    if fmi == 2:
        return text
    for old, new in FMI3_NAMES.items():
        text = text.replace(old, new)
    return text.replace("fmi2", "fmi3")


def fmu_name(name: str, fmi: int) -> str:
    return f"{name}.fmu" if fmi == 2 else f"{name}{fmi}.fmu"


# -- fixtures and helpers ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def both(fmu_dir, tmp_path_factory) -> dict[tuple[str, int], FmuFile]:
    """(name, FMI version) -> the FmuFile of its unzip folder: the library loaded once, for
    every instance."""
    root = tmp_path_factory.mktemp("seq")
    return {(name, v): unzipped(fmu_dir / fmu_name(name, v), root / f"{name}{v}")
            for name in NAMES for v in VERSIONS}


@pytest.fixture(scope="module", params=VERSIONS, ids=lambda v: f"fmi{v}")
def fmi(request) -> int:
    """The FMI version of the FMUs a test drives (every scenario test runs for both)."""
    return request.param


@pytest.fixture(scope="module")
def fmus(both, fmi) -> dict[str, FmuFile]:
    """name -> the FmuFile of the FMU of version ``fmi``."""
    return {name: both[(name, fmi)] for name in NAMES}


@pytest.fixture(scope="module")
def references():
    """name -> the in-process outputs at the first four communication points."""
    return {n: [list(y) for y in reference_run(entry(n), stop=START + 3 * STEP)[2]]
            for n in NAMES}


@pytest.fixture(scope="module")
def donor_blobs(both):
    """(name, version) -> a serialized FMU state (StepComplete, after one step) of another
    instance."""
    out = {}
    for key, f in both.items():
        name = key[0]
        d = FmuInstance("donor", f)
        try:
            to_step_complete(d, name)
            state = d.get_state()
            out[key] = d.serialize(state)
            d.free_state(state)
        finally:
            d.free()
    return out


def new(fmus, name, inst="seq") -> FmuInstance:
    return FmuInstance(inst, fmus[name])


def refused(status: int) -> bool:
    """A refused call answers fmi2Error (the shim turns the slave's error line into it)."""
    return status >= ERROR


def to_step_complete(inst: FmuInstance, name: str) -> None:
    inst.initialize(START, inputs=input_signal(name, START))
    inst.set_inputs(input_signal(name, START))
    inst.do_step(START, STEP)


def bring_to(inst: FmuInstance, name: str, state: str) -> None:
    """Drive a fresh instance into ``state`` through allowed calls only (Error: one refusal)."""
    if state == I:
        return
    if state == N:
        inst.setup(START)
        inst.enter_initialization_mode(START)
        return
    to_step_complete(inst, name)
    if state == T:
        inst.terminate()
    elif state == E:
        status_of(inst.enter_initialization_mode)  # refused: into Error
    assert len(inst.messages(ERROR)) == (state == E)


def snapshot(inst: FmuInstance, state: str):
    """What a refused call must not change: every variable (Terminated: no FMU state there), or
    the whole serialized FMU state except the call-sequence state and the error text."""
    if state == T:
        return inst.get_values(_reals(inst))
    st = inst.get_state()
    data = json.loads(inst.serialize(st).rstrip(b"\0"))
    inst.free_state(st)
    for key in ("phase", "failed"):
        data.pop(key)
    return data


def _reals(inst: FmuInstance) -> list[str]:
    return [v.name for v in inst.file.md.modelVariables if v.type in ("Real", "Float64")]


def phase_of(inst: FmuInstance) -> str:
    st = inst.get_state()
    data = json.loads(inst.serialize(st).rstrip(b"\0"))
    inst.free_state(st)
    return STATES[data["phase"]]


LIFE_CYCLE = {"enterInitializationMode": "enter_initialization_mode",
              "exitInitializationMode": "exit_initialization_mode", "terminate": "terminate",
              "reset": "reset"}  # the FmuInstance method of each call


def make_call(inst: FmuInstance, name: str, call: str, donor: bytes) -> int:
    """Run one call; its FMI status."""
    block = entry(name).block
    if call == "setupExperiment":
        return status_of(inst.setup, START)
    if call in LIFE_CYCLE:
        return status_of(getattr(inst, LIFE_CYCLE[call]))
    if call == "doStep":
        return status_of(inst.do_step, START + STEP, STEP)
    if call == "set_fixed":
        return status_of(inst.set_values, dict([FIXED[name]]))
    if call == "set_tunable":
        return status_of(inst.set_values, dict([TUNABLE[name]]))
    if call == "set_input":
        return status_of(inst.set_inputs, input_signal(name, 0.5))
    if call == "set_output":
        return status_of(inst.set_values, {block.output_names[0]: 1.0})
    if call == "get":
        return status_of(inst.get_values, block.output_names)
    if call == "getFMUstate":
        got = []
        status = inst.status_of(lambda: got.append(inst.get_state()))
        if got:
            inst.free_state(got[0])
        return status
    blob = donor if call == "setFMUstate" else GARBAGE
    st = inst.deserialize(blob)  # a class-level decode: never fails
    try:
        return status_of(inst.set_state, st)
    finally:
        inst.free_state(st)


def expected_refusal(name: str, inst: str, call: str, state: str, fmi: int = 2) -> str:
    """The refusal's log line, in the names of FMI version ``fmi``."""
    return spoken(_refusal(name, inst, call, state), fmi)


def _refusal(name: str, inst: str, call: str, state: str) -> str:
    head = f"{name} '{inst}': "
    if call == "set_fixed" and state == S:
        p = FIXED[name][0]
        return head + f"parameter {p} is fixed; it can only be set before " \
                      "fmi2ExitInitializationMode"
    if call == "set_output" and state in (I, N, S):
        return head + f"fmi2SetReal: {entry(name).block.output_names[0]} is an output; " \
                      "it cannot be set"
    if call == "set_garbage_state" and state != T:
        return head + (f"fmi2SetFMUstate: not a valid {name} FMU state of version 2 (the bytes "
                       "do not decode (UnicodeDecodeError: ")
    if call == "doStep" and state == E:  # it names the error the instance is stuck on
        return head + "fmi2DoStep is not allowed in state Error (no step after the error \""
    fmi = FMI_CALL[call]
    if call == "set_fixed" and FIXED[name][0] == "variant":
        fmi = "fmi2SetInteger"
    hint = "call fmi2Reset first" if state in (T, E) else HINT[state][call]
    return head + f"{fmi} is not allowed in state {state} ({hint})"


def assert_working(inst: FmuInstance, name: str, references) -> None:
    """After fmi2Reset: an initialization and three steps give the in-process model's outputs."""
    inst.initialize(START, inputs=input_signal(name, START))
    got = [inst.get_outputs()]
    for k in range(3):
        t = START + k * STEP
        inst.set_inputs(input_signal(name, t))
        inst.do_step(t, (START + (k + 1) * STEP) - t)
        got.append(inst.get_outputs())
    assert got == references[name]
    assert not inst.messages(ERROR)


# -- the matrix ----------------------------------------------------------------------------------
@pytest.mark.parametrize(("fmi", "name", "state", "call"), CASES)
def test_call_in_state(both, references, donor_blobs, fmi, name, state, call):
    inst = FmuInstance("seq", both[(name, fmi)])
    try:
        bring_to(inst, name, state)
        errors_before = len(inst.messages(ERROR))
        before = snapshot(inst, state)
        status = make_call(inst, name, call, donor_blobs[(name, fmi)])
        new_errors = inst.messages(ERROR)[errors_before:]
        if state in ALLOWED[call]:
            assert status == OK and not new_errors, (status, new_errors)
            after = NEXT.get((call, state), state)
            if after != T:
                assert phase_of(inst) == after
            else:  # Terminated: values can be read, nothing steps
                assert status_of(inst.get_values, _reals(inst)) == OK
                assert refused(status_of(inst.do_step, START + STEP, STEP))
            return
        want = expected_refusal(name, "seq", call, state, fmi)
        assert len(new_errors) == 1, new_errors
        assert new_errors[0].startswith(want), (new_errors[0], want)
        assert refused(status), status
        assert snapshot(inst, state) == before  # nothing changed
        # in Error now: no step (every time) until fmi2Reset
        for _ in range(2):
            n = len(inst.messages(ERROR))
            assert refused(status_of(inst.do_step, START + STEP, STEP))
            msg = inst.messages(ERROR)[n:]
            assert len(msg) == 1 and msg[0].startswith(spoken(
                f"{name} 'seq': fmi2DoStep is not allowed in state Error (no step after the "
                "error \"", fmi)), msg
            assert spoken("fmi2Reset clears it", fmi) in msg[0]
        assert status_of(inst.reset) == OK
        inst.logbook.clear(inst.name)
        assert_working(inst, name, references)
    finally:
        inst.free()


def test_the_matrix_covers_every_state_and_call():
    assert {s for _, _, s, _ in CASES} == set(STATES)
    assert {c for _, _, _, c in CASES} == set(ALLOWED)
    assert {c for v, _, _, c in CASES if v == 3} == set(ALLOWED) - {"setupExperiment"}
    refusals = sum(1 for _, n, s, c in CASES if s not in ALLOWED[c])
    assert refusals > len(CASES) // 2  # most combinations are refused


# -- the scenarios -----------------------------------------------------------------------
def test_fixed_mass_change_mid_run_is_refused_and_keeps_the_state(fmus, fmi, references):
    """Issue 9: 500 steps at U1 = 6, then setReal m = 0.5 answered OK and reset x, z, vz."""
    inst = new(fmus, "QuadrotorPlant", "plant")
    try:
        inst.initialize()
        u = [6.0] + [0.0] * 9  # thrust above the weight (4.9 N): it climbs
        for k in range(500):
            inst.set_inputs(u)
            inst.do_step(k * STEP, STEP)
        before = inst.get_values(["x", "z", "vz"])
        assert before[1] > 1.6 and before[2] > 0.5  # moved away from z0 = 1.5, vz = 0
        assert refused(status_of(inst.set_values, {"m": 0.5}))
        assert inst.messages(ERROR) == [spoken("QuadrotorPlant 'plant': parameter m is fixed; "
                                               "it can only be set before "
                                               "fmi2ExitInitializationMode", fmi)]
        assert inst.get_values(["x", "z", "vz"]) == before
        assert inst.get_values(["m"]) == [0.5]  # the default was never replaced (0.5 is it)
        assert refused(status_of(inst.do_step, 500 * STEP, STEP))
        assert inst.get_values(["x", "z", "vz"]) == before
        assert status_of(inst.reset) == OK
        inst.logbook.clear(inst.name)
        assert_working(inst, "QuadrotorPlant", references)
    finally:
        inst.free()


def _stsm_run(changed_at: int | None, gains: dict[str, float], steps: int):
    """In-process STSM over the reference inputs; at step ``changed_at`` a model with
    ``gains`` takes over the state (what a tunable change between steps means)."""
    model = STSM()
    out = []
    for k in range(steps):
        t = START + k * STEP
        u = input_signal("STSMAttitudeController", t)
        if k == changed_at:
            state = model.get_state()
            model = STSM(**gains)
            model.set_state(state)
        out.append(model.outputs(t, u))
        model.advance(t, u, (START + (k + 1) * STEP) - t)
    return out


def test_tunable_stsm_gains_change_mid_run_keeping_the_state(fmus):
    name, k_change, steps = "STSMAttitudeController", 300, 340
    gains = {"k1": 0.9, "k2": 2.0, "filter_wn": 30.0}
    inst = new(fmus, name, "stsm")
    try:
        inst.initialize(START, inputs=input_signal(name, START))
        got = []
        for k in range(steps):
            t = START + k * STEP
            if k == k_change:
                assert status_of(inst.set_values, gains) == OK
                assert inst.get_values(list(gains)) == list(gains.values())
            inst.set_inputs(input_signal(name, t))
            got.append(inst.get_outputs())
            inst.do_step(t, (START + (k + 1) * STEP) - t)
        assert not inst.messages(ERROR)
    finally:
        inst.free()
    want = _stsm_run(k_change, gains, steps)
    assert got == want
    unchanged = _stsm_run(None, {}, steps)
    assert got[:k_change] == unchanged[:k_change]
    assert max(abs(a - b) for a, b in zip(got[-1], unchanged[-1], strict=True)) > 1e-6
    # the state was kept: a model restarted with the new gains at that point differs
    fresh = STSM(**gains)
    u = input_signal(name, START + k_change * STEP)
    assert max(abs(a - b) for a, b in zip(fresh.outputs(0.0, u), got[k_change], strict=True)) > 1e-9


def test_tunable_change_that_breaks_a_relation_is_refused_and_changes_nothing(fmus):
    name = "APFPCPositionController"
    inst = new(fmus, name, "apf")
    try:
        to_step_complete(inst, name)
        for k in range(1, 50):
            inst.set_inputs(input_signal(name, k * STEP))
            inst.do_step(k * STEP, STEP)
        names = ["rho_d", "k", "b"]
        before, y_before = inst.get_values(names), inst.get_outputs()
        assert refused(status_of(inst.set_values, {"k": 11.0, "rho_d": 0.5}))  # rho_min = 0.9589
        errors = inst.messages(ERROR)
        assert errors == [f"{name} 'apf' at t={50 * STEP:.9g} s: parameter rho_min=0.9589 must "
                          f"be < rho_d=0.5 ({name}); the value was not applied"]
        assert inst.get_values(names) == before and inst.get_outputs() == y_before
        assert refused(status_of(inst.do_step, 50 * STEP, STEP))
    finally:
        inst.free()


def test_tunable_apfpc_change_updates_the_calculated_b_and_keeps_d_hat(fmus):
    name = "APFPCPositionController"
    inst = new(fmus, name, "apf2")
    model = APFPC()
    try:
        inst.initialize(START, inputs=input_signal(name, START))
        for k in range(200):
            t = k * STEP
            if k == 100:
                assert status_of(inst.set_values, {"k": 12.0, "rho_d": 2.5}) == OK
                state = model.get_state()
                model = APFPC(k=12.0, rho_d=2.5)
                model.set_state(state)
            u = input_signal(name, t)
            inst.set_inputs(u)
            assert inst.get_outputs() == model.outputs(t, u)
            inst.do_step(t, STEP)
            model.advance(t, u, STEP)
        assert inst.get_values(["b"]) == [model.b] and model.b != APFPC().b
        assert any(abs(d) > 1e-6 for d in model.d_hat)
        assert not inst.messages(ERROR)
    finally:
        inst.free()


@pytest.mark.parametrize("name", NAMES)
def test_wrong_shaped_states_are_refused_and_a_valid_one_restores(fmus, fmi, donor_blobs,
                                                                   name):
    good = json.loads(donor_blobs[(name, fmi)].rstrip(b"\0"))
    bad = [b"[1, 2, 3]", b"\"text\"", b"{" * 100000,
           json.dumps({**good, "version": 1}).encode(),
           json.dumps({**good, "real": good["real"][:-1]}).encode(),
           json.dumps({**good, "time": "soon"}).encode(),
           json.dumps({**good, "phase": 7}).encode()]
    if good["model"] is not None:
        bad.append(json.dumps({**good, "model": good["model"] + [1.0]}).encode())
    for blob in bad:
        inst = new(fmus, name, "shape")
        try:
            to_step_complete(inst, name)
            y = inst.get_outputs()
            st = inst.deserialize(blob)
            assert refused(status_of(inst.set_state, st))
            inst.free_state(st)
            errors = inst.messages(ERROR)
            assert len(errors) == 1 and errors[0].startswith(spoken(
                f"{name} 'shape': fmi2SetFMUstate: not a valid {name} FMU state of version 2 (",
                fmi)), errors
            assert errors[0].endswith("; nothing was changed")
            assert inst.get_outputs() == y
            assert refused(status_of(inst.do_step, START + STEP, STEP))
            assert status_of(inst.reset) == OK
            n_errors = len(inst.messages(ERROR))
            st = inst.deserialize(donor_blobs[(name, fmi)])
            assert status_of(inst.set_state, st) == OK  # a valid state brings StepComplete
            inst.free_state(st)
            inst.set_inputs(input_signal(name, START + STEP))
            assert status_of(inst.do_step, START + STEP, STEP) == OK
            assert len(inst.messages(ERROR)) == n_errors
        finally:
            inst.free()


# -- fmpy simulate with a bad start value --------------------------------------------------------
BAD_START = {"QuadrotorPlant": ("m", "-1", "parameter m=-1.0 must be > 0"),
             "TargetTrajectory": ("x_amp", "inf", "parameter x_amp=inf must be finite"),
             "PaperDisturbance": ("scale", "-0.1", "parameter scale=-0.1 must be >= 0"),
             "APFPCPositionController": ("lam1", "-0.5", "parameter lam1=-0.5 must be >= 0"),
             "STSMAttitudeController": ("filter_wn", "0", "parameter filter_wn=0.0 must be > 0"),
             "SMC2Controller": ("variant", "2", "parameter variant=2 must be one of 0, 1"),
             "TargetSensor": ("latency_s", "-0.01",
                              "parameter latency_s=-0.01 must be >= 0 and <= 10"),
             "TargetEstimator": ("sigma_meas", "0", "parameter sigma_meas=0.0 must be > 0")}


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", NAMES)
def test_fmpy_simulate_with_a_bad_start_value_fails_with_the_message(fmu_dir, tmp_path, name,
                                                                     version):
    param, value, text = BAD_START[name]
    # --debug-logging: pythonfmu forwards the FMU's log lines only when logging is on
    cmd = [sys.executable, "-m", "fmpy.cli", "simulate", str(fmu_dir / fmu_name(name, version)),
           "--stop-time", "1", "--start-values", param, value, "--debug-logging",
           "--output-file", str(tmp_path / "out.csv")]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    out = proc.stdout + proc.stderr
    assert proc.returncode > 0, (proc.returncode, out)  # an error exit, not a signal
    assert f"[ERROR] {name} '{name}' at t=0 s: {text}; the value was not applied" in out, out
    failed = [spoken(f"{call} failed with status 3", version)
              for call in ("fmi2SetReal", "fmi2SetInteger")]
    assert any(f in out for f in failed), out


def test_variable_tables_and_model_description_say_fixed_or_tunable(fmus):
    from quadtrack.orchestration.analysis.variables import variables_markdown

    md = variables_markdown()
    for spec in entries():
        block = spec.block
        var = {v.name: v for v in fmus[spec.name].md.modelVariables}
        for p in block.parameters:
            kind = "tunable" if p.tunable else "fixed"
            assert f"| `{p.name}` | {kind} parameter ({p.kind}) |" in md, p.name
            assert var[p.name].variability == kind, (spec.name, p.name)
    assert "| `k1` | tunable parameter (Real) |" in md and "| `m` | fixed parameter (Real) |" in md
