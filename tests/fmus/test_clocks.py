"""Clocked FMI 3.0 controllers (issue 32, item 2): ``<Block>C3Clocked.fmu``, the controllers'
FMI 3.0 twins with an input clock, and event mode in our master.

A clocked system at the rates of a multi-rate FMI 2.0 system gives its results bit for bit
(Gauss-Seidel); one controller driven by hand through fmpy's FMU3Slave, tick by tick, gives
the master's outputs; a clock that never ticks holds the outputs; bad intervals are refused;
fmpy validate finds nothing; an importer without event mode is told what to do."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from fmu_helpers import fmu3_slave, tick_by_hand, value_references

from quadtrack.fmus.clocks import BLOCKS, CLOCK_NAME, INTERVAL
from quadtrack.fmus.native.build import CLOCKED_BY_NAME, TWIN3_BY_NAME, TWIN_BY_NAME
from quadtrack.orchestration.cosim import GridError, MasterError, System, simulate
from quadtrack.orchestration.cosim.clocked import has_clocks
from quadtrack.orchestration.cosim.ssp import relocated_ssd_text
from quadtrack.orchestration.fmi import ClockDriver, FmuFile
from quadtrack.orchestration.fmi.clocks import MAX_EVENT_ITERATIONS
from quadtrack.paths import SYSTEMS_DIR

H = 1e-3
RATES = {"APFPCPositionController": 100.0, "STSMAttitudeController": 500.0}
CONTROLLERS = tuple(RATES)


def _system(tmp: Path, twins: Path, fmi: int, clocked: bool, name: str) -> System:
    """pcstsm with every block its native twin of FMI version ``fmi``; ``clocked``: the two
    controllers their clocked FMI 3.0 variants."""
    table = TWIN_BY_NAME if fmi == 2 else TWIN3_BY_NAME
    sources = {b: twins / f"{(CLOCKED_BY_NAME if clocked else table)[b].model_identifier}.fmu"
               for b in CONTROLLERS}
    others = ("TargetTrajectory", "PaperDisturbance", "QuadrotorPlant")
    sources |= {b: twins / f"{table[b].model_identifier}.fmu" for b in others}
    path = tmp / f"{name}.ssd"
    path.write_text(relocated_ssd_text(SYSTEMS_DIR / "pcstsm.ssd", sources=sources))
    return System.load(path)


@pytest.fixture(scope="module")
def systems(twins_dir, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("clocks")
    return {"fmi2": _system(tmp, twins_dir, 2, False, "fmi2"),
            "clocked": _system(tmp, twins_dir, 3, True, "clocked")}


def _same(a, b) -> list[str]:
    """The columns in which two results differ in any bit."""
    assert a.names == b.names
    return [n for n in a.names if not np.array_equal(a[n], b[n])]


@pytest.mark.parametrize("rates", [RATES, {}], ids=["100-500Hz", "equal"])
def test_clocked_system_equals_the_multirate_fmi2_system(systems, rates):
    """Gauss-Seidel: the clocked controllers ticked by the master at their clocks' intervals
    give the FMI 2.0 twins' multi-rate results bit for bit, every column, every row; the
    rates passed as for FMI 2.0 reach the FMUs as T_tick."""
    ref = simulate(systems["fmi2"], 0.5, step=H, rates=rates)
    got = simulate(systems["clocked"], 0.5, step=H, rates=rates)
    assert _same(ref, got) == []
    assert got.meta.get("rates", {}) == ref.meta.get("rates", {})
    assert got.meta["stepper"] == "python"  # event mode: the Python loop
    if rates:  # a slower controller really holds: U1 changes at its 10 ms ticks only
        u1 = got["APFPCPositionController.U1"] if "APFPCPositionController.U1" in got.names \
            else got["U1"]
        changes = np.flatnonzero(np.diff(u1)) + 1
        assert len(changes) > 10 and np.all(changes % 10 == 0)


def test_clocked_intervals_from_the_parameter(systems):
    """T_tick set as a start value is the rate: the same run as the rate given."""
    sys2 = systems["clocked"]
    ref = simulate(sys2, 0.2, step=H, rates=RATES)
    comp = {n: dict(sys2.components[n].parameters) for n in CONTROLLERS}
    try:
        for n, hz in RATES.items():
            sys2.components[n].parameters[INTERVAL.name] = 1.0 / hz
        got = simulate(sys2, 0.2, step=H)
    finally:
        for n in CONTROLLERS:
            sys2.components[n].parameters.clear()
            sys2.components[n].parameters.update(comp[n])
    assert _same(ref, got) == []
    assert got.meta["rates"] == RATES


def test_jacobi_ticks_sample_the_inputs_of_their_instant(systems):
    """Jacobi: a clocked controller ticks where its inputs are set, after every output at
    t_k was read, so its new outputs are seen (and recorded) from t_k + h on: U1 changes at
    the rows k * m + 1 only (docs/fmus.md, "Clocked FMI 3.0 controllers")."""
    got = simulate(systems["clocked"], 0.3, step=H, rates=RATES, mode="jacobi")
    u1 = got["U1"]
    changes = np.flatnonzero(np.diff(u1)) + 1
    assert len(changes) > 10 and np.all(changes % 10 == 1)
    assert np.all(np.isfinite(got["x"]))


@pytest.mark.parametrize("value, words", [
    (0.0, "T_tick=0.0 must be > 0"),
    (float("nan"), "T_tick=nan must be finite"),
    (1.5e-3, "not a whole multiple of the base step"),
    (5e-4, "faster than the base step"),
])
def test_bad_clock_intervals_are_refused(systems, value, words):
    """An interval the FMU refuses (0, NaN) fails the initialization with its line; one the
    base step cannot serve is a GridError naming the clock."""
    sys2 = systems["clocked"]
    params = sys2.components["STSMAttitudeController"].parameters
    params[INTERVAL.name] = value
    try:
        with pytest.raises((MasterError, GridError, ValueError)) as err:
            simulate(sys2, 0.01, step=H)
    finally:
        del params[INTERVAL.name]
    assert words in str(err.value)


def test_a_rate_against_the_clocks_interval_is_refused(systems):
    sys2 = systems["clocked"]
    params = sys2.components["STSMAttitudeController"].parameters
    params[INTERVAL.name] = 0.01
    try:
        with pytest.raises(GridError, match="is not the component's rate 500 Hz"):
            simulate(sys2, 0.01, step=H, rates=RATES)
    finally:
        del params[INTERVAL.name]


# -- one controller by hand ------------------------------------------------------------------
def test_one_controller_by_hand_gives_the_masters_outputs(systems, twins_dir):
    """STSM at 500 Hz driven tick by tick through fmpy's FMU3Slave with the inputs the
    master's run recorded at each tick: the outputs of every tick equal the master's."""
    run = simulate(systems["clocked"], 0.2, step=H, rates=RATES)
    name = "STSMAttitudeController"
    tick_by_hand(twins_dir / f"{CLOCKED_BY_NAME[name].model_identifier}.fmu",
                 systems["clocked"].components[name], run, RATES[name], H, every=2)


def test_a_clock_that_never_ticks_holds_the_outputs(twins_dir):
    """Event Modes and steps without fmi3SetClock: the outputs stay those of initialization,
    whatever the inputs; the first tick computes new ones."""
    name = "APFPCPositionController"
    slave, md, _ = fmu3_slave(twins_dir / f"{CLOCKED_BY_NAME[name].model_identifier}.fmu", "idle")
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    ins = [v.name for v in md.modelVariables if v.causality == "input" and v.type != "Clock"]
    slave.enterInitializationMode(startTime=0.0)
    slave.exitInitializationMode()
    y0 = slave.getFloat64(value_references(md, outs))
    slave.updateDiscreteStates()
    slave.enterStepMode()
    for k in range(20):
        slave.enterEventMode()
        slave.setFloat64(value_references(md, ins),
                         [0.1 * (j + 1) * (k + 1) for j in range(len(ins))])
        slave.updateDiscreteStates()
        assert slave.getFloat64(value_references(md, outs)) == y0
        slave.enterStepMode()
        slave.doStep(k * H, H)
        assert slave.getFloat64(value_references(md, outs)) == y0
    slave.enterEventMode()
    slave.setClock(value_references(md, [CLOCK_NAME]), [True])
    slave.updateDiscreteStates()
    assert slave.getFloat64(value_references(md, outs)) != y0
    slave.freeInstance()


def test_without_event_mode_the_fmu_says_what_to_run(twins_dir):
    """FMI 3.0 requires eventModeUsed of an FMU with clocks: instantiation fails with a line
    naming the FMU without a clock."""
    name = "SMC2Controller"
    with pytest.raises(RuntimeError, match="Failed to instantiate FMU") as err:
        fmu3_slave(twins_dir / f"{CLOCKED_BY_NAME[name].model_identifier}.fmu", "plain",
               event_mode=False)
    assert ("the FMU has clocks, so FMI 3.0 requires eventModeUsed=true (an importer without "
            "event mode runs SMC2ControllerC3.fmu" in str(err.value))
    md = read_model_description(str(twins_dir / f"{CLOCKED_BY_NAME[name].model_identifier}.fmu"))
    assert md.coSimulation.hasEventMode


@pytest.mark.parametrize("block", BLOCKS)
def test_fmpy_validate_finds_nothing(twins_dir, block):
    path = twins_dir / f"{CLOCKED_BY_NAME[block].model_identifier}.fmu"
    assert validate_fmu(str(path)) == []
    f = FmuFile(path)
    assert f.clocks == (CLOCK_NAME,)
    assert CLOCK_NAME not in f.inputs
    clocked = [v for v in f.md.modelVariables if v.causality in ("input", "output")
               and v.type != "Clock"]
    assert clocked and all(v.clocks and v.clocks[0].name == CLOCK_NAME for v in clocked)


# -- the driver's own checks, with a stand-in function table ------------------------------------
class _Inst:
    """An FmuInstance stand-in for ClockDriver: its file's clock and a table of functions."""

    def __init__(self, fmi, twins_dir):
        self.name = "fake"
        self.file = FmuFile(twins_dir / f"{CLOCKED_BY_NAME['SMC2Controller'].model_identifier}"
                            ".fmu")
        self.fmi, self.c = fmi, None
        self.logbook = type("B", (), {"of": staticmethod(lambda n: [])})()

    def check(self, status, what, t):
        raise AssertionError(f"{what}: {status}")


