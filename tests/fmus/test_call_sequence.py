"""The FMI call sequence of every FMU, checked against the one state table
(quadtrack.fmus.states), and a careless host's misuse of every FMU.

The shared guard code is tested once per backend, on one block (:data:`MAIN`): the Python
FMUs' slave and C front, FMI 2.0 and 3.0 (``<Block>.fmu``, ``<Block>3.fmu``), and the native
twins' glue, FMI 2.0 and 3.0 (``<Block>C.fmu``, ``<Block>C3.fmu``), get every call in every
state (allowed: OK and the table's next state; refused: fmi2Error, the table's words, nothing
changed, no step until fmi2Reset) and every misuse (unknown value references and types, NULL
arrays, bad steps and times, freed, foreign or invented state and instance handles). Every
other block gets only what differs between blocks: its fixed and tunable parameters and
outputs (names, types), the value references past its last, its variables of each type, the
size of its serialized state, its GUID or instantiation token. No case runs twice; the full
product (every block x every case) is marked ``exhaustive`` (``make test-all`` runs it).

The clocked FMI 3.0 controllers of both sets (``<Block>3Clocked.fmu``, ``<Block>C3Clocked.fmu``,
fmus/clocks.py) get every misuse too, through FMU3Slave with event mode (:class:`Bare3Clocked`):
MAIN's in Step Mode in the default run, the rest exhaustive; the calls of event mode and the
clock in every state are tests/fmus/test_clocks_python.py's.

A Python FMU and its twin answer each case with the same status and line: both are checked
against the same expectation. The expected lines are written in FMI 2.0 names; an FMI 3.0 FMU
says the same in its names (:func:`spoken`), and has no fmi3SetupExperiment.
"""

from __future__ import annotations

import ctypes
import json
import math
import re
import subprocess
import sys

import fmpy
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2FMUstate
from fmpy.fmi3 import FMU3Slave
from fmu_helpers import ERROR, OK, needs_front, needs_gcc, status_of, unzipped

from quadtrack.controllers.apfpc import APFPC
from quadtrack.controllers.stsm import STSM
from quadtrack.fmus import clocks
from quadtrack.fmus import states as table
from quadtrack.fmus.blocks import entries, entry
from quadtrack.fmus.build import clocked_filename
from quadtrack.fmus.native.build import TWINS, TWINS3, TWINS3_CLOCKED
from quadtrack.fmus.reference import START, STEP, input_signal, reference_run
from quadtrack.orchestration.fmi import FmuFile, FmuInstance, LogBook

#: every case here is an answer of the FMI front of the Python FMUs (or of a twin)
pytestmark = needs_front

NAMES = [s.name for s in entries()]
VERSIONS = (2, 3)
#: the block every case of the shared guard code runs on: it has inputs, a fixed Integer
#: parameter, a tunable Real one and outputs, so every call of the matrix applies to it
MAIN = "SMC2Controller"
EXHAUSTIVE = pytest.mark.exhaustive
STATES = table.NAMES[2][:len(table.CO_SIMULATION)]
I, N, S, T, E = STATES

# per block: a fixed parameter, a tunable parameter (each with a valid new value), an output
FIXED = {"QuadrotorPlant": ("m", 0.6), "APFPCPositionController": ("rho_max", 6.0),
         "STSMAttitudeController": ("Ixx", 0.005), "SMC2Controller": ("variant", 0)}
TUNABLE = {"TargetTrajectory": ("x_amp", 0.5), "PaperDisturbance": ("scale", 0.5),
           "APFPCPositionController": ("k", 12.0), "STSMAttitudeController": ("k1", 0.7),
           "SMC2Controller": ("eta1", 2.0)}
GARBAGE = b"\x00not json at all\xff"

#: each call of the matrix: (the entry of the state table it is, the FMI function it calls);
#: None: refused in every state, with words of its own (an output set, bytes that are no state)
CALL = {"setupExperiment": ("SetupExperiment", "fmi2SetupExperiment"),
        "enterInitializationMode": ("EnterInitializationMode", "fmi2EnterInitializationMode"),
        "exitInitializationMode": ("ExitInitializationMode", "fmi2ExitInitializationMode"),
        "doStep": ("DoStep", "fmi2DoStep"),
        "set_fixed": ("SetFixedParameter", "fmi2SetReal"),
        "set_tunable": ("SetValues", "fmi2SetReal"), "set_input": ("SetValues", "fmi2SetReal"),
        "set_output": (None, "fmi2SetReal"), "get": ("GetValues", "fmi2GetReal"),
        "terminate": ("Terminate", "fmi2Terminate"), "reset": ("Reset", "fmi2Reset"),
        "getFMUstate": ("GetFMUState", "fmi2GetFMUstate"),
        "setFMUstate": ("SetFMUState", "fmi2SetFMUstate"),
        "set_garbage_state": (None, "fmi2SetFMUstate")}
#: the FMU state a setFMUstate restores here: the donor's, after one step
DONOR_STATE = table.STEP


def allowed(call: str) -> set[str]:
    """The states (names) in which ``call`` of the matrix is allowed, from the table."""
    key = CALL[call][0]
    return set() if key is None else {STATES[s] for s in table.allowed_in(key)
                                      if s in table.CO_SIMULATION}


def next_state(call: str, state: str) -> str:
    """The state after ``call`` was allowed in ``state``, from the table."""
    to = table.CALLS[CALL[call][0]].leads_to(STATES.index(state))
    return STATES[DONOR_STATE if to == table.SAVED else to]


#: the backends: how the FMU of a block is named, and the folder fixture it is in
BACKENDS = {"python2": ("{}.fmu", 2), "python3": ("{}3.fmu", 3), "twin2": ("{}C.fmu", 2),
            "twin3": ("{}C3.fmu", 3)}


