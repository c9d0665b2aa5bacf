"""The quadrotor plant (plant/quadrotor.py): rigid-body physics, Euler-Lagrange structure, RK4."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from model_helpers import jacobian_fd

from quadtrack.contract import DivergenceError, InputError, step
from quadtrack.plant import Quadrotor
from quadtrack.plant.quadrotor import (
    coriolis_matrix,
    derivatives,
    inertia_matrix,
    inverse_mixing,
    lagrange_terms,
    mixing,
    rk4_step,
    rotation_matrix,
    solve_inertia,
)

M, G = 0.5, 9.8
INERTIAS = [(0.004, 0.004, 0.008), (0.004, 0.0055, 0.009)]  # paper values and a non-symmetric set
ZERO_D = [0.0] * 6


def random_attitudes(n: int, seed: int):
    """``n`` states (Θ, Θ̇) with |φ|, |θ| < π/2 (kept 0.1 rad away from the singularity)."""
    rng = np.random.default_rng(seed)
    lim = 0.5 * math.pi - 0.1
    for _ in range(n):
        theta = np.array([rng.uniform(-lim, lim), rng.uniform(-lim, lim),
                          rng.uniform(-math.pi, math.pi)])
        yield theta, rng.normal(scale=2.0, size=3)


def J_of(th, I) -> np.ndarray:
    return np.array(inertia_matrix(th[0], th[1], *I))


def C_of(th, thd, I) -> np.ndarray:
    return np.array(coriolis_matrix(th[0], th[1], *thd, *I))


def dJ_dTheta(th, I, h=1e-6) -> list[np.ndarray]:
    """∂J/∂Θ_k, k = 0..2, by central differences of inertia_matrix."""
    out = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        out.append((J_of(th + e, I) - J_of(th - e, I)) / (2 * h))
    return out


# -- hover and free fall -------------------------------------------------------------------------
@pytest.mark.parametrize("m", [0.5, 0.65])
def test_hover_stays_put(m):
    """U1 = m·g, zero torques, level attitude (any yaw): nothing moves over 1 s."""
    q = Quadrotor(m=m, x0=0.3, y0=-0.7, z0=1.5, phi0=0.0, theta0=0.0, psi0=0.5)
    start = q.get_state()
    for _ in range(1000):
        step(q, 0.0, [m * G, 0.0, 0.0, 0.0, *ZERO_D], 1e-3)
    assert np.max(np.abs(np.subtract(q.get_state(), start))) < 1e-12


def test_free_fall_is_minus_g():
    """U1 = 0: z(t) = z0 − g·t²/2, ż = −g·t; x, y and the (rate-free) attitude don't change."""
    q = Quadrotor(z0=1.5, phi0=0.2, theta0=-0.1, psi0=0.5)
    dt, n = 1e-3, 1000
    for k in range(1, n + 1):
        s = step(q, 0.0, [0.0] * 10, dt)
        t = k * dt
        assert s[2] == pytest.approx(1.5 - 0.5 * G * t * t, abs=1e-12)
        assert s[5] == pytest.approx(-G * t, abs=1e-12)
    assert s[2] == pytest.approx(1.5 - 4.9, abs=1e-12)
    assert s[0] == s[1] == s[3] == s[4] == 0.0
    assert s[6:12] == [0.2, -0.1, 0.5, 0.0, 0.0, 0.0]
    # and the acceleration itself, straight from the model
    a = derivatives([0.0, 0.0, 1.5, 0, 0, 0, 0.2, -0.1, 0.5, 0, 0, 0], [0.0] * 10, M, G,
                    0.004, 0.004, 0.008)
    assert a[3:6] == (0.0, 0.0, -G)


def test_thrust_acts_along_body_z():
    """m·P̈ = U1·R·e3 − m·g·e3 + d1: translational acceleration from the rotation matrix."""
    for th, _ in random_attitudes(20, seed=7):
        s = [0.0] * 6 + [*th, 0.0, 0.0, 0.0]
        u = [3.0, 0.0, 0.0, 0.0, 0.1, -0.2, 0.3, 0.0, 0.0, 0.0]
        acc = np.array(derivatives(s, u, M, G, 0.004, 0.004, 0.008)[3:6])
        R = np.array(rotation_matrix(*th))
        expected = (3.0 * R[:, 2] - M * G * np.array([0, 0, 1]) + np.array([0.1, -0.2, 0.3])) / M
        np.testing.assert_allclose(acc, expected, rtol=0, atol=1e-12)


