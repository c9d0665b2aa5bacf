"""2-SMC baseline (controllers/smc2.py): manifolds, reaching laws, the two variants."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadtrack.contract import DivergenceError, InputError, step
from quadtrack.controllers import SMC2
from quadtrack.controllers.smc2 import _C1, _C2, _C3, _C4, stand_off_direction
from quadtrack.plant.quadrotor import derivatives

P = SMC2.block.defaults()
M, G, IXX, IYY, IZZ = P["m"], P["g"], P["Ixx"], P["Iyy"], P["Izz"]


def _inputs(state, target):
    return [*state, *target]


def _U(c, u):
    """U1..U4 of ``c.outputs(u)`` (the 2-SMC also outputs diagnostic attitude references)."""
    y = dict(zip(c.block.output_names, c.outputs(0.0, u), strict=True))
    return [y["U1"], y["U2"], y["U3"], y["U4"]]


@pytest.mark.parametrize("variant", [0, 1])
@pytest.mark.parametrize("psi_ref", [0.0, math.pi / 3, -2.0])
def test_equilibrium_gives_hover(variant, psi_ref):
    """At the stand-off point, level, at rest, heading ψd, target at rest: U = (m·g, 0, 0, 0)."""
    c = SMC2(variant=variant, psi_ref=psi_ref)
    target = [1.0, -2.0, 0.5, 0, 0, 0, 0, 0, 0]
    n = np.array([0.6, 0.0, 0.8])
    p = np.array(target[:3]) + P["rho_d"] * n
    y = dict(zip(c.block.output_names,
                 c.outputs(0.0, _inputs([*p, 0, 0, 0, 0.0, 0.0, psi_ref, 0, 0, 0], target)),
                 strict=True))
    np.testing.assert_allclose([y["U1"], y["U2"], y["U3"], y["U4"]], [M * G, 0.0, 0.0, 0.0],
                               atol=1e-12)
    assert (y["phi_d"], y["theta_d"], y["psi_d"]) == (0.0, 0.0, psi_ref)
    c.advance(0.0, _inputs([*p, 0, 0, 0, 0.0, 0.0, psi_ref, 0, 0, 0], target), 1e-3)
    np.testing.assert_allclose(c.n0, n, atol=1e-15)


def test_stand_off_direction_fixed_at_first_sample():
    c = SMC2()
    target = [0.0] * 9
    first = _inputs([0, 0, 1.5, 0, 0, 0, 0.2, 0.2, 0.5, 0, 0, 0], target)
    later = _inputs([3, 0, 0, 0, 0, 0, 0.2, 0.2, 0.5, 0, 0, 0], target)
    c.outputs(0.0, first)
    assert not c.started  # reading the outputs fixes nothing
    c.advance(0.0, first, 1e-3)
    assert c.n0 == [0.0, 0.0, 1.0]
    c.advance(1e-3, later, 1e-3)
    assert c.n0 == [0.0, 0.0, 1.0]
    state = c.get_state()
    c.reset()
    assert not c.started
    c.set_state(state)
    assert c.started and c.n0 == [0.0, 0.0, 1.0]
    assert step(c, 0.0, later, 1e-3) == c.outputs(0.0, later)  # nothing integrates


def test_rejects_rho_zero_and_nonfinite_inputs():
    c = SMC2()
    on_target = [1, 2, 3] + [0] * 9 + [1, 2, 3] + [0] * 6
    # before the start: hover, and the step says why it did not start (docs/model.md §5)
    assert c.outputs(0.0, on_target) == [M * G, 0.0, 0.0, 0.0, 0.0, 0.0, math.pi / 3]
    assert c.advance(0.0, on_target, 1e-3).startswith("rho=0 at the first sample")
    assert not c.started
    c.advance(1e-3, _inputs([0, 0, 1.5] + [0] * 9, [0.0] * 9), 1e-3)
    assert c.started and c.n0 == [0.0, 0.0, 1.0]
    with pytest.raises(DivergenceError, match="rho"):
        stand_off_direction(on_target)
    with pytest.raises(InputError, match="target_az"):
        SMC2().outputs(0.0, [0, 0, 1.5] + [0] * 9 + [0] * 8 + [math.nan])


@pytest.mark.parametrize("variant", [0, 1])
def test_altitude_manifold_obeys_reaching_law(variant):
    """On the nominal plant: ṡ_z = −ε1·sgn(s_z) − η1·s_z exactly, s_z = c_z·e_z + ė_z (B1)."""
    rng = np.random.default_rng(1)
    for _ in range(30):
        c = SMC2(variant=variant)
        target = list(rng.normal(size=9))
        state = [*rng.normal(size=3) * 2, *rng.normal(size=3),
                 *rng.uniform(-0.6, 0.6, 2), rng.uniform(-3, 3), *rng.normal(size=3)]
        state[2] += 3.0  # keep ρ away from zero
        U = _U(c, _inputs(state, target))
        acc = derivatives(state, [*U, 0, 0, 0, 0, 0, 0], M, G, IXX, IYY, IZZ)
        ez = state[2] - target[2] - P["rho_d"] * stand_off_direction(_inputs(state, target))[2]
        dez = state[5] - target[5]
        sz = P["cz"] * ez + dez
        sz_dot = P["cz"] * dez + acc[5] - target[8]
        assert sz_dot == pytest.approx(-P["eps1"] * np.sign(sz) - P["eta1"] * sz, abs=1e-9)


def test_yaw_manifold_obeys_reaching_law_when_level():
    """Level (φ = θ = 0) with φ̇ = 0, J is diagonal and C·Θ̇ has no ψ row: ṡ_ψ = −ε2 sgn − η2 s."""
    rng = np.random.default_rng(2)
    for _ in range(30):
        c = SMC2()
        psi, dpsi, dtheta = rng.uniform(-3, 3), rng.normal(), rng.normal()
        state = [0, 0, 1.5, 0, 0, 0, 0.0, 0.0, psi, 0.0, dtheta, dpsi]
        U = _U(c, _inputs(state, [0.0] * 9))
        acc = derivatives(state, [*U, 0, 0, 0, 0, 0, 0], M, G, IXX, IYY, IZZ)
        s = P["cpsi"] * (psi - P["psi_ref"]) + dpsi
        s_dot = P["cpsi"] * dpsi + acc[11]
        assert s_dot == pytest.approx(-P["eps2"] * np.sign(s) - P["eta2"] * s, abs=1e-9)


def test_underactuated_manifold_coefficients_are_hurwitz():
    """On s_x = 0 with ẍ ≈ k·θ: x⃛ + 5ẍ + 10ẋ + 5x = 0, poles −0.72 and −2.14 ± 1.53j."""
    poles = np.roots([_C3, _C4, _C1, _C2])
    assert np.all(poles.real < 0)
    np.testing.assert_allclose(sorted(poles, key=lambda z: (z.real, z.imag)),
                               [-2.14 - 1.53j, -2.14 + 1.53j, -0.72], atol=0.01)


def _rotate_z(v, a):
    c, s = math.cos(a), math.sin(a)
    return [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]


def _rotated_case(alpha):
    pos, vel = [0.4, -0.3, 1.6], [0.5, 0.2, -0.1]
    tp, tv, ta = [0.1, 0.2, 0.0], [1.0, 0.3, 0.0], [0.0, -0.4, 0.0]
    psi = 0.2 + alpha
    state = [*_rotate_z(pos, alpha), *_rotate_z(vel, alpha), 0.05, -0.08, psi, 0.1, 0.2, -0.1]
    target = [*_rotate_z(tp, alpha), *_rotate_z(tv, alpha), *_rotate_z(ta, alpha)]
    return state, target


def test_heading_frame_variant_is_yaw_invariant():
    """Rotating the whole situation about z (and ψd with it) leaves variant 1's U unchanged;
    the literal variant 0 changes with the heading (the cψ coupling that breaks it at π/3)."""
    alpha = 0.8
    base = _rotated_case(0.0)
    turned = _rotated_case(alpha)
    u1 = _U(SMC2(variant=1, psi_ref=0.3), _inputs(*base))
    u1r = _U(SMC2(variant=1, psi_ref=0.3 + alpha), _inputs(*turned))
    np.testing.assert_allclose(u1r, u1, rtol=1e-9, atol=1e-12)
    u0 = _U(SMC2(variant=0, psi_ref=0.3), _inputs(*base))
    u0r = _U(SMC2(variant=0, psi_ref=0.3 + alpha), _inputs(*turned))
    assert u0r[0] == pytest.approx(u0[0], rel=1e-12)  # altitude and yaw don't see the heading
    assert u0r[3] == pytest.approx(u0[3], rel=1e-12)
    assert abs(u0r[1] - u0[1]) + abs(u0r[2] - u0[2]) > 1e-3 * (abs(u0[1]) + abs(u0[2]))


def test_variants_agree_at_zero_heading_without_target_acceleration():
    """At ψ = 0 with a non-accelerating target the heading frame is the inertial frame and the
    feed-forward is zero, so both variants give the same law."""
    state = [0.4, -0.3, 1.6, 0.5, 0.2, -0.1, 0.05, -0.08, 0.0, 0.1, 0.2, -0.1]
    target = [0.1, 0.2, 0.0, 1.0, 0.3, 0.0, 0.0, 0.0, 0.0]
    u0 = SMC2(variant=0, psi_ref=0.0).outputs(0.0, _inputs(state, target))
    u1 = SMC2(variant=1, psi_ref=0.0).outputs(0.0, _inputs(state, target))
    np.testing.assert_allclose(u0, u1, rtol=1e-12, atol=1e-15)