def _applicable(name: str, call: str) -> bool:
    block = entry(name).block
    return {"set_fixed": name in FIXED, "set_tunable": name in TUNABLE,
            "set_input": bool(block.inputs)}.get(call, True)


def _call_cases():
    """Every call in every state on MAIN per backend; the calls whose words name the block's
    own variables (fixed, tunable, output) on every other block, in StepComplete; the rest of
    the product (every block, every call and state, the Python FMUs) exhaustive."""
    out = []
    for backend, (_, v) in BACKENDS.items():
        for n in NAMES:
            for st in STATES:
                for c in CALL:
                    if not _applicable(n, c) or (v == 3 and c == "setupExperiment"):
                        continue
                    if c == "set_garbage_state" and backend.startswith("twin"):
                        continue  # a twin rejects the bytes already when deserialized, in any
                        # state and staying usable (tests/fmus/test_twins.py)
                    core = n == MAIN or (st == S and c in ("set_fixed", "set_tunable",
                                                           "set_output"))
                    if core:
                        marks = () if backend.startswith("python") else needs_gcc
                        out.append(pytest.param(backend, n, st, c, marks=marks))
                    elif backend.startswith("python"):
                        out.append(pytest.param(backend, n, st, c, marks=EXHAUSTIVE))
    return out


CASES = _call_cases()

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
def files(tmp_path_factory):
    """(backend, block name, its folder) -> the FmuFile of its unzip folder, unzipped once."""
    root = tmp_path_factory.mktemp("seq")
    cache = {}

    def get(backend: str, name: str, folder) -> FmuFile:
        if (backend, name) not in cache:
            path = folder / BACKENDS[backend][0].format(name)
            cache[(backend, name)] = unzipped(path, root / f"{backend}-{name}")
        return cache[(backend, name)]
    return get


@pytest.fixture(scope="module")
def donors():
    """FmuFile -> a serialized FMU state (StepComplete, after one step) of another instance,
    made once per FMU."""
    cache = {}

    def get(f: FmuFile, name: str) -> bytes:
        if f not in cache:
            d = FmuInstance("donor", f)
            try:
                to_step_complete(d, name)
                state = d.get_state()
                cache[f] = d.serialize(state)
                d.free_state(state)
            finally:
                d.free()
        return cache[f]
    return get


@pytest.fixture(scope="module")
def references():
    """name -> the in-process outputs at the first four communication points."""
    return {n: [list(y) for y in reference_run(entry(n), stop=START + 3 * STEP)[2]]
            for n in NAMES}


@pytest.fixture(scope="module")
def donor_blobs(both, donors):
    """(name, version) -> a serialized FMU state (StepComplete, after one step) of another
    instance."""
    return {key: donors(f, key[0]) for key, f in both.items()}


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


def snapshot(inst: FmuInstance, state: str, python: bool):
    """What a refused call must not change. A Python FMU: every variable (Terminated: no FMU
    state there), or the whole serialized FMU state (JSON) but the call-sequence state and the
    error text. A twin (a binary state): every variable, where they can be read (not before
    initialization)."""
    if not python:
        return None if state == I else inst.get_values(_reals(inst))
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


def phase_of(inst: FmuInstance, fmi: int) -> str:
    """The instance's state (FMI 2.0 name), asked as a host can ask any FMU: the table allows
    fmi2ExitInitializationMode in InitializationMode only, and its refusal names the state
    (the instance is in Error after it)."""
    n = len(inst.messages(ERROR))
    if status_of(inst.exit_initialization_mode) == OK:
        return N
    line = inst.messages(ERROR)[n]
    names = table.NAMES[fmi]
    found = re.search(r" is not allowed in state (\w+) ", line)
    assert found and found.group(1) in names, line
    return STATES[names.index(found.group(1))]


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
        return head + table.FIXED_WORDS.format(name=FIXED[name][0], fmi="fmi2")
    if call == "set_output" and state in (I, N, S):
        return head + f"fmi2SetReal: {entry(name).block.output_names[0]} is an output; " \
                      "it cannot be set"
    if call == "set_garbage_state":
        return head + (f"fmi2SetFMUstate: not a valid {name} FMU state of version 2 (the bytes "
                       "do not decode (UnicodeDecodeError: ")
    if call == "doStep" and state == E:  # it names the error the instance is stuck on
        return head + "fmi2DoStep is not allowed in state Error (no step after the error \""
    key, function = CALL[call]
    if call == "set_fixed":  # refused as any set there
        key = "SetValues"
        if FIXED[name][0] == "variant":
            function = "fmi2SetInteger"
    return head + table.refusal(function, STATES.index(state), key or "SetValues")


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
@pytest.mark.parametrize(("backend", "name", "state", "call"), CASES)
def test_call_in_state(request, files, donors, references, backend, name, state, call):
    python, fmi = backend.startswith("python"), BACKENDS[backend][1]
    folder = request.getfixturevalue("fmu_dir" if python else "twins_dir")
    f = files(backend, name, folder)
    inst = FmuInstance("seq", f)
    try:
        bring_to(inst, name, state)
        errors_before = len(inst.messages(ERROR))
        before = snapshot(inst, state, python)
        status = make_call(inst, name, call, donors(f, name))
        new_errors = inst.messages(ERROR)[errors_before:]
        if state in allowed(call):
            assert status == OK and not new_errors, (status, new_errors)
            assert phase_of(inst, fmi) == next_state(call, state)
            return
        want = expected_refusal(name, "seq", call, state, fmi)
        assert len(new_errors) == 1, new_errors
        assert new_errors[0].startswith(want), (new_errors[0], want)
        assert refused(status), status
        assert snapshot(inst, state, python) == before  # nothing changed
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


