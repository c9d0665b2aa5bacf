"""APF&PC position controller (controllers/apfpc.py): potential field, passivity, thrust split."""

from __future__ import annotations

import math

import numpy as np
import pytest
from model_helpers import central_difference, jacobian_fd
from scipy.integrate import solve_ivp

from quadtrack.contract import DivergenceError, InputError, step
from quadtrack.controllers import APFPC
from quadtrack.controllers.apfpc import (
    APFPC_POSITION_CONTROLLER,
    apf_b,
    apf_curvature,
    apf_gradient,
    apf_potential,
    field_hessian,
    position_law,
    storage_function,
    thrust_and_attitude,
    velocity_field,
)
from quadtrack.plant import Target
from quadtrack.plant.quadrotor import rotation_matrix

P = APFPC_POSITION_CONTROLLER.defaults()
B = apf_b(P["k"], P["c"], P["rho_d"], P["rho_min"])
FIELD = (P["a"], P["k"], B, P["c"], P["rho_min"], P["rho_max"])  # a, k, b, c, ρmin, ρmax
LAW = (P["m"], *FIELD, P["alpha"], P["beta"])
RHO_D, RHO_MIN, RHO_MAX = P["rho_d"], P["rho_min"], P["rho_max"]


def unit_vectors(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        v = rng.normal(size=3)
        yield v / np.linalg.norm(v)


# -- the potential field -------------------------------------------------------------------------
def test_b_is_16_83_with_defaults():
    assert B == pytest.approx(16.83, abs=0.01)
    assert APFPC().b == B
    (_, calc), = APFPC_POSITION_CONTROLLER.calculated
    assert calc(P) == B


def test_gradient_vanishes_at_rho_d_only():
    assert abs(apf_gradient(RHO_D, *FIELD)) < 1e-12
    for rho_d in (1.5, 2.0, 3.5):  # b is always chosen to put the equilibrium at ρd
        b = apf_b(P["k"], P["c"], rho_d, RHO_MIN)
        assert abs(apf_gradient(rho_d, P["a"], P["k"], b, P["c"], RHO_MIN, RHO_MAX)) < 1e-12
    rhos = np.linspace(0.1, 8.0, 400)
    g = np.array([apf_gradient(r, *FIELD) for r in rhos])
    assert np.all(g[rhos < RHO_D - 1e-9] < 0) and np.all(g[rhos > RHO_D + 1e-9] > 0)
    assert np.all(np.diff(g) >= 0)  # monotone: one equilibrium
    assert apf_curvature(RHO_D, *FIELD) > 0  # a minimum of J


def test_field_speeds_saturate_outside_action_area():
    """Far-field pull a·k = 10 m/s for ρ ≥ ρmax; push a(b − k) = 6.83 m/s for ρ ≤ ρmin."""
    a, k = P["a"], P["k"]
    for rho in (RHO_MAX, 6.0, 50.0):
        assert apf_gradient(rho, *FIELD) == pytest.approx(a * (k - B * math.exp(
            -(RHO_MAX - RHO_MIN) / P["c"])))
    assert apf_gradient(50.0, *FIELD) == pytest.approx(10.0 * a * (1 - math.exp(
        -(RHO_MAX - RHO_D) / P["c"])), rel=1e-12)
    for rho in (RHO_MIN, 0.5, 0.01):
        assert -apf_gradient(rho, *FIELD) == pytest.approx(6.83, abs=0.005)
    assert apf_curvature(0.5, *FIELD) == 0.0 and apf_curvature(6.0, *FIELD) == 0.0


@pytest.mark.parametrize("rho", [0.4, 0.97, 1.2, 1.9, 2.0, 2.3, 3.1, 4.9, 5.5, 9.0])
def test_potential_derivative_is_gradient(rho):
    d = central_difference(lambda r: apf_potential(r, *FIELD), rho, 1e-6)
    assert d == pytest.approx(apf_gradient(rho, *FIELD), abs=1e-7)
    if RHO_MIN < rho < RHO_MAX:
        d2 = central_difference(lambda r: apf_gradient(r, *FIELD), rho, 1e-6)
        assert d2 == pytest.approx(apf_curvature(rho, *FIELD), rel=1e-6)


def test_potential_has_its_minimum_at_rho_d():
    """V1 = J(ρ) − J(ρd) ≥ 0 with equality at ρd only (eq. 22)."""
    j_d = apf_potential(RHO_D, *FIELD)
    for rho in np.linspace(0.05, 10.0, 500):
        if abs(rho - RHO_D) > 1e-3:
            assert apf_potential(rho, *FIELD) > j_d


def test_field_pushes_out_below_and_pulls_in_above_rho_d():
    for n in unit_vectors(30, seed=1):
        for rho in (0.3, RHO_MIN, 1.2, 1.8, 1.99):
            vf = np.array(velocity_field(rho * n, *FIELD))
            assert vf @ n > 0.0
            np.testing.assert_allclose(np.cross(vf, n), 0.0, atol=1e-12)  # radial
        for rho in (2.01, 2.5, 4.0, RHO_MAX, 7.0):
            vf = np.array(velocity_field(rho * n, *FIELD))
            assert vf @ n < 0.0
            np.testing.assert_allclose(np.cross(vf, n), 0.0, atol=1e-12)
        np.testing.assert_allclose(velocity_field(RHO_D * n, *FIELD), 0.0, atol=1e-12)


def test_hessian_is_minus_jacobian_of_velocity_field():
    """−H = ∂V_f/∂P_r (so V̇_f = −H·V_r) for ρ inside (ρmin, ρmax), and H symmetric."""
    for n in unit_vectors(10, seed=2):
        for rho in (1.0, 1.5, 2.0, 2.7, 4.5):
            pr = rho * n
            H = np.array(field_hessian(pr, *FIELD))
            Jf = jacobian_fd(lambda p: velocity_field(p, *FIELD), pr, 1e-6)
            np.testing.assert_allclose(-H, Jf, atol=1e-7)
            np.testing.assert_allclose(H, H.T, atol=0)
            # eigen-structure: J'' along n, J'/ρ across
            np.testing.assert_allclose(H @ n, apf_curvature(rho, *FIELD) * n, atol=1e-12)


# -- the control law -----------------------------------------------------------------------------
def _inputs(p, v, target):
    return [*p, *v, *target]


def test_position_law_matches_written_out_form():
    """U_P = a_d − H·V_r − (α+β)·e_v − J'(ρ)·n − d̂1/m, with e_v = V_r − V_f (eqs. 16, 18, 26)."""
    rng = np.random.default_rng(3)
    m, alpha, beta = P["m"], P["alpha"], P["beta"]
    for _ in range(50):
        target = rng.normal(size=9)
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        rho = rng.uniform(1.0, 4.8)
        p = target[:3] + rho * n
        v = rng.normal(size=3)
        d_hat = rng.normal(scale=0.2, size=3)
        out = position_law(_inputs(p, v, target), d_hat, *LAW)
        pr, vr = p - target[:3], v - target[3:6]
        H = np.array(field_hessian(pr, *FIELD))
        ev = vr - np.array(velocity_field(pr, *FIELD))
        up = (target[6:9] - H @ vr - (alpha + beta) * ev - apf_gradient(rho, *FIELD) * n
              - d_hat / m)
        np.testing.assert_allclose(out[:3], up, atol=1e-12)
        np.testing.assert_allclose(out[3:6], ev, atol=1e-12)
        assert out[6] == pytest.approx(rho, rel=1e-14)


def test_position_law_rejects_rho_zero():
    with pytest.raises(DivergenceError, match="rho"):
        position_law([1, 2, 3, 0, 0, 0, 1, 2, 3, 0, 0, 0, 0, 0, 0], (0, 0, 0), *LAW)


@pytest.mark.parametrize("psi_d", [0.0, math.pi / 3, -2.0, 3.0])
def test_thrust_and_attitude_realise_virtual_control(psi_d):
    """(U1/m)·R(φd, θd, ψd)·e3 − g·e3 = U_P (eqs. 31-34)."""
    rng = np.random.default_rng(4)
    m, g = P["m"], P["g"]
    for _ in range(50):
        up = rng.normal(scale=3.0, size=3)
        U1, phi_d, theta_d = thrust_and_attitude(*up, m, g, psi_d)
        assert U1 > 0 and abs(phi_d) < math.pi / 2 and abs(theta_d) < math.pi / 2
        R = np.array(rotation_matrix(phi_d, theta_d, psi_d))
        np.testing.assert_allclose(U1 / m * R[:, 2] - [0, 0, g], up, atol=1e-10)
    assert thrust_and_attitude(0.0, 0.0, 0.0, m, g, psi_d) == (pytest.approx(m * g), 0.0, 0.0)


def test_block_outputs_and_adaptation():
    c = APFPC()
    tg = Target().outputs(0.0)
    u = [0.0, 0.0, 1.5, 0.0, 0.0, 0.0, *tg]
    U1, phi_d, theta_d, psi_d, rho = c.outputs(0.0, u)
    assert rho == pytest.approx(1.5) and psi_d == pytest.approx(math.pi / 3)
    Ux, Uy, Uz, ex, ey, ez, _ = position_law(u, (0, 0, 0), *LAW)
    assert (U1, phi_d, theta_d) == thrust_and_attitude(Ux, Uy, Uz, P["m"], P["g"], math.pi / 3)
    # below ρd (target straight below): the field pushes up, so U1 exceeds hover thrust
    assert U1 > P["m"] * P["g"]
    assert c.outputs(0.0, u) == [U1, phi_d, theta_d, psi_d, rho] and c.d_hat == [0, 0, 0]
    c.advance(0.0, u, 0.01)
    np.testing.assert_allclose(c.d_hat, [P["lam1"] * 0.01 * e for e in (ex, ey, ez)], rtol=1e-15)
    state = c.get_state()
    first = step(c, 0.01, u, 0.01)
    c.set_state(state)
    assert step(c, 0.01, u, 0.01) == first
    c.reset()
    assert c.d_hat == [0.0, 0.0, 0.0]
    with pytest.raises(InputError, match="target_vy"):
        c.outputs(0.0, [*u[:10], math.nan, *u[11:]])


# -- passivity (Theorem 1) ------------------------------------------------------------------------
def _ideal_loop(t, s, target, lam1, m):
    """State (P, V, d̂1). P̈ = U_P exactly (so P̈_r = U_P − a_d), d1 = 0, d̂̇1 = λ1·e_v."""
    p, v, d_hat = s[0:3], s[3:6], s[6:9]
    u = [*p, *v, *target.outputs(t)]
    Ux, Uy, Uz, ex, ey, ez, _ = position_law(u, d_hat, *LAW)
    return [*v, Ux, Uy, Uz, lam1 * ex, lam1 * ey, lam1 * ez]


def _storage(s, t, target):
    td = target.outputs(t)
    pr = s[0:3] - np.asarray(td[0:3])
    vr = s[3:6] - np.asarray(td[3:6])
    ev = vr - np.array(velocity_field(pr, *FIELD))
    return storage_function(pr, ev, -s[6:9], P["m"], P["lam1"], *FIELD[:4], RHO_D, RHO_MIN,
                            RHO_MAX)


@pytest.mark.parametrize(("preset", "p0", "v0", "d0"), [
    ({}, [0.0, 0.0, 1.5], [0.0, 0.0, 0.0], [0.3, -0.2, 0.1]),        # ground case, ρ < ρd
    ({}, [0.5, -0.5, 3.5], [1.0, 0.5, -2.0], [-0.4, 0.0, 0.5]),      # ρ > ρd, moving
    ({"x_rate": 0.0, "x_amp": 1.0, "x_freq": 1.0, "x_phase": math.pi / 2,
      "y_amp": 1.0, "y_freq": 1.0, "z_rate": 0.5},
     [0.0, 0.0, -1.0], [0.5, -1.0, 0.8], [0.2, 0.2, -0.3]),          # helix, ρ(0) = √2
    ({"x_rate": 0.0, "y_amp": 0.0}, [1.1, 0.0, 0.2], [-1.5, 0.3, 0.0], [0.0, 0.5, 0.0]),
    ({"x_rate": 0.0, "y_amp": 0.0}, [3.0, 2.0, -2.0], [0.0, -1.0, 1.0], [0.5, 0.5, 0.5]),
])
def test_storage_function_never_increases(preset, p0, v0, d0):
    target = Target(**preset)
    s0 = np.array([*p0, *v0, *d0], dtype=float)
    rho0 = np.linalg.norm(s0[:3] - target.outputs(0.0)[:3])
    assert RHO_MIN < rho0 < RHO_MAX and abs(rho0 - RHO_D) > 0.3
    T = 10.0
    sol = solve_ivp(_ideal_loop, (0.0, T), s0, args=(target, P["lam1"], P["m"]),
                    method="DOP853", rtol=1e-10, atol=1e-12, dense_output=True)
    assert sol.success
    ts = np.linspace(0.0, T, 2001)
    V = np.array([_storage(sol.sol(t), t, target) for t in ts])
    assert V.min() >= -1e-12  # storage is non-negative
    assert np.max(np.diff(V)) < 1e-9  # never increases
    assert V[-1] < 0.05 * V[0]  # and decreases overall
    # the distance converges to ρd (the regulation goal behind the storage function)
    final = sol.sol(T)
    rho_T = np.linalg.norm(final[:3] - target.outputs(T)[:3])
    assert rho_T == pytest.approx(RHO_D, abs=1e-2)


def test_storage_rate_is_minus_dissipation():
    """Eq. 30 with d1 = 0: V̇ = −‖∇J‖² − (α+β)‖e_v‖², checked by a finite difference in time."""
    target = Target()
    s0 = np.array([0.4, -0.3, 2.9, 0.5, -0.5, 1.0, 0.2, -0.1, 0.3])
    sol = solve_ivp(_ideal_loop, (0.0, 1.0), s0, args=(target, P["lam1"], P["m"]),
                    method="DOP853", rtol=1e-12, atol=1e-13, dense_output=True)
    for t in (0.2, 0.5, 0.8):
        h = 1e-4
        vdot = (_storage(sol.sol(t + h), t + h, target)
                - _storage(sol.sol(t - h), t - h, target)) / (2 * h)
        s = sol.sol(t)
        td = target.outputs(t)
        pr = s[:3] - td[:3]
        rho = np.linalg.norm(pr)
        ev = s[3:6] - td[3:6] - np.array(velocity_field(pr, *FIELD))
        diss = apf_gradient(rho, *FIELD) ** 2 + (P["alpha"] + P["beta"]) * ev @ ev
        assert diss > 0.1
        assert vdot == pytest.approx(-diss, rel=1e-5)
