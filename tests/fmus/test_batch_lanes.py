"""The batched runner's lane groups (batch.c run_group, fmus/native/plant_rk4.h, stsm_law.h):
worlds stepped in lockstep, the plant's RK4 and STSM's outputs and advance of a group in the
lanes of one vector, the plant's check_state of them at once, give each world exactly
the record it has stepped alone (one world after the other, the plant's scalar step), whatever
its neighbours do: diverge and leave the group at other steps, step with other flags
(torques in body axes, d2 as a torque), or with the rotor model (stepped alone); and the
loader refuses a library of another layout or other sources."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from quadtrack.orchestration.cosim import System
from quadtrack.orchestration.cosim import batch as B
from quadtrack.paths import SYSTEMS_DIR

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None,
                                reason="gcc is not on PATH: the batched runner is C")

FINE = {"PaperDisturbance.scale": 0.5}
#: tilted starts under strong disturbances: PC&STSM's plant leaves |theta| < pi/2 at steps
#: 686, 748 and 671 (Gauss-Seidel, 1 ms)
TILT = {"QuadrotorPlant.theta0": 1.5, "PaperDisturbance.scale": 8.0}
DIVERGE = [TILT, {"QuadrotorPlant.theta0": 1.55, "PaperDisturbance.scale": 4.0},
           {"QuadrotorPlant.theta0": 1.55, "PaperDisturbance.scale": 8.0}]
#: worlds whose plant branches otherwise: other lane keys, and the rotor model (no lanes)
BODY = {"QuadrotorPlant.torque_frame": 1, "QuadrotorPlant.theta0": 0.3}
D2 = {"QuadrotorPlant.d2_mode": 1, "PaperDisturbance.scale": 0.1}
ROTORS = {"QuadrotorPlant.actuation": 1, "QuadrotorPlant.tau_motor": 0.01}
#: three lane groups of 4 (batch.LANES), each of mixed keys and with worlds that leave it at
#: other steps: the last group's at 154 (d2), 76 (rotors) and 649 (body axes)
WORLDS = [FINE, DIVERGE[0], BODY, DIVERGE[2],
          ROTORS, D2, DIVERGE[1], {**BODY, **D2},
          {**FINE, "QuadrotorPlant.m": 0.8}, {**D2, "PaperDisturbance.scale": 1.5},
          {**ROTORS, **TILT}, {**BODY, **TILT}]
HANDED_AT = {1: 686, 3: 671, 6: 748, 9: 154, 10: 76, 11: 649}


def test_each_world_of_a_lane_group_is_its_world_alone(batch_library, twins_dir):
    """12 worlds, 1 s at 1 ms, every 10 ms: in lane groups (one thread, so groups are the
    list's consecutive worlds) each world's record, its hand-back and the step of it equal
    its run alone without lanes, bit for bit; the diverging worlds leave at six steps."""
    system = System.load(SYSTEMS_DIR / "pcstsm-native-all.ssd", fmu_dir=twins_dir)
    run = dict(stop_time=1.0, step=1e-3, output_interval=0.01, library=batch_library,
               hand_back=False)
    grouped = B.run_batch(system, WORLDS, threads=1, **run)
    assert grouped.engine == "batch"
    assert grouped.handed_at == HANDED_AT
    for i, sample in enumerate(WORLDS):
        alone = B.run_batch(system, [sample], lanes=False, **run)
        if i in grouped.handed:
            assert alone.handed == [0] and alone.handed_at[0] == grouped.handed_at[i]
            continue
        assert alone.handed == [] and grouped.outcomes[i].names == alone.outcomes[0].names
        np.testing.assert_array_equal(grouped.outcomes[i].data, alone.outcomes[0].data)
    # the flags acted: without them the body-axes and d2 worlds step otherwise
    plain = B.run_batch(system, [{**BODY, "QuadrotorPlant.torque_frame": 0},
                                 {**D2, "QuadrotorPlant.d2_mode": 0}], threads=1, **run)
    assert not np.array_equal(grouped.outcomes[2].data, plain.outcomes[0].data)
    assert not np.array_equal(grouped.outcomes[5].data, plain.outcomes[1].data)
    # two threads share the groups otherwise: the same worlds
    two = B.run_batch(system, WORLDS, threads=2, **run)
    assert two.handed_at == grouped.handed_at
    for a, b in zip(grouped.outcomes, two.outcomes, strict=True):
        assert (a is None) == (b is None)
        if a is not None:
            np.testing.assert_array_equal(a.data, b.data)


#: STSM's gains and filter otherwise in each world of a group (its sliding variables change
#: sign at other steps in each lane): no integral, no reaching terms, a slow filter, a fast
#: integral without the linear term; the last group also has a world that diverges at 655
STSM = "STSMAttitudeController."
GAINS = [{STSM + "k1": 0.0, STSM + "k2": 0.0, STSM + "k3": 0.0},
         {STSM + "lam": 3.0, STSM + "filter_wn": 15.0, STSM + "filter_zeta": 0.9},
         {STSM + "k2": 5.0, STSM + "k4": 0.0, "PaperDisturbance.scale": 2.0},
         {STSM + "k1": 2.0, STSM + "k3": 0.3, "QuadrotorPlant.theta0": 0.4},
         FINE, {**TILT, STSM + "lam": 6.0}, {STSM + "filter_wn": 80.0}]


def test_stsm_lanes_of_other_gains_are_each_world_alone(batch_library, twins_dir):
    """7 worlds of other STSM gains (two lane groups, one world diverging), 1 s at 1 ms: each
    world's record (STSM's torques among its columns) equals its run alone without lanes, bit
    for bit, and the gains acted (no two worlds' torques are the same)."""
    system = System.load(SYSTEMS_DIR / "pcstsm-native-all.ssd", fmu_dir=twins_dir)
    run = dict(stop_time=1.0, step=1e-3, output_interval=0.01, library=batch_library,
               hand_back=False)
    grouped = B.run_batch(system, GAINS, threads=1, **run)
    assert grouped.handed_at == {5: 655}
    torques = []
    for i, sample in enumerate(GAINS):
        alone = B.run_batch(system, [sample], lanes=False, **run)
        if i in grouped.handed:
            assert alone.handed == [0] and alone.handed_at[0] == 655
            continue
        np.testing.assert_array_equal(grouped.outcomes[i].data, alone.outcomes[0].data)
        names = grouped.outcomes[i].names
        torques.append(grouped.outcomes[i].data[:, [names.index(n) for n in ("U2", "U3", "U4")]])
    for a in range(len(torques)):
        for b in range(a):
            assert not np.array_equal(torques[a], torques[b])


@pytest.mark.parametrize("abi,lanes,source", [(1, 4, "x"), (B.ABI, 4, "0123456789abcdef"),
                                              (B.ABI, 0, "x")])
def test_a_stale_library_is_refused(abi, lanes, source, tmp_path):
    """A library of another QT_BATCH_ABI, of other sources, or of no valid lane count is
    refused with a BatchError that says to delete it (never called with a wrong layout)."""
    c = tmp_path / "stale.c"
    c.write_text(f'int qt_batch_abi(void) {{ return {abi}; }}\n'
                 f'int qt_batch_lanes(void) {{ return {lanes}; }}\n'
                 f'const char *qt_batch_source(void) {{ return "{source}"; }}\n'
                 'const char *qt_batch_models(void) { return ""; }\n'
                 'int qt_batch_run(const void *p) { (void)p; return -1; }\n')
    so = tmp_path / "stale.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-o", str(so), str(c)], check=True)
    with pytest.raises(B.BatchError, match="is not the batched runner of these sources"):
        B.load(so)


def test_lanes_are_checked():
    """flags() refuses a lane count the library cannot have."""
    from quadtrack.contract.errors import UsageError

    assert f"-DQT_LANES={B.LANES}" in B.flags()
    for bad in (0, 17, 2.0, True):
        with pytest.raises(UsageError, match="lanes must be an integer from 1 to 16"):
            B.flags(bad)
