"""Moving targets (plant/target.py) and the paper's disturbance (plant/disturbance.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from model_helpers import central_difference

from quadtrack.controllers.stsm import STSM
from quadtrack.plant import AERIAL, GROUND, Disturbance, Target
from quadtrack.plant.disturbance import paper_disturbance

TIMES = [0.0, 0.3, 1.0, 2.5, 7.0, 13.7, 20.0]


@pytest.mark.parametrize("t", TIMES)
def test_ground_target_is_t_sin_t_0(t):
    np.testing.assert_allclose(
        Target(**GROUND).outputs(t),
        [t, math.sin(t), 0.0, 1.0, math.cos(t), 0.0, 0.0, -math.sin(t), 0.0],
        rtol=0, atol=1e-14,
    )
    assert Target().outputs(t) == Target(**GROUND).outputs(t)  # ground = the defaults


@pytest.mark.parametrize("t", TIMES)
def test_aerial_target_is_helix(t):
    np.testing.assert_allclose(
        Target(**AERIAL).outputs(t),
        [math.cos(t), math.sin(t), 0.5 * t, -math.sin(t), math.cos(t), 0.5,
         -math.cos(t), -math.sin(t), 0.0],
        rtol=0, atol=1e-14,
    )


def test_targets_move_at_about_one_metre_per_second():
    """Spec §6: both targets at ≈ 1 m/s; the helix starts √2 m from the aerial start [0,0,−1]."""
    for preset in (GROUND, AERIAL):
        tg = Target(**preset)
        speeds = [np.linalg.norm(tg.outputs(t)[3:6]) for t in np.linspace(0, 20, 81)]
        assert 0.99 < min(speeds) and max(speeds) < 1.42
    p0 = Target(**AERIAL).outputs(0.0)[:3]
    assert np.linalg.norm(np.subtract([0.0, 0.0, -1.0], p0)) == pytest.approx(math.sqrt(2))


@pytest.mark.parametrize("preset", [GROUND, AERIAL,
                                    {"x_offset": 0.5, "x_rate": -0.2, "x_amp": 0.7, "x_freq": 2.3,
                                     "x_phase": 0.4, "z_amp": 0.3, "z_freq": 0.5,
                                     "z_phase": -1.0}])
@pytest.mark.parametrize("t", [0.2, 1.7, 6.1])
def test_velocity_and_acceleration_are_derivatives(preset, t):
    tg = Target(**preset)
    h = 1e-5
    y = np.array(tg.outputs(t))
    np.testing.assert_allclose(central_difference(lambda s: tg.outputs(s)[0:3], t, h), y[3:6],
                               atol=1e-8)
    np.testing.assert_allclose(central_difference(lambda s: tg.outputs(s)[3:6], t, h), y[6:9],
                               atol=1e-8)


# -- disturbance -------------------------------------------------------------------------------
@pytest.mark.parametrize(("t", "expected"), [
    (0.0, [0.0, 0.1, 0.1, 0.1, 0.5, 0.2]),
    (5.0, [0.1, 0.0, 0.0, 0.4, 0.1, 0.7]),      # 0.1πt = π/2
    (10.0, [0.0, -0.1, -0.1, 0.1, -0.3, 0.2]),  # 0.1πt = π
    (15.0, [-0.1, 0.0, 0.0, -0.2, 0.1, -0.3]),  # 0.1πt = 3π/2
    (20.0, [0.0, 0.1, 0.1, 0.1, 0.5, 0.2]),     # period 20 s
    (2.0, [0.1 * math.sin(0.2 * math.pi), 0.1 * math.cos(0.2 * math.pi),
           0.1 * math.cos(0.2 * math.pi), 0.3 * math.sin(0.2 * math.pi) + 0.1,
           0.4 * math.cos(0.2 * math.pi) + 0.1, 0.5 * math.sin(0.2 * math.pi) + 0.2]),
])
def test_paper_disturbance_values(t, expected):
    np.testing.assert_allclose(Disturbance().outputs(t), expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(paper_disturbance(t), expected, rtol=0, atol=1e-15)


@pytest.mark.parametrize("scale", [0.0, 0.5, 1.0, 2.0])
def test_disturbance_scale_multiplies(scale):
    d = Disturbance(scale=scale)
    for t in TIMES:
        np.testing.assert_allclose(d.outputs(t), np.multiply(scale, paper_disturbance(t)),
                                   rtol=1e-15, atol=0)
    if scale == 0.0:
        assert all(v == 0.0 for t in TIMES for v in d.outputs(t))


def test_d2_bound_is_below_k3():
    """sup|d2_i| = 0.7 rad/s² < k3 = 3: the matched disturbance the STSM's k3 must dominate."""
    ts = np.linspace(0.0, 20.0, 20001)
    d2 = np.abs([paper_disturbance(t)[3:] for t in ts])
    assert d2.max() == pytest.approx(0.7, abs=1e-6)
    assert d2.max() < STSM().params["k3"]
    d1 = np.abs([paper_disturbance(t)[:3] for t in ts])
    assert d1.max() == pytest.approx(0.1, abs=1e-9)
