"""snapshot() / restore() of a multi-rate and of a clocked run (issue 32): the master's held
outputs (a slower component's outputs between its steps, the zero-order hold) and each slower
component's next step come back with the FMU states, so a run restored between a slow
component's steps continues bit for bit as the uninterrupted run."""

from __future__ import annotations

import numpy as np
import pytest

from quadtrack.orchestration.catalog import native_system_file
from quadtrack.orchestration.cosim import Cosimulation, MasterError, System, simulate
from quadtrack.paths import SYSTEMS_DIR

H = 1e-3
#: position 50 Hz (every 20 base steps), attitude 100 Hz (every 10)
RATES = {"APFPCPositionController": 50.0, "STSMAttitudeController": 100.0}
#: the snapshot's base step: between both controllers' steps (105 = 5 mod 10 and mod 20)
K_SNAP = 105
STOP = 0.3


def _systems(twins_dir) -> dict[str, System]:
    """PC&STSM of the FMI 2.0 twins (multi-rate by ``rates=``) and of the FMI 3.0 twins with
    the clocked controllers (their clocks' intervals from the same rates)."""
    return {"multirate": System.load(native_system_file("pcstsm"), fmu_dir=twins_dir),
            "clocked": System.load(SYSTEMS_DIR / "pcstsm-fmi3-clocked.ssd", fmu_dir=twins_dir)}


@pytest.fixture(scope="module")
def systems(twins_dir):
    return _systems(twins_dir)


@pytest.fixture(scope="module")
def python_clocked(all_dir):
    """PC&STSM of the FMI 3.0 Python FMUs with the clocked Python controllers."""
    return System.load(SYSTEMS_DIR / "pcstsm-fmi3-clocked-python.ssd", fmu_dir=all_dir)


@pytest.mark.parametrize("which", ["multirate", "clocked", "clocked-python"])
def test_a_run_restored_between_slow_steps_continues_bit_for_bit(request, systems, which):
    """Snapshot at t = 0.105 s (both controllers between their steps, their outputs held
    since t = 0.1 s), run on to the end, restore, run again: the second run's rows equal the
    first's and the uninterrupted run's, every column (the held outputs were those of the
    later steps before the master restored them). The clocked Python controllers' front keeps
    its part (Step Mode, the held outputs, the model's time) with their FMU states."""
    system = request.getfixturevalue("python_clocked") if which == "clocked-python" \
        else systems[which]
    whole = simulate(system, STOP, H, rates=RATES)
    with Cosimulation(system, H, rates=RATES) as co:
        co.run(K_SNAP * H)
        snap = co.snapshot()
        first = co.run(STOP)
        co.restore(snap)
        again = co.run(STOP)
        co.release(snap)
    np.testing.assert_array_equal(again.data, first.data)
    np.testing.assert_array_equal(again.data[:, 1:], whole.data[K_SNAP:, 1:])
    # the snapshot is inside a hold: U1 (position loop) next changes at t = 0.12 s only
    u1 = again["U1"]
    assert u1[0] == u1[14] and u1[15] != u1[14]


def test_a_snapshot_of_other_rates_is_refused(systems):
    """A snapshot holds its run's rate multiples: restored into a run at other rates it would
    step the slower components at the wrong base steps, so it is refused."""
    system = systems["multirate"]
    with Cosimulation(system, H, rates=RATES) as a, Cosimulation(system, H) as b:
        a.run(0.01)
        snap = a.snapshot()
        try:
            with pytest.raises(MasterError, match="the snapshot was taken at the rate"):
                b.restore(snap)
        finally:
            a.release(snap)