def test_the_matrix_covers_every_state_call_and_backend():
    core = [p.values for p in CASES if EXHAUSTIVE.mark not in [m.mark for m in p.marks]]
    for backend, (_, v) in BACKENDS.items():
        mine = [(n, st, c) for b, n, st, c in core if b == backend]
        assert {(st, c) for n, st, c in mine if n == MAIN} == {
            (st, c) for st in STATES for c in CALL if not (v == 3 and c == "setupExperiment")
            and not (backend.startswith("twin") and c == "set_garbage_state")}
        assert {n for n, _, _ in mine} == set(NAMES)  # every block gets what differs
    # nothing twice, and the exhaustive part is the rest of the Python FMUs' product
    assert len({p.values for p in CASES}) == len(CASES)
    python = {p.values for p in CASES if p.values[0].startswith("python")}
    assert python == {(b, n, st, c) for b in ("python2", "python3") for n in NAMES
                      for st in STATES for c in CALL if _applicable(n, c)
                      and not (b == "python3" and c == "setupExperiment")}
    refusals = sum(1 for _, _, st, c in core if st not in allowed(c))
    assert refusals > len(core) // 2  # most combinations are refused


# -- the issue's scenarios -----------------------------------------------------------------------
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


# -- a careless host (issue 19): misuse through fmpy's FMU2Slave, both sets ---------------------
#
# Every misuse answers fmi2Error with one log line, never fmi2Fatal and never a crash; like any
# refused call it puts the instance in Error, and the instance stays usable: fmi2Reset, then a
# run giving the in-process model's outputs bit for bit. A Python FMU and its native twin answer
# each case with the same status and line. The host is fmpy's FMU2Slave alone (no FmuInstance):
# its FMI functions as fmpy declares them, our logger.

TWIN_OF = {t.block_name: t.model_identifier for t in TWINS}
MISUSE_FMUS = [*NAMES, *TWIN_OF.values()]  # model identifiers: the Python set, then the twins
#: the FMI 3.0 Python FMUs (<Block>3.fmu: model identifier -> block), their FMI 3.0 twins
PYTHON3 = {f"{n}3": n for n in NAMES}
TWIN3_OF = {f"{t.block_name}3": t.model_identifier for t in TWINS3}
#: the FMI 3.0 Python FMUs, then the FMI 3.0 twins, under FMU3Slave (Bare3)
MISUSE_FMUS3 = [*PYTHON3, *(t.model_identifier for t in TWINS3)]
#: the clocked FMI 3.0 controllers (fmus/clocks.py), Python (<Block>3Clocked.fmu) and twins
#: (<Block>C3Clocked.fmu), under FMU3Slave with event mode (Bare3Clocked)
PYTHON3_CLOCKED = {clocked_filename(n).removesuffix(".fmu"): n for n in clocks.BLOCKS}
MISUSE_CLOCKED = [*PYTHON3_CLOCKED, *(t.model_identifier for t in TWINS3_CLOCKED)]
BLOCK_OF = {**{n: n for n in NAMES}, **{v: k for k, v in TWIN_OF.items()}, **PYTHON3,
            **{t.model_identifier: t.block_name for t in TWINS3}, **PYTHON3_CLOCKED,
            **{t.model_identifier: t.block_name for t in TWINS3_CLOCKED}}


@pytest.fixture(scope="module")
def bare_fmus(fmu_dir, twins_dir, tmp_path_factory) -> dict[str, tuple[str, object]]:
    """model identifier -> (its unzip folder, its modelDescription), for FMU2Slave."""
    root = tmp_path_factory.mktemp("bare")
    out = {}
    for ident in (*MISUSE_FMUS, *MISUSE_FMUS3, *MISUSE_CLOCKED):
        python = ident in NAMES or ident in PYTHON3 or ident in PYTHON3_CLOCKED
        path = (fmu_dir if python else twins_dir) / f"{ident}.fmu"
        out[ident] = (fmpy.extract(str(path), str(root / ident)), read_model_description(path))
    return out


def _vrs(*vrs):
    return (ctypes.c_uint * len(vrs))(*vrs)


def _doubles(n=1):
    return (ctypes.c_double * n)()


class Bare:
    """One instance through fmpy's FMU2Slave alone: every call gives its FMI status (fmpy's
    exception caught), the log lines come through the project's logger."""

    host = FMU2Slave  #: fmpy's class for this FMI version

    def __init__(self, fmu, name: str = "bare", guid: str | None = None):
        folder, md = fmu
        self.md, self.name, self.block = md, name, md.modelName
        self.book = LogBook()
        self.slave = self.host(guid=guid or md.guid, unzipDirectory=folder,
                               modelIdentifier=md.coSimulation.modelIdentifier,
                               instanceName=name)
        self.var = {v.name: v for v in md.modelVariables}
        self.ins = [v.valueReference for v in md.modelVariables if v.causality == "input"]
        self.outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
        self.seen = 0
        try:
            self.instantiate()
            self.c = self.slave.component
        except Exception:  # fmpy: "Failed to instantiate model" ("... FMU")
            self.c = None

    def instantiate(self) -> None:
        self.slave.instantiate(callbacks=self.book.callbacks)

    def call(self, fn: str, *args) -> int:
        """The status of ``fmi2<...>`` of fmpy's table (``fn``) on ``args``."""
        try:
            getattr(self.slave, fn)(*args)
        except FMICallException as exc:
            return exc.status
        return OK

    def lines(self) -> list[str]:
        """The log lines since the last look."""
        got = self.book.messages(self.name)
        new, self.seen = got[self.seen:], len(got)
        return new

    def head(self) -> str:
        return f"{self.block} '{self.name}': "

    @staticmethod
    def words(text: str) -> str:
        """An expected line (written in FMI 2.0's words) as this host's FMU says it."""
        return text

    def set_inputs(self, t: float) -> None:
        if self.ins:
            u = input_signal(self.block, t)
            self.slave.setReal(self.ins, u)

    def enter(self) -> None:
        """Into Initialization Mode at START."""
        self.slave.setupExperiment(startTime=START)
        self.slave.enterInitializationMode()

    def outputs(self) -> list[float]:
        return self.slave.getReal(self.outs)

    def bring(self, state: str) -> None:
        """Into ``state`` through allowed calls only (Error: one refused call)."""
        if state == I:
            return
        self.enter()
        if state == N:
            return
        self.set_inputs(START)
        self.slave.exitInitializationMode()
        self.set_inputs(START)
        self.step(START, STEP)
        if state == T:
            self.slave.terminate()
        elif state == E:
            assert self.call("fmi2EnterInitializationMode", self.c) == ERROR
        self.lines()

    def step(self, t: float, h: float) -> None:
        """One communication step from ``t`` (s) of ``h`` (s), the inputs set."""
        self.slave.doStep(t, h)

    def stepped_outputs(self) -> list[float]:
        """The outputs after a :meth:`step`."""
        return self.outputs()

    def run(self) -> list[list[float]]:
        """Initialization and three steps from START: the outputs at each point."""
        self.enter()
        self.set_inputs(START)
        self.slave.exitInitializationMode()
        got = [self.outputs()]
        for k in range(3):
            t = START + k * STEP
            self.set_inputs(t)
            self.step(t, (START + (k + 1) * STEP) - t)
            got.append(self.stepped_outputs())
        return got

    def get_state(self) -> fmi2FMUstate:
        st = fmi2FMUstate()
        assert self.call("fmi2GetFMUstate", self.c, ctypes.byref(st)) == OK
        return st

    def freed_state(self) -> fmi2FMUstate:
        """The handle of a state taken and freed again (fmi2FreeFMUstate sets the host's to
        NULL; a careless host kept a copy)."""
        st = self.get_state()
        copy = fmi2FMUstate(st.value)
        assert self.call("fmi2FreeFMUstate", self.c, ctypes.byref(st)) == OK
        assert st.value is None
        return copy

    def free(self) -> None:
        self.slave.freeInstance()  # fmpy also unloads the library (the FMUs stay: nodelete)
        self.book.close()