def _table(update):
    ok = lambda *a: 0  # noqa: E731
    return {n: ok for n in ("fmi3EnterEventMode", "fmi3EnterStepMode", "fmi3SetClock",
                            "fmi3SetFloat64", "fmi3GetFloat64", "fmi3DoStep")} | {
        "fmi3UpdateDiscreteStates": update}


def test_an_event_that_never_settles_is_a_clear_error(twins_dir):
    calls = []

    def update(c, need, *rest):
        calls.append(1)
        need._obj.value = True  # always asks for one more
        return 0

    d = ClockDriver(_Inst(_table(update), twins_dir), None, None, 0, None, None, 0)
    from quadtrack.orchestration.fmi import FmuError
    with pytest.raises(FmuError, match="did not settle"):
        d.settle(0.25)
    assert len(calls) == MAX_EVENT_ITERATIONS


def test_an_early_return_is_refused(twins_dir):
    def step(c, t, h, nsp, event, terminate, early, last):
        early._obj.value, last._obj.value = True, t + h / 2
        return 0

    table = _table(lambda *a: 0) | {"fmi3DoStep": step}
    d = ClockDriver(_Inst(table, twins_dir), None, None, 0, None, None, 0)
    from quadtrack.orchestration.fmi import FmuError
    with pytest.raises(FmuError, match="returned early at t=0.0005 s although"):
        d.do_step(None, 0.0, H, True)