# -- Euler-Lagrange structure -------------------------------------------------------------------
@pytest.mark.parametrize("I", INERTIAS)
def test_inertia_symmetric_positive_definite(I):
    for th, _ in random_attitudes(200, seed=1):
        J = J_of(th, I)
        assert np.array_equal(J, J.T)
        assert np.linalg.eigvalsh(J).min() > 0.0
    # J = WᵀIW (eq. 4)
    for th, _ in random_attitudes(20, seed=2):
        f, t = th[0], th[1]
        W = np.array([[1, 0, -math.sin(t)],
                      [0, math.cos(f), math.sin(f) * math.cos(t)],
                      [0, -math.sin(f), math.cos(f) * math.cos(t)]])
        np.testing.assert_allclose(J_of(th, I), W.T @ np.diag(I) @ W, rtol=0, atol=1e-15)


def test_inertia_degenerates_at_theta_half_pi():
    """The Euler model's singularity: det J → 0 as θ → π/2 (why the plant stops there)."""
    dets = [np.linalg.det(J_of([0.3, 0.5 * math.pi - e, 0.0], INERTIAS[0]))
            for e in (1e-1, 1e-2, 1e-3)]
    assert dets[0] > dets[1] > dets[2] > 0.0
    assert dets[2] < 1e-4 * np.linalg.det(J_of([0.3, 0.0, 0.0], INERTIAS[0]))


@pytest.mark.parametrize("I", INERTIAS)
def test_jdot_minus_2c_is_skew_symmetric(I):
    """N = J̇ − 2C skew: J̇ = Σ_k ∂J/∂Θ_k·Θ̇_k by central finite differences."""
    for th, thd in random_attitudes(50, seed=3):
        D = dJ_dTheta(th, I)
        Jdot = sum(D[k] * thd[k] for k in range(3))
        N = Jdot - 2.0 * C_of(th, thd, I)
        scale = np.abs(Jdot).max() + np.abs(C_of(th, thd, I)).max()
        assert np.abs(N + N.T).max() < 1e-7 * scale
        # not vacuous: J̇ and C are individually far from skew
        assert np.abs(Jdot).max() > 1e-2 * scale


@pytest.mark.parametrize("I", INERTIAS)
def test_coriolis_matches_christoffel_form(I):
    """C·Θ̇ equals C_ch·Θ̇ with the Christoffel form
    C_ch,ij = Σ_k ½(∂_k J_ij + ∂_j J_ik − ∂_i J_jk)·Θ̇_k (partials by central differences)."""
    for th, thd in random_attitudes(50, seed=4):
        D = dJ_dTheta(th, I)
        ch = np.array([[sum(0.5 * (D[k][i, j] + D[j][i, k] - D[i][j, k]) * thd[k]
                            for k in range(3)) for j in range(3)] for i in range(3)])
        h = C_of(th, thd, I) @ thd
        np.testing.assert_allclose(h, ch @ thd, rtol=0, atol=1e-8 * max(1.0, np.abs(h).max()))
        assert np.abs(h).max() > 1e-5  # well above the tolerance: the comparison has teeth


@pytest.mark.parametrize("I", INERTIAS)
def test_lagrange_terms_match_matrices(I):
    for th, thd in random_attitudes(100, seed=5):
        j13, j22, j23, j33, *h = lagrange_terms(th[0], th[1], *thd, *I)
        J = J_of(th, I)
        assert J[0, 0] == I[0] and J[0, 1] == 0.0
        np.testing.assert_allclose([j13, j22, j23, j33], [J[0, 2], J[1, 1], J[1, 2], J[2, 2]],
                                   rtol=1e-13, atol=1e-17)
        np.testing.assert_allclose(h, C_of(th, thd, I) @ thd, rtol=1e-12, atol=1e-15)


def test_rotation_matrix_orthonormal_zyx():
    for th, _ in random_attitudes(100, seed=6):
        R = np.array(rotation_matrix(*th))
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)
        f, t, p = th
        Rz = np.array([[math.cos(p), -math.sin(p), 0], [math.sin(p), math.cos(p), 0], [0, 0, 1]])
        Ry = np.array([[math.cos(t), 0, math.sin(t)], [0, 1, 0], [-math.sin(t), 0, math.cos(t)]])
        Rx = np.array([[1, 0, 0], [0, math.cos(f), -math.sin(f)], [0, math.sin(f), math.cos(f)]])
        np.testing.assert_allclose(R, Rz @ Ry @ Rx, atol=1e-15)