#: FMI 2.0's words in an expected line and FMI 3.0's, in the order they are replaced
FMI3_WORDS = (("fmi2SetupExperiment", "fmi3EnterInitializationMode"),
              ("fmi2GetReal", "fmi3GetFloat64"), ("fmi2SetReal", "fmi3SetFloat64"),
              ("fmi2GetInteger", "fmi3GetInt32"), ("fmi2SetInteger", "fmi3SetInt32"),
              ("FMUstate", "FMUState"), ("DeSerialize", "Deserialize"),
              ("StepComplete", "StepMode"), ("fmi2", "fmi3"),
              (" is the Real ", " is the Float64 "), (" is the Integer ", " is the Int32 "),
              ("not a Real", "not a Float64"), ("not an Integer", "not an Int32"),
              ("wrong GUID", "wrong instantiation token"))


def _fmi3_call(fn: str, args: tuple) -> tuple[str, tuple]:
    """An FMI 2.0 call of the cases as the FMI 3.0 call that does the same: fmi2SetupExperiment's
    times go to fmi3EnterInitializationMode, a get or set also takes nValues (= nvr: scalars),
    fmi3DoStep also takes its four output arguments."""
    name = Bare3.words(fn)
    if fn in ("fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2SetInteger", "fmi2GetBoolean",
              "fmi2SetBoolean", "fmi2GetString", "fmi2SetString"):
        return name, (*args, args[2])
    if fn == "fmi2DoStep":
        out = [ctypes.c_bool() for _ in range(3)]
        return name, (*args, *map(ctypes.byref, out), ctypes.byref(ctypes.c_double()))
    if fn == "fmi2EnterInitializationMode":  # the FMI 2.0 call has no times
        return name, (*args, False, 0.0, START, False, 0.0)
    return name, args


class Bare3(Bare):
    """One FMI 3.0 Co-Simulation instance through fmpy's FMU3Slave alone, driven with the FMI
    2.0 calls of the cases (:func:`_fmi3_call` makes each the FMI 3.0 call that does the same)."""

    host = FMU3Slave

    def instantiate(self) -> None:
        key = self.name.encode()
        self.slave.instantiate(logMessage=lambda env, status, category, message:
                               self.book.add(key, status, category, message))

    @staticmethod
    def words(text: str) -> str:
        for a, b in FMI3_WORDS:
            text = text.replace(a, b)
        return text

    def call(self, fn: str, *args) -> int:
        name, args = _fmi3_call(fn, args)
        f = self.slave._functions[name]
        # an array of the cases (c_int, c_char) where FMI 3.0 declares another element type
        # (fmi3Boolean, fmi3Byte): the same memory
        args = tuple(ctypes.cast(a, t) if isinstance(a, ctypes.Array) and hasattr(t, "contents")
                     else a for a, t in zip(args, f.argtypes, strict=True))
        try:
            getattr(self.slave, name)(*args)
        except FMICallException as exc:
            return exc.status
        return OK

    def set_inputs(self, t: float) -> None:
        if self.ins:
            self.slave.setFloat64(self.ins, input_signal(self.block, t))

    def enter(self) -> None:
        self.slave.enterInitializationMode(startTime=START)

    def outputs(self) -> list[float]:
        return self.slave.getFloat64(self.outs)