def test_clocked_ports_are_found(systems):
    from quadtrack.orchestration.cosim import Cosimulation

    with Cosimulation(systems["clocked"], H, rates=RATES) as co:
        flags = {p.name: has_clocks(p) for p in co._run.ports}
        assert co.rates() == RATES
    assert {n for n, f in flags.items() if f} == set(CONTROLLERS)


def test_an_ssp_package_names_its_clocked_fmus(systems):
    """export-ssp: a package with clocked FMUs carries a note for importers that cannot tick
    them; one without has none."""
    from quadtrack.orchestration.cosim.clocked import NOTE_MEMBER
    from quadtrack.orchestration.cosim.package import package_files

    note = package_files(systems["clocked"], rates=RATES)[NOTE_MEMBER].decode()
    assert "APFPCPositionController: APFPCPositionControllerC3Clocked.fmu" in note
    assert "eventModeUsed = true" in note
    assert NOTE_MEMBER not in package_files(systems["fmi2"])


def test_fmpys_container_is_not_built_of_clocked_fmus(systems, tmp_path):
    """fmpy's container would instantiate them without event mode and abort the process
    (measured: its Rust core panics "not yet implemented"): refused before."""
    from quadtrack.contract.errors import UsageError
    from quadtrack.orchestration.build.container import build_container

    with pytest.raises(UsageError, match="have clocks; fmpy's container cannot tick them"):
        build_container(systems["clocked"], tmp_path / "C.fmu")
    assert not (tmp_path / "C.fmu").exists()


