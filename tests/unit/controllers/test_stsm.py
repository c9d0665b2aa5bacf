"""STSM attitude controller (controllers/stsm.py) on the plant's rotational dynamics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from quadtrack.contract import InputError, step
from quadtrack.controllers import STSM
from quadtrack.controllers.common import sgn
from quadtrack.controllers.stsm import filter_coefficients, reaching_term
from quadtrack.plant import Quadrotor
from quadtrack.plant.disturbance import paper_disturbance
from quadtrack.plant.quadrotor import derivatives

REF = [0.1, -0.1, math.pi / 3]
DT = 1e-3


def attitude_loop(T: float, disturbance: float = 0.0, plant_scale: float = 1.0, ref=REF):
    """Quadrotor (Θ(0) = [0.2, 0.2, 0.5], the paper's ground start) + STSM at 1 ms.

    U1 = m·g keeps translation irrelevant. Returns time, Θ, s (the sliding variable of each
    sample) as arrays. The STSM keeps the nominal inertia; ``plant_scale`` scales the plant's.
    """
    d = Quadrotor.block.defaults()
    q = Quadrotor(**{k: d[k] * plant_scale for k in ("m", "Ixx", "Iyy", "Izz")})
    c = STSM()
    u1 = q.params["m"] * q.params["g"]
    n = int(round(T / DT))
    ts, thetas, ss = np.empty(n), np.empty((n, 3)), np.empty((n, 3))
    for k in range(n):
        t = k * DT
        y = q.outputs(t, ())
        uc = [*y[6:12], *ref]
        tau = c.outputs(t, uc)
        ts[k], thetas[k], ss[k] = t, y[6:9], c.sliding_variable(uc)
        q.advance(t, [u1, *tau, 0.0, 0.0, 0.0, *paper_disturbance(t, disturbance)[3:]], DT)
        c.advance(t, uc, DT)
    return ts, thetas, ss


@pytest.fixture(scope="module")
def nominal():
    return attitude_loop(3.0)


@pytest.fixture(scope="module")
def disturbed():
    return attitude_loop(5.0, disturbance=1.0)


def _entry_time(ts, values, band):
    """First sample time from which every later |value| (all axes) stays below ``band``."""
    outside = np.nonzero(np.abs(values).max(axis=1) >= band)[0]
    return ts[outside[-1] + 1] if outside.size else ts[0]


def test_sliding_variable_reaches_band_in_finite_time(nominal):
    ts, _, ss = nominal
    assert np.abs(ss[0]).max() > 5.0  # s(0) = λ·e1(0) = 10·(Θ(0) − Θd): far from the surface
    t_reach = _entry_time(ts, ss, 0.05)
    assert 0.2 < t_reach < 1.0
    # once there, only discrete-time chattering of order (k3 + |v|)·dt remains
    assert np.abs(ss[ts >= 1.0]).max() < 0.01


def test_attitude_error_converges(nominal):
    ts, th, _ = nominal
    e1 = np.abs(th - REF)
    assert e1[0].max() == pytest.approx(abs(0.5 - math.pi / 3))
    assert e1[ts >= 1.0].max() < 0.01
    assert e1[-1].max() < 1e-3


def test_disturbed_attitude_error_below_0_01_after_1s(disturbed):
    """d2 (≤ 0.7 rad/s², matched) is dominated by k3 = 3: |e1| < 0.01 rad from 1 s on."""
    ts, th, ss = disturbed
    e1 = np.abs(th - REF)
    assert e1[ts >= 1.0].max() < 0.01
    assert _entry_time(ts, ss, 0.05) < 1.0
    assert np.abs(ss[ts >= 1.0]).max() < 0.01


def test_robust_to_inertia_error():
    """Plant inertia ×1.3 and ×0.7 (controller keeps J0), with d2: |e1| < 0.01 after 1.5 s."""
    for scale in (1.3, 0.7):
        ts, th, _ = attitude_loop(3.0, disturbance=1.0, plant_scale=scale)
        assert np.abs(th - REF)[ts >= 1.5].max() < 0.01


def test_without_robust_term_disturbance_is_not_rejected():
    """Sanity check that the disturbed test has teeth: with k1 = k2 = k3 = 0 (only k4·s left)
    the constant part of d2 leaves a steady offset far above 0.01 rad."""
    q, c = Quadrotor(), STSM(k1=0.0, k2=0.0, k3=0.0)
    u1 = q.params["m"] * q.params["g"]
    for k in range(3000):
        y = q.outputs(k * DT, ())
        tau = c.outputs(k * DT, [*y[6:12], *REF])
        c.advance(k * DT, [*y[6:12], *REF], DT)
        q.advance(k * DT, [u1, *tau, 0.0, 0.0, 0.0, *paper_disturbance(k * DT)[3:]], DT)
    assert np.abs(np.subtract(q.outputs(3000 * DT, ())[6:9], REF)).max() > 0.01


@pytest.mark.parametrize("with_d2", [False, True])
def test_closed_loop_sliding_dynamics_is_the_reaching_law(with_d2):
    """With the nominal plant, ṡ = −k1|s|^½sgn(s) + v − k3·sgn(s) − k4·s + d̄ exactly (eq. 44)."""
    rng = np.random.default_rng(1)
    p = STSM.block.defaults()
    lam, k1, k3, k4 = p["lam"], p["k1"], p["k3"], p["k4"]
    w2, dmp = p["filter_wn"] ** 2, 2 * p["filter_zeta"] * p["filter_wn"]
    for _ in range(30):
        c = STSM()
        c.set_state([1.0, *rng.uniform(-0.5, 0.5, 3), *rng.normal(size=3),
                     *rng.normal(size=3)])  # a started filter, Θd, Θ̇d and v at random
        th = rng.uniform(-1.2, 1.2, 3)
        thd = rng.normal(size=3)
        raw = rng.uniform(-0.5, 0.5, 3)
        tau = c.outputs(0.0, [*th, *thd, *raw])
        d2 = rng.normal(size=3) if with_d2 else np.zeros(3)
        s_state = [0.0] * 6 + [*th, *thd]
        acc = np.array(derivatives(s_state, [0.0, *tau, 0, 0, 0, *d2], 0.5, 9.8,
                                   *(p[k] for k in ("Ixx", "Iyy", "Izz")))[9:])
        fdd = w2 * (raw - np.array(c.ref)) - dmp * np.array(c.ref_dot)
        e2 = thd - np.array(c.ref_dot)
        s = np.array(c.sliding_variable([*th, *thd, *raw]))
        np.testing.assert_allclose(s, lam * (th - c.ref) + e2, atol=1e-12)
        s_dot = lam * e2 + acc - fdd
        law = [reaching_term(s[i], c.v[i], k1, k3, k4) for i in range(3)]
        np.testing.assert_allclose(s_dot, np.add(law, d2), atol=1e-8)


def test_reaching_term_and_sgn():
    assert sgn(2.0) == 1.0 and sgn(-1e-300) == -1.0 and sgn(0.0) == 0.0
    assert reaching_term(4.0, 0.5, 0.5, 3.0, 2.0) == pytest.approx(-0.5 * 2 + 0.5 - 3 - 8)
    assert reaching_term(-4.0, 0.0, 0.5, 3.0, 2.0) == pytest.approx(0.5 * 2 + 3 + 8)
    assert reaching_term(0.0, 0.25, 0.5, 3.0, 2.0) == 0.25


def test_default_gains_meet_stability_conditions():
    """k1, k2 > 0; Q = [[k4, −½], [−½, λ]] ≻ 0 ⇔ k4·λ > 0.25 (eq. 47); k3 > sup|d2| = 0.7."""
    p = STSM.block.defaults()
    assert p["k1"] > 0 and p["k2"] > 0
    assert np.linalg.eigvalsh([[p["k4"], -0.5], [-0.5, p["lam"]]]).min() > 0
    assert p["k4"] * p["lam"] > 0.25 and p["k3"] > 0.7


# -- command filter and block mechanics --------------------------------------------------------
def test_filter_coefficients_are_rk4_of_the_filter():
    wn, zeta, h = 40.0, 1.0, 1e-3
    p11, p12, p21, p22, g1, g2 = filter_coefficients(wn, zeta, h)
    # a constant reference is a fixed point: f = r, ḟ = 0
    assert p11 + g1 == pytest.approx(1.0, abs=1e-15) and p21 + g2 == pytest.approx(0.0, abs=1e-15)
    # and the map is exp(A·h) to RK4 accuracy (local error O((ωn·h)^5))
    A = np.array([[0.0, 1.0], [-wn * wn, -2 * zeta * wn]])
    np.testing.assert_allclose([[p11, p12], [p21, p22]], expm(A * h), rtol=0, atol=1e-6)


def test_filter_starts_at_first_reference_and_tracks_without_overshoot():
    c = STSM()
    first = [0.0] * 6 + [0.3, -0.2, 1.0]
    before = c.outputs(0.0, first)
    assert not c.started and c.outputs(0.0, first) == before  # reading changes nothing
    assert c._filter(first) == ([0.3, -0.2, 1.0], [0.0, 0.0, 0.0])
    c.advance(0.0, first, DT)
    assert c.started
    assert c.ref == pytest.approx([0.3, -0.2, 1.0], abs=1e-15)
    # a step of the raw reference: critically damped 2nd order, 40 rad/s
    hist = []
    for _ in range(300):
        c.advance(0.0, [0.0] * 6 + [0.5, -0.2, 1.0], DT)
        hist.append(c.ref[0])
    hist = np.array(hist)
    assert np.all(np.diff(hist) >= -1e-15) and hist.max() <= 0.5 + 1e-12  # monotone, no overshoot
    t = 0.1  # f(t) = r − Δ(1 + ωn t)e^{−ωn t}
    assert hist[99] == pytest.approx(0.5 - 0.2 * (1 + 40 * t) * math.exp(-40 * t), abs=1e-6)
    assert hist[-1] == pytest.approx(0.5, abs=1e-3)


def test_state_round_trip_and_input_check():
    c = STSM()
    u = [0.2, 0.2, 0.5, 0.1, -0.1, 0.3, *REF]
    for _ in range(20):
        c.advance(0.0, u, DT)
    state = c.get_state()
    first = step(c, 0.0, u, DT)
    after = c.get_state()
    c.advance(0.0, u, DT)
    c.set_state(state)
    assert step(c, 0.0, u, DT) == first and c.get_state() == after
    fresh = STSM()
    fresh.set_state(state)
    assert step(fresh, 0.0, u, DT) == first
    c.reset()
    assert not c.started and c.v == [0.0, 0.0, 0.0]
    with pytest.raises(InputError, match="psi_d"):
        c.outputs(0.0, [*u[:8], math.inf])