class Bare3Clocked(Bare3):
    """A clocked FMI 3.0 controller through FMU3Slave, instantiated with event mode (FMI 3.0
    requires it): Step Mode for StepComplete, reached through Event Mode and a tick at START;
    its run ticks the clock (interval T_tick = STEP, its default) so that it reads the outputs
    the FMUs without a clock answer after each step (:meth:`run`)."""

    def __init__(self, fmu, name: str = "bare", guid: str | None = None):
        super().__init__(fmu, name, guid)
        clock = self.var[clocks.CLOCK_NAME]
        self.ins = [vr for vr in self.ins if vr != clock.valueReference]
        self.clock = [clock.valueReference]
        assert clocks.INTERVAL.default == STEP

    def instantiate(self) -> None:
        key = self.name.encode()
        self.slave.instantiate(eventModeUsed=True, logMessage=lambda env, status, category,
                               message: self.book.add(key, status, category, message))

    def step(self, t: float, h: float) -> None:
        """The tick at ``t`` (the model steps to t + STEP in it), then the step of ``h``."""
        self.slave.setClock(self.clock, [True])
        self.slave.updateDiscreteStates()
        self.slave.enterStepMode()
        self.slave.doStep(t, h)

    def stepped_outputs(self) -> list[float]:
        """The outputs read in the next Event Mode with the clock active and the inputs still
        those of the tick: those an FMU without a clock answers after its step."""
        self.slave.enterEventMode()
        self.slave.setClock(self.clock, [True])
        return self.outputs()


def host_of(ident: str) -> type[Bare]:
    """The host class of an FMU of the matrix: FMU3Slave for the FMI 3.0 FMUs, with event mode
    for the clocked ones."""
    if ident in MISUSE_CLOCKED:
        return Bare3Clocked
    return Bare3 if ident in MISUSE_FMUS3 else Bare


#: FMI 3.0's type names as the FMI 2.0 ones the cases use
FMI2_TYPE = {"Float64": "Real", "Int32": "Integer"}


def _first(b: Bare, type_: str):
    """The first variable of FMI type ``type_`` (output first for Real), or None."""
    pool = sorted(b.md.modelVariables, key=lambda v: v.causality != "output")
    return next((v for v in pool if FMI2_TYPE.get(v.type, v.type) == type_), None)


def _typed(call: str, want: str):
    """A get or set through ``call`` of a variable of the other type: (the misuse, its line)."""
    other = "Integer" if want == "Real" else "Real"
    arrays = {"Real": _doubles, "Integer": lambda n=1: (ctypes.c_int * n)(),
              "Boolean": lambda n=1: (ctypes.c_int * n)(),
              "String": lambda n=1: (ctypes.c_char_p * n)(b"x")}

    def run(b: Bare):
        v = _first(b, other)
        status = b.call(call, b.c, _vrs(v.valueReference), 1, arrays[want]())
        article = "an" if want == "Integer" else "a"
        return status, [b.head() + f"{call}: value reference {v.valueReference} is the {other} "
                        f"{v.name}, not {article} {want}"]
    return run


def _step(t, h):
    def run(b: Bare):
        status = b.call("fmi2DoStep", b.c, t(), h, 1)
        now = START + STEP
        if not (h > 0 and math.isfinite(h)):
            return status, [f"{b.block} '{b.name}' at t={now:.9g} s: communication step size "
                            f"{h!r} must be positive and finite"]
        return status, [b.head() + f"fmi2DoStep: communication point {t()!r} s is not the "
                        f"FMU's time {now!r} s (the end of its last step)"]
    return run


def _setup(text, tol=None, start=START, stop=None):
    def run(b: Bare):
        status = b.call("fmi2SetupExperiment", b.c, tol is not None, tol or 0.0, start,
                        stop is not None, stop or 0.0)
        return status, [b.head() + f"fmi2SetupExperiment: {text}"]
    return run


NOT_ISSUED = "the FMU state was not issued by this FMU, or it was freed"


def _freed(call: str, make):
    """``call`` on a state that was freed: ``make(b, handle)`` runs it."""
    def run(b: Bare):
        return make(b, b.freed_state()), [b.head() + f"{call}: {NOT_ISSUED}"]
    return run


def _foreign(b: Bare):
    folder = b.slave.unzipDirectory
    other = type(b)((folder, b.md), "other")
    try:
        st = other.get_state()
        status = b.call("fmi2SetFMUstate", b.c, st)
        assert other.call("fmi2FreeFMUstate", other.c, ctypes.byref(st)) == OK
        assert other.lines() == []  # nothing reached the owner
    finally:
        other.free()
    return status, [b.head() + "fmi2SetFMUstate: the FMU state belongs to instance 'other', not "
                    "to this one (move a state between instances by serializing it)"]


def _invented(b: Bare):
    junk = ctypes.create_string_buffer(b"\x57\x54\x54\x51" * 64)  # readable memory, not a state
    status = b.call("fmi2SetFMUstate", b.c, fmi2FMUstate(ctypes.addressof(junk)))
    return status, [b.head() + f"fmi2SetFMUstate: {NOT_ISSUED}"]


def _live(call: str, args, text):
    """``call`` on a live state of the instance with ``args(b, state)``; frees the state."""
    def run(b: Bare):
        st = b.get_state()
        status = b.call(call, b.c, st, *args(b, st))
        got = text(b, st)
        b.call("fmi2FreeFMUstate", b.c, ctypes.byref(st))
        return status, [b.head() + f"{call}: {got}"]
    return run


def _state_size(b: Bare, st) -> int:
    size = ctypes.c_size_t()
    assert b.call("fmi2SerializedFMUstateSize", b.c, st, ctypes.byref(size)) == OK
    return size.value


def _past(b: Bare) -> int:
    """The value reference right after the FMU's last variable (FMI 3.0: after time, or the
    plant twin's derivatives)."""
    return 1 + max(v.valueReference for v in b.md.modelVariables)


#: the cases whose line names what differs between a Python FMU and its twin: the size of a
#: serialized state (JSON / binary), the variables after the block's (the plant twin's
#: derivatives), written N in the comparison
DIFFERS = {"serializeFMUstate into 4 bytes": (r"\(\d+ needed\)", "(N needed)"),
           "get the vr after the last": (r"value reference \d+", "value reference N")}


def _alike(case: str, answer):
    """An answer (status, lines) of a case with what :data:`DIFFERS` written N."""
    status, lines = answer
    if case not in DIFFERS:
        return answer
    pattern, n = DIFFERS[case]
    return status, [re.sub(pattern, n, x) for x in lines]