@pytest.mark.parametrize("I", INERTIAS)
def test_solve_inertia_solves(I):
    rng = np.random.default_rng(8)
    for th, _ in random_attitudes(100, seed=9):
        J = J_of(th, I)
        r = rng.normal(scale=0.01, size=3)
        a = np.array(solve_inertia(I[0], J[0, 2], J[1, 1], J[1, 2], J[2, 2], *r))
        np.testing.assert_allclose(J @ a, r, rtol=0, atol=1e-9 * np.abs(r).max())
        np.testing.assert_allclose(a, np.linalg.solve(J, r), rtol=1e-6)


# -- mixing ------------------------------------------------------------------------------------
def test_mixing_round_trip():
    rng = np.random.default_rng(10)
    for _ in range(100):
        w = rng.uniform(0.0, 2.0, size=4)
        b1, l, c1 = rng.uniform(0.5, 6.0, size=3)
        np.testing.assert_allclose(inverse_mixing(mixing(w, b1, l, c1), b1, l, c1), w,
                                   rtol=1e-12, atol=1e-12)
        U = rng.normal(size=4)
        np.testing.assert_allclose(mixing(inverse_mixing(U, b1, l, c1), b1, l, c1), U,
                                   rtol=1e-12, atol=1e-12)


def test_mixing_physics():
    """Equal rotors: pure lift 4·b1·ω²; the documented layout signs of eqs. 6-7."""
    assert mixing((1.0, 1.0, 1.0, 1.0), 5.0, 0.5, 2.0) == (20.0, 0.0, 0.0, 0.0)
    assert mixing((0.0, 0.0, 0.0, 1.0), 5.0, 0.5, 2.0) == (5.0, 2.5, 0.0, -2.0)
    assert mixing((0.0, 0.0, 1.0, 0.0), 5.0, 0.5, 2.0) == (5.0, 0.0, 2.5, 2.0)
    # hover of the paper's quadrotor: ω² = m·g/(4·b1) per rotor
    np.testing.assert_allclose(inverse_mixing((M * G, 0, 0, 0), 5.0, 0.5, 2.0),
                               [M * G / 20.0] * 4, rtol=1e-15)


# -- RK4 -----------------------------------------------------------------------------------------
def _integrate(dt: float, T: float = 1.0):
    s = [0.1, -0.2, 1.0, 0.5, 0.2, -0.3, 0.3, -0.2, 0.4, 0.8, -0.6, 1.1]
    u = [1.3 * M * G, 1.5e-3, -1.0e-3, 2.0e-3, 0.05, -0.03, 0.02, 0.3, -0.2, 0.4]
    for _ in range(int(round(T / dt))):
        s = rk4_step(s, u, dt, M, G, 0.004, 0.0045, 0.008)
    return np.array(s)


def test_rk4_is_fourth_order():
    ref = _integrate(1e-4)
    errs = [np.abs(_integrate(dt) - ref).max() for dt in (0.04, 0.02, 0.01)]
    assert errs[2] > 1e-9  # well above roundoff and the reference's own error (~1e-14)
    for coarse, fine in zip(errs, errs[1:], strict=False):
        assert 16.0 * 0.75 < coarse / fine < 16.0 * 1.25


def test_quadrotor_step_is_rk4_step():
    q = Quadrotor(m=0.6, Ixx=0.005)
    s0 = q.get_state()
    u = [6.0, 1e-3, -2e-3, 5e-4, 0.1, 0.0, -0.1, 0.2, 0.1, 0.0]
    assert step(q, 0.0, u, 2e-3)[:12] == rk4_step(s0[:12], u, 2e-3, 0.6, 9.8, 0.005, 0.004,
                                                  0.008)


# -- the block: errors leave the state alone, modes, state round trip ---------------------------
def test_initial_state_from_parameters():
    q = Quadrotor(x0=1.0, y0=2.0, z0=3.0, phi0=0.1, theta0=-0.2, psi0=0.3)
    assert q.outputs()[:12] == [1.0, 2.0, 3.0, 0, 0, 0, 0.1, -0.2, 0.3, 0, 0, 0]
    assert Quadrotor().outputs()[6:9] == [0.2, 0.2, 0.5]  # paper's ground case Θ(0)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("index", range(10))