def test_the_shipped_clocked_system_runs_the_fmi3_twins_rates(twins_dir):
    """pcstsm-fmi3-clocked.ssd with --rate's rates equals pcstsm-fmi3-native.ssd at them, bit
    for bit; without rates its controllers tick at T_tick's default, every base step."""
    clocked = System.load(SYSTEMS_DIR / "pcstsm-fmi3-clocked.ssd", fmu_dir=twins_dir)
    native = System.load(SYSTEMS_DIR / "pcstsm-fmi3-native.ssd", fmu_dir=twins_dir)
    assert _same(simulate(native, 0.3, step=H, rates=RATES),
                 simulate(clocked, 0.3, step=H, rates=RATES)) == []
    assert _same(simulate(native, 0.1, step=H), simulate(clocked, 0.1, step=H)) == []
    assert INTERVAL.default == H


def test_a_snapshot_of_a_clocked_system_replays_bit_for_bit(systems):
    """The clocked twins' FMU states (Step Mode, their time, the clock's flag, the held
    outputs) bring a run back: the replay equals the first run."""
    from quadtrack.orchestration.cosim import Cosimulation

    with Cosimulation(systems["clocked"], H, rates=RATES) as co:
        snap = co.snapshot()
        first = co.run(0.1)
        co.restore(snap)
        again = co.run(0.1)
        co.release(snap)
    assert _same(first, again) == []


def test_reinitialize_keeps_the_clocks_and_refuses_another_interval(systems):
    """fmi3Reset and a new initialization give the first run again; a new T_tick (another
    rate, so other exchange lists) is refused: a new Cosimulation takes it."""
    from quadtrack.orchestration.cosim import Cosimulation

    with Cosimulation(systems["clocked"], H, rates=RATES) as co:
        first = co.run(0.05)
        co.reinitialize()
        assert _same(first, co.run(0.05)) == []
        with pytest.raises(GridError, match="its interval 0.004 s .* is not the component's"):
            co.reinitialize({"STSMAttitudeController.T_tick": 0.004})
    with Cosimulation(systems["clocked"], H) as co:  # no rate given: the interval is the rate
        with pytest.raises(MasterError, match="a clock's interval changed"):
            co.reinitialize({"STSMAttitudeController.T_tick": 0.004})


@pytest.mark.slow  # why_not builds the batched runner's library first (about 10 s)
def test_the_batched_runner_leaves_clocked_systems_to_the_master(systems):
    """batch.c steps the twins' model files at the base step and knows no clock: a system
    with clocked FMUs runs on the FMU path (their T_tick would be lost otherwise)."""
    from quadtrack.orchestration.cosim.batch import why_not

    why = why_not(systems["clocked"])
    assert why is not None and "runs on the FMU path" in why