GUARDED = (I, N, S, T, E)  # checked before the call sequence: the same in every state
WITH_STATE = tuple(STATES[s] for s in table.allowed_in("GetFMUState")  # every state
                   if s in table.CO_SIMULATION)
#: case -> (the states it is tried in, the misuse: (status, the expected log lines))
MISUSE = {
    "get unknown vr": (GUARDED, lambda b: (
        b.call("fmi2GetReal", b.c, _vrs(999), 1, _doubles()),
        [b.head() + "fmi2GetReal: value reference 999 does not exist"])),
    "get vr 2**32-1": (GUARDED, lambda b: (
        b.call("fmi2GetReal", b.c, _vrs(2**32 - 1), 1, _doubles()),
        [b.head() + "fmi2GetReal: value reference 4294967295 does not exist"])),
    "get the vr after the last": (GUARDED, lambda b: (
        b.call("fmi2GetReal", b.c, _vrs(_past(b)), 1, _doubles()),
        [b.head() + f"fmi2GetReal: value reference {_past(b)} does not exist"])),
    "set unknown vr": (GUARDED, lambda b: (
        b.call("fmi2SetReal", b.c, _vrs(999), 1, _doubles()),
        [b.head() + "fmi2SetReal: value reference 999 does not exist"])),
    "nvr huge": (GUARDED, lambda b: (
        b.call("fmi2GetReal", b.c, _vrs(b.outs[0]), 2**40, _doubles()),
        [b.head() + "fmi2GetReal: 1099511627776 value references, more than the FMU has "
                    "variables"])),
    "NULL vr array": (GUARDED, lambda b: (
        b.call("fmi2GetReal", b.c, None, 1, _doubles()),
        [b.head() + "fmi2GetReal: the value reference array is NULL (nvr = 1)"])),
    "NULL value array": (GUARDED, lambda b: (
        b.call("fmi2SetReal", b.c, _vrs(b.outs[0]), 3, None),
        [b.head() + "fmi2SetReal: the value array is NULL (nvr = 3)"])),
    "getInteger of a Real": (GUARDED, _typed("fmi2GetInteger", "Integer")),
    "setInteger on a Real": (GUARDED, _typed("fmi2SetInteger", "Integer")),
    "getBoolean of a Real": (GUARDED, _typed("fmi2GetBoolean", "Boolean")),
    "setBoolean on a Real": (GUARDED, _typed("fmi2SetBoolean", "Boolean")),
    "getString of a Real": (GUARDED, _typed("fmi2GetString", "String")),
    "setString on a Real": (GUARDED, _typed("fmi2SetString", "String")),
    "getReal of an Integer": (GUARDED, _typed("fmi2GetReal", "Real")),
    "setReal on an Integer": (GUARDED, _typed("fmi2SetReal", "Real")),
    "doStep h = 0": ((S,), _step(lambda: START + STEP, 0.0)),
    "doStep h < 0": ((S,), _step(lambda: START + STEP, -STEP)),
    "doStep h = inf": ((S,), _step(lambda: START + STEP, math.inf)),
    "doStep at NaN": ((S,), _step(lambda: math.nan, STEP)),
    "doStep from the start again": ((S,), _step(lambda: START, STEP)),
    "doStep ahead of the last step": ((S,), _step(lambda: START + 10 * STEP, STEP)),
    "setup start NaN": ((I,), _setup("start time nan is not finite", start=math.nan)),
    "setup start inf": ((I,), _setup("start time inf is not finite", start=math.inf)),
    "setup stop NaN": ((I,), _setup("stop time nan is not finite", stop=math.nan)),
    "setup stop before start": ((I,), _setup("stop time 0.5 is before the start time 1.0",
                                             start=1.0, stop=0.5)),
    "setup tolerance NaN": ((I,), _setup("tolerance nan is not a finite number >= 0",
                                         tol=math.nan)),
    "setFMUstate of a freed state": (WITH_STATE, _freed(
        "fmi2SetFMUstate", lambda b, st: b.call("fmi2SetFMUstate", b.c, st))),
    "freeFMUstate twice": (WITH_STATE, _freed(
        "fmi2FreeFMUstate", lambda b, st: b.call("fmi2FreeFMUstate", b.c, ctypes.byref(st)))),
    "getFMUstate into a freed state": (WITH_STATE, _freed(
        "fmi2GetFMUstate", lambda b, st: b.call("fmi2GetFMUstate", b.c, ctypes.byref(st)))),
    "serializedFMUstateSize of a freed state": (WITH_STATE, _freed(
        "fmi2SerializedFMUstateSize", lambda b, st: b.call(
            "fmi2SerializedFMUstateSize", b.c, st, ctypes.byref(ctypes.c_size_t())))),
    "serializeFMUstate of a freed state": (WITH_STATE, _freed(
        "fmi2SerializeFMUstate", lambda b, st: b.call(
            "fmi2SerializeFMUstate", b.c, st, ctypes.create_string_buffer(1 << 16), 1 << 16))),
    "setFMUstate of another instance": (WITH_STATE, _foreign),
    "setFMUstate of an invented pointer": (WITH_STATE, _invented),
    "setFMUstate of NULL": (WITH_STATE, lambda b: (
        b.call("fmi2SetFMUstate", b.c, None),
        [b.head() + "fmi2SetFMUstate: the FMU state is NULL"])),
    "getFMUstate without a place": (WITH_STATE, lambda b: (
        b.call("fmi2GetFMUstate", b.c, None),
        [b.head() + "fmi2GetFMUstate: the FMUstate pointer is NULL"])),
    "serializedFMUstateSize without a place": (WITH_STATE, _live(
        "fmi2SerializedFMUstateSize", lambda b, st: (None,),
        lambda b, st: "the size pointer is NULL")),
    "serializeFMUstate into 4 bytes": (WITH_STATE, _live(
        "fmi2SerializeFMUstate", lambda b, st: (ctypes.create_string_buffer(4), 4),
        lambda b, st: f"the byte array of 4 bytes is too small ({_state_size(b, st)} needed)")),
}