def test_nonfinite_input_rejected_state_unchanged(index, bad):
    q = Quadrotor()
    for _ in range(3):
        step(q, 0.0, [M * G, 1e-4, 0, 0, *ZERO_D], 1e-3)
    before = q.get_state()
    u = [M * G, 1e-4, 0, 0, *ZERO_D]
    u[index] = bad
    with pytest.raises(InputError, match=q.block.input_names[index]):
        step(q, 0.0, u, 1e-3)
    assert q.get_state() == before


def test_divergence_rejected_state_unchanged():
    q = Quadrotor()
    state = [0, 0, 1, 0, 0, 0, 0.0, 0.5 * math.pi - 1e-3, 0.0, 0.0, 5.0, 0.0]
    q.set_state(state)
    with pytest.raises(DivergenceError, match="theta"):
        step(q, 0.0, [M * G, 0, 0, 0, *ZERO_D], 1e-3)
    assert q.get_state()[:12] == state
    q.set_state([0, 0, 1, 0, 0, 0, -0.5 * math.pi + 1e-3, 0.0, 0.0, -5.0, 0.0, 0.0])
    with pytest.raises(DivergenceError, match="phi"):
        step(q, 0.0, [M * G, 0, 0, 0, *ZERO_D], 1e-3)
    # a non-finite state (overflowing rates) is divergence too
    q.set_state([0, 0, 1, 0, 0, 0, 0.1, 0.1, 0.0, 1e300, 1e300, 1e300])
    with pytest.raises(DivergenceError):
        step(q, 0.0, [M * G, 0, 0, 0, *ZERO_D], 1e-3)


def test_d2_mode_torque_vs_accel_differ_by_inverse_inertia():
    I = (0.004, 0.004, 0.008)
    d2 = np.array([0.3, -0.4, 0.5])
    for th, thd in random_attitudes(20, seed=11):
        s = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, *th, *thd]
        u0 = [M * G, 1e-3, -2e-3, 1e-3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        u = u0[:7] + list(d2)
        base = np.array(derivatives(s, u0, M, G, *I)[9:])
        accel = np.array(derivatives(s, u, M, G, *I, d2_torque=False)[9:]) - base
        torque = np.array(derivatives(s, u, M, G, *I, d2_torque=True)[9:]) - base
        np.testing.assert_allclose(accel, d2, atol=1e-12)
        np.testing.assert_allclose(J_of(th, I) @ torque, d2, atol=1e-9)
    # the same through the block: from rest, Θ̇ after a tiny step ≈ dt·d2 or dt·J⁻¹·d2
    dt = 1e-6
    u = [M * G, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, *d2]
    accel_rate = np.array(step(Quadrotor(d2_mode=0), 0.0, u, dt)[9:12]) / dt
    torque_rate = np.array(step(Quadrotor(d2_mode=1), 0.0, u, dt)[9:12]) / dt
    J0 = J_of([0.2, 0.2, 0.5], I)
    np.testing.assert_allclose(accel_rate, d2, rtol=1e-4)
    np.testing.assert_allclose(torque_rate, np.linalg.solve(J0, d2), rtol=1e-4)
    assert np.abs(torque_rate).min() > 20.0 * np.abs(accel_rate).max()  # ~1/I: 75-175 rad/s²


def test_state_round_trip_is_bit_exact():
    q = Quadrotor()
    u = [1.1 * M * G, 1e-3, -1e-3, 5e-4, 0.1, 0.05, -0.02, 0.3, 0.4, 0.5]
    for _ in range(50):
        step(q, 0.0, u, 1e-3)
    saved = json.loads(json.dumps(q.get_state()))
    first = step(q, 0.0, u, 1e-3)
    step(q, 0.0, u, 1e-3)
    q.set_state(saved)
    assert step(q, 0.0, u, 1e-3) == first
    other = Quadrotor(z0=-4.0)
    other.set_state(saved)
    assert step(other, 0.0, u, 1e-3) == first


def test_reset_restores_initial_state():
    q = Quadrotor()
    start = q.get_state()
    step(q, 0.0, [0.0] * 10, 0.1)
    assert q.get_state() != start
    q.reset()
    assert q.get_state() == start


def test_jacobian_helper_sanity():
    """The finite-difference helper used across these tests is itself correct."""
    A = np.array([[1.0, 2.0], [3.0, -4.0]])
    np.testing.assert_allclose(jacobian_fd(lambda x: A @ x, [0.3, 0.7], 1e-6), A, atol=1e-9)