def _has_integer(ident: str) -> bool:
    return any(p.kind == "Integer" for p in entry(BLOCK_OF[ident]).block.parameters)


#: the misuse cases whose answer names what differs between blocks: a variable of each type,
#: the value reference past the last, the size of a serialized state (every other case is the
#: shared guard code's, answered alike by every block of a backend)
PER_BLOCK = {"get the vr after the last", "serializeFMUstate into 4 bytes",
             *(f"{call} {prep} a Real" for call, prep in (
                 ("getInteger", "of"), ("setInteger", "on"), ("getBoolean", "of"),
                 ("setBoolean", "on"), ("getString", "of"), ("setString", "on"))),
             "getReal of an Integer", "setReal on an Integer"}


def _cases(fmus) -> list:
    """Every case in every state on MAIN's FMUs; the PER_BLOCK cases in StepComplete on every
    other FMU; the rest of the product exhaustive."""
    out = []
    for f in fmus:
        for case, (states, _) in MISUSE.items():
            if "an Integer" in case and not _has_integer(f):
                continue
            for st in states:
                core = BLOCK_OF[f] == MAIN or (case in PER_BLOCK and st == S)
                out.append(pytest.param(f, case, st, marks=() if core else EXHAUSTIVE))
    return out


def _clocked_cases(fmus) -> list:
    """The clocked controllers: every case in Step Mode on MAIN's (the guard code and the
    state handles are the front's and the glue's of the FMUs without a clock, checked in every
    state above; Step Mode is reached through Event Mode and a tick), the rest exhaustive."""
    out = []
    for f in fmus:
        for case, (states, _) in MISUSE.items():
            if "an Integer" in case and not _has_integer(f):
                continue
            for st in states:
                core = BLOCK_OF[f] == MAIN and st == S
                out.append(pytest.param(f, case, st, marks=() if core else EXHAUSTIVE))
    return out


MISUSE_CASES = _cases([*MISUSE_FMUS, *MISUSE_FMUS3]) + _clocked_cases(MISUSE_CLOCKED)


def _main_first(fmus) -> list:
    """One case per FMU: MAIN's FMUs (one per backend) in the default run, the others
    exhaustive (the guard code they share is MAIN's)."""
    return [pytest.param(f, marks=() if BLOCK_OF[f] == MAIN else EXHAUSTIVE) for f in fmus]


def _misuse(fmu, case: str, state: str, references, host: type[Bare] = Bare):
    """Run ``case`` in ``state`` on a fresh instance of ``fmu`` (through ``host``): its status
    and log lines, the line of the fmi2DoStep that follows (in Error), and then a reset and a
    run."""
    b = host(fmu)
    try:
        b.bring(state)
        status, want = MISUSE[case][1](b)
        want = [b.words(w) for w in want]
        lines = b.lines()
        assert (status, lines) == (ERROR, want), (status, lines, want)
        # in Error now, like after any refused call: no step, and it names the first error
        assert b.call("fmi2DoStep", b.c, START + STEP, STEP, 1) == ERROR
        after = b.lines()
        first = want[0] if state != E else b.head() + b.words("fmi2EnterInitializationMode is not")
        assert len(after) == 1 and after[0].startswith(
            b.head() + b.words("fmi2DoStep is not allowed in state Error (no step after the error "
                               "\"") + first), after
        # still usable: reset, and a run gives the model's outputs bit for bit
        assert b.call("fmi2Reset", b.c) == OK
        assert b.run() == references[b.block]
        assert b.lines() == []
        return status, lines
    finally:
        b.free()


@needs_gcc
@pytest.mark.parametrize(("fmu", "case", "state"), MISUSE_CASES)
def test_misuse_is_an_error_never_fatal_and_answered_alike(bare_fmus, references, fmu, case,
                                                           state):
    """Every FMU of both FMI versions (an FMI 3.0 FMU through FMU3Slave, in FMI 3.0's words:
    fmi3GetFloat64, Float64, fmi3EnterInitializationMode's times, FMUState...): fmi2Error,
    never fmi2Fatal, never a crash, the expected line; a Python FMU and its twin are checked
    against the same line, word for word (:data:`DIFFERS` aside)."""
    _misuse(bare_fmus[fmu], case, state, references, host_of(fmu))


def test_the_misuse_matrix_covers_every_case_state_and_fmu():
    assert PER_BLOCK <= set(MISUSE)
    # the default run's cases (a ParameterSet holds MarkDecorators, whose .mark is compared)
    core = [p.values for p in MISUSE_CASES if EXHAUSTIVE.mark not in [m.mark for m in p.marks]]
    for fmus in (MISUSE_FMUS, MISUSE_FMUS3):
        mains = [f for f in fmus if BLOCK_OF[f] == MAIN]
        assert len(mains) == 2  # its Python FMU and its twin
        for f in mains:
            assert {(c, st) for g, c, st in core if g == f} == {
                (c, st) for c, (states, _) in MISUSE.items() for st in states}
        assert {f for f, _, _ in core if f in fmus} == set(fmus)  # each FMU: what differs
    mains = [f for f in MISUSE_CLOCKED if BLOCK_OF[f] == MAIN]
    assert len(mains) == 2  # the clocked Python FMU and the clocked twin
    for f in mains:
        assert {(c, st) for g, c, st in core if g == f} == {
            (c, S) for c, (states, _) in MISUSE.items() if S in states}
    assert {(f, c, st) for f, c, st in (p.values for p in MISUSE_CASES) if f in MISUSE_CLOCKED
            } == {(f, c, st) for f in MISUSE_CLOCKED for c, (states, _) in MISUSE.items()
                  for st in states if "an Integer" not in c or _has_integer(f)}
    assert len({p.values for p in MISUSE_CASES}) == len(MISUSE_CASES)  # nothing twice
    assert {s for _, _, s in core} == set(STATES)
    with_integer = {"QuadrotorPlant", "SMC2Controller", "TargetSensor", "TargetEstimator"}
    assert {f for f, c, _ in (p.values for p in MISUSE_CASES) if "an Integer" in c} == {
        f"{n}{suffix}" for n in with_integer for suffix in ("", "3", "C", "C3")} | {
        f for f in MISUSE_CLOCKED if _has_integer(f)}


@needs_gcc
@pytest.mark.parametrize("fmu", _main_first(MISUSE_FMUS3))
def test_fmi3_fmus_refuse_what_fmi3_asks_and_they_cannot_give(bare_fmus, references, fmu):
    """What only FMI 3.0 can ask: an event mode or intermediate variables at instantiation
    (NULL and a line), and nValues other than nvr (fmi3Error, a line, Error like any misuse);
    a Python FMU in the words of its twin. The library still makes working instances."""
    folder, md = bare_fmus[fmu]
    ident = md.coSimulation.modelIdentifier
    for kwargs, why in (({"eventModeUsed": True}, "event mode is not supported "
                         "(hasEventMode=false)"),
                        ({"requiredIntermediateVariables": [0]}, "intermediate variables are "
                         "not provided (providesIntermediateUpdate=false)")):
        slave = FMU3Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=ident,
                          instanceName="ask")
        seen = []
        with pytest.raises(Exception, match="Failed to instantiate"):
            slave.instantiate(**kwargs, logMessage=lambda env, status, cat, msg, seen=seen:
                              seen.append((status, msg.decode())))
        assert seen == [(ERROR, f"{ident} 'ask': {why}")], seen
    b = Bare3(bare_fmus[fmu])
    try:
        b.bring(S)
        vr, buf = _vrs(b.outs[0]), _doubles(2)
        for call in ("fmi3GetFloat64", "fmi3SetFloat64"):
            try:
                getattr(b.slave, call)(b.c, vr, 1, buf, 2)
                status = OK
            except FMICallException as exc:
                status = exc.status
            assert (status, b.lines()) == (ERROR, [b.head() + f"{call}: 2 values for 1 value "
                                                   "references (every variable is a scalar)"])
        assert b.call("fmi2Reset", b.c) == OK
        assert b.run() == references[BLOCK_OF[fmu]]
        assert b.lines() == []
    finally:
        b.free()


FAKE_HANDLES = ("freed", "freed twice", "never issued", "our own memory", "another FMU's")


def _stranger(fmu: str) -> str:
    """Another FMU whose live instance lends its handle: another block's Python FMU; for an
    FMI 3.0 FMU, the FMI 2.0 twin of its own block (the same model, another library)."""
    if fmu in MISUSE_FMUS3:
        return TWIN_OF[BLOCK_OF[fmu]]
    return "TargetTrajectory" if BLOCK_OF[fmu] != "TargetTrajectory" else "PaperDisturbance"


@needs_gcc
@pytest.mark.parametrize("fmu", _main_first(MISUSE_FMUS + MISUSE_FMUS3))
def test_calls_on_a_freed_or_never_issued_instance_are_refused(bare_fmus, references, fmu):
    """fmi2FreeInstance (fmi3FreeInstance) twice, and every call on a handle the FMU did not
    hand out or freed (fmpy's freeInstance unloads the library too): Error, nothing to log to,
    no crash; the library still makes working instances."""
    host = host_of(fmu)
    b = host(bare_fmus[fmu])
    b.bring(S)
    c = b.c
    b.slave.freeInstance()
    b.call("fmi2FreeInstance", c)  # the second time: nothing
    junk = ctypes.create_string_buffer(256)
    stranger = Bare(bare_fmus[_stranger(fmu)], "stranger")
    handles = {"freed": c, "never issued": 0x40, "our own memory": ctypes.addressof(junk),
               "another FMU's": stranger.c}
    st = fmi2FMUstate()
    calls = [("fmi2DoStep", START + STEP, STEP, 1), ("fmi2GetReal", _vrs(b.outs[0]), 1, _doubles()),
             ("fmi2SetReal", _vrs(b.outs[0]), 1, _doubles()), ("fmi2Terminate",), ("fmi2Reset",),
             ("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0), ("fmi2EnterInitializationMode",),
             ("fmi2GetFMUstate", ctypes.byref(st)), ("fmi2SetFMUstate", None),
             ("fmi2SetDebugLogging", 1, 0, None)]
    for what, h in handles.items():
        for fn, *args in calls:
            assert b.call(fn, h, *args) == ERROR, (what, fn)
        if what != "another FMU's":
            b.call("fmi2FreeInstance", h)
    assert b.book.messages("bare") == [] and stranger.lines() == []  # nobody to log to
    assert st.value is None
    stranger.bring(S)  # the other FMU's instance was not touched
    stranger.free()
    b.book.close()
    again = host(bare_fmus[fmu], "again")
    assert again.run() == references[BLOCK_OF[fmu]]
    again.free()
    again.slave.freeInstance()  # twice through fmpy: no crash
    assert again.lines() == []


@needs_gcc
@pytest.mark.parametrize("fmu", MISUSE_FMUS + MISUSE_FMUS3)
def test_a_wrong_guid_is_refused_with_a_line_and_a_right_one_works(bare_fmus, references, fmu):
    folder, md = bare_fmus[fmu]
    host = host_of(fmu)
    b = host(bare_fmus[fmu], "guid", guid="{00000000-0000-0000-0000-000000000000}")
    assert b.c is None
    assert b.lines() == [b.words(f"{md.coSimulation.modelIdentifier} 'guid': wrong GUID "
                                 f"(expected {md.guid})")]
    b.book.close()
    good = host(bare_fmus[fmu], "guid")
    assert good.run() == references[BLOCK_OF[fmu]]
    good.free()
