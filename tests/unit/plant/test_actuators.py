"""The plant's actuators (issue 31, docs/model.md §2.7, §2.9): ``actuation`` (ideal or rotors:
mixer, rotor limits, motor lag) and ``torque_frame`` (Euler or body torques), checked on their
physics: the defaults are the pre-issue plant bit for bit; a rotor never leaves [0, ω_max²];
the lag follows a step with its time constant; body torques equal Euler torques at hover and
give the body's angular acceleration τ/I from rest at a tilt."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

from quadtrack.contract import ParameterError, step
from quadtrack.orchestration.catalog.runs import run_scenario
from quadtrack.orchestration.catalog.scenarios import scenario
from quadtrack.plant import Quadrotor
from quadtrack.plant.quadrotor import (
    QUADROTOR_PLANT,
    derivatives,
    euler_torques,
    inverse_mixing,
    mixing,
    omega_sq_max,
)

M, G = 0.5, 9.8
I3 = (0.004, 0.004, 0.008)
ZERO_D = [0.0] * 6
APPLIED = slice(12, 16)
SAT = 16


def rotors_of(q: Quadrotor) -> list[float]:
    """The four ω² (rad²/s²) at the end of ``q``'s get_state()."""
    return q.get_state()[17:]


# -- the defaults are today's plant ---------------------------------------------------------------
#: sha256 of every recorded column (the new U*_applied and saturated left out) of a 1 s
#: in-process run, computed with main at c4ff168, before the actuators existed
BEFORE = {
    ("ground", "disturbed", "pcstsm"):
        "bca517ee6f30a91bc8d0cef5c6a34fada7e1da4878f2bb3751cb77934fb0fd92",
    ("aerial", "heavy", "smc2"):
        "49a5d81b61a2cda2abe0711efe2e7514dd603b305f9b7525c5edf2a0e611c586",
}


@pytest.mark.parametrize("case", sorted(BEFORE))
def test_defaults_reproduce_the_plant_before_the_actuators_bit_for_bit(case):
    df = run_scenario(scenario(*case, stop_time=1.0), route="inprocess").to_pandas()
    cols = sorted(c for c in df.columns if "applied" not in c and "saturated" not in c)
    a = np.ascontiguousarray(df[cols].to_numpy(dtype=float))
    assert a.shape[0] == 1001
    assert hashlib.sha256(a.tobytes()).hexdigest() == BEFORE[case]


def test_ideal_outputs_the_commands_it_applied():
    q = Quadrotor()
    assert q.outputs()[APPLIED] == [M * G, 0.0, 0.0, 0.0] and q.outputs()[SAT] == 0.0
    u = [-3.0, 5.0, -7.0, 9.0, *ZERO_D]  # nothing an ideal plant refuses, even U1 < 0
    y = step(q, 0.0, u, 1e-3)
    assert y[APPLIED] == u[:4] and y[SAT] == 0.0


def test_unsaturated_rotors_apply_the_commands_to_rounding():
    """Within the limits the mixer and its inverse give back U1..U4 (to rounding), and the
    rigid body moves as under ideal actuation."""
    u = [1.1 * M * G, 2e-3, -1e-3, 5e-4, *ZERO_D]
    ideal, rotors = Quadrotor(), Quadrotor(actuation=1)
    for k in range(200):
        a, b = step(ideal, k * 1e-3, u, 1e-3), step(rotors, k * 1e-3, u, 1e-3)
    assert b[SAT] == 0.0
    np.testing.assert_allclose(b[APPLIED], u[:4], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(b[:12], a[:12], rtol=1e-9, atol=1e-12)


# -- rotor limits ---------------------------------------------------------------------------------
@pytest.mark.parametrize("tau", [0.0, 0.015])
@pytest.mark.parametrize("ratio", [1.2, 2.0, 3.5])
def test_a_saturated_rotor_never_exceeds_its_limit_nor_goes_negative(tau, ratio):
    q = Quadrotor(actuation=1, tau_motor=tau, thrust_to_weight=ratio, phi0=0.0, theta0=0.0)
    p = q.params
    w_max = omega_sq_max(p)
    f_max = ratio * M * G / 4.0  # one rotor's largest lift, N
    assert math.isclose(p["b1"] * w_max, f_max, rel_tol=1e-15)
    rng = np.random.default_rng(31)
    seen = set()
    for k in range(400):
        # commands far outside what four rotors give, of both signs (a downward U1 included)
        u = [*rng.uniform([-2 * M * G, -1.0, -1.0, -0.3], [4 * M * G, 1.0, 1.0, 0.3]), *ZERO_D]
        q.set_state([0.0, 0.0, 1.5, *[0.0] * 9, *q.get_state()[12:]])  # keep it in its domain
        y = step(q, k * 1e-3, list(u), 1e-3)
        w = rotors_of(q)
        assert all(0.0 <= v <= w_max for v in w), w
        lifts = [p["b1"] * v for v in w]
        assert all(0.0 <= f <= f_max * (1 + 1e-15) for f in lifts)
        assert 0.0 <= y[12] <= 4 * f_max * (1 + 1e-15)  # U1 applied: never pushes down
        np.testing.assert_allclose(y[APPLIED], mixing(w, p["b1"], p["l"], p["c1"]), rtol=0,
                                   atol=0)
        commanded = inverse_mixing(u[:4], p["b1"], p["l"], p["c1"])
        assert y[SAT] == float(any(c < 0.0 or c > w_max for c in commanded))
        seen.add(y[SAT])
    assert seen == {0.0, 1.0} or ratio < 2.0  # both cases happen (at 1.2 every command clips)


def test_a_saturated_hover_command_clamps_each_rotor():
    q = Quadrotor(actuation=1, thrust_to_weight=1.5)
    y = step(q, 0.0, [10 * M * G, 0.0, 0.0, 0.0, *ZERO_D], 1e-3)
    assert y[SAT] == 1.0 and rotors_of(q) == [omega_sq_max(q.params)] * 4
    assert math.isclose(y[12], 1.5 * M * G, rel_tol=1e-15)
    y = step(q, 1e-3, [-1.0, 0.0, 0.0, 0.0, *ZERO_D], 1e-3)
    assert y[SAT] == 1.0 and rotors_of(q) == [0.0] * 4 and y[APPLIED] == [0.0] * 4


def test_omega_max_is_the_calculated_parameter():
    (sig, fn), = QUADROTOR_PLANT.calculated
    p = Quadrotor(actuation=1).params
    assert sig.name == "omega_max" and sig.unit == "rad/s"
    # OS4 geometry, the paper's 0.5 kg, thrust-to-weight 2: sqrt(2·0.5·9.8/(4·3.13e-5))
    assert fn(p) == math.sqrt(omega_sq_max(p)) and abs(fn(p) - 279.776) < 1e-3


# -- motor lag ------------------------------------------------------------------------------------
@pytest.mark.parametrize("tau", [0.02, 0.05])
def test_applied_thrust_follows_a_step_with_the_motor_time_constant(tau):
    """From hover, a thrust step to 1.5·m·g (inside the limits): U1_applied reaches 63.2 %
    (1 − e⁻¹) of the step at t = τ, 86.5 % at 2τ, and the climb rate is the integral of that
    thrust: vz(T) = ΔU/m·(T − τ(1 − e^(−T/τ))) (to the integrator's error)."""
    h = 1e-3
    q = Quadrotor(actuation=1, tau_motor=tau, phi0=0.0, theta0=0.0, psi0=0.0)
    u0 = q.outputs()[12]
    du = 0.5 * M * G
    u = [u0 + du, 0.0, 0.0, 0.0, *ZERO_D]
    n = int(round(3 * tau / h))
    trace = [step(q, k * h, u, h) for k in range(n)]
    for mult, share in ((1, 1 - math.exp(-1)), (2, 1 - math.exp(-2)), (3, 1 - math.exp(-3))):
        y = trace[int(round(mult * tau / h)) - 1]
        assert y[SAT] == 0.0
        assert abs((y[12] - u0) / du - share) < 1e-12, (mult, y[12])
    t_end = n * h
    vz = du / M * (t_end - tau * (1 - math.exp(-t_end / tau))) + (u0 - M * G) / M * t_end
    # RK4 with the exact lag at its stages is Simpson's rule on the thrust: its error bound
    # h⁴/2880·max|f⁗|·T, f⁗ = ΔU/(m·τ⁴)·e^(−t/τ)
    simpson = h**4 / 2880 * du / (M * tau**4) * t_end
    assert abs(trace[-1][5] - vz) < simpson
    assert trace[-1][6:12] == [0.0] * 6  # a pure thrust step does not tilt it


def test_no_lag_applies_the_step_at_once():
    q = Quadrotor(actuation=1)
    u0 = q.outputs()[12]
    y = step(q, 0.0, [u0 + 1.0, 0.0, 0.0, 0.0, *ZERO_D], 1e-3)
    assert abs(y[12] - (u0 + 1.0)) < 1e-13


def test_a_long_step_keeps_the_lagged_rotors_in_their_limits():
    """The lag is exact for held commands (no RK4 overshoot at h ≫ τ)."""
    q = Quadrotor(actuation=1, tau_motor=1e-3, phi0=0.0, theta0=0.0)
    w_max = omega_sq_max(q.params)
    for k in range(20):
        step(q, k * 0.02, [(-1.0) ** k * 3 * M * G, 0.0, 0.0, 0.0, *ZERO_D], 0.02)
        assert all(0.0 <= v <= w_max for v in rotors_of(q))


# -- body torques ---------------------------------------------------------------------------------
def _W(phi, theta):
    """Θ̇ → body rates, ZYX (the W of J = WᵀIW)."""
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    return np.array([[1.0, 0.0, -st], [0.0, cf, sf * ct], [0.0, -sf, cf * ct]])


def test_body_equals_euler_at_hover_to_rounding():
    rng = np.random.default_rng(8)
    for _ in range(50):
        s = [*rng.normal(size=6), 0.0, 0.0, *rng.uniform(-3, 3, 1), *rng.normal(size=3)]
        u = [*rng.uniform(0, 10, 1), *rng.normal(0, 0.1, 3), *rng.normal(0, 0.1, 6)]
        assert derivatives(s, u, M, G, *I3, body=True) == derivatives(s, u, M, G, *I3)


def test_body_torques_give_the_body_acceleration_from_rest_at_a_tilt():
    """At rest (Θ̇ = 0) Euler's equations give ω̇_body = I⁻¹τ_body; with Θ̇ = 0, ω̇_body = W·Θ̈.
    The Euler-coordinate reading of the same numbers is off by J⁻¹(Wᵀτ − τ)."""
    I = np.diag(I3)
    rng = np.random.default_rng(9)
    for _ in range(30):
        phi, theta, psi = rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2), rng.uniform(-3, 3)
        tau = rng.normal(0, 0.01, 3)
        s = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, phi, theta, psi, 0.0, 0.0, 0.0]
        u = [M * G, *tau, *ZERO_D]
        W = _W(phi, theta)
        acc_body = np.array(derivatives(s, u, M, G, *I3, body=True)[9:])
        np.testing.assert_allclose(W @ acc_body, np.linalg.solve(I, tau), rtol=1e-9,
                                   atol=1e-12)
        acc_euler = np.array(derivatives(s, u, M, G, *I3)[9:])
        J = W.T @ I @ W
        np.testing.assert_allclose(acc_body - acc_euler, np.linalg.solve(J, W.T @ tau - tau),
                                   rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(euler_torques(phi, theta, tau), W.T @ tau, rtol=1e-14,
                                   atol=1e-17)


def test_body_differs_by_the_expected_amount_at_a_known_tilt():
    """A pure body yaw torque at φ = 0.3 rad: Wᵀτ = (0, −sin φ, cos φ·cos θ)·τz; the Euler
    reading has no pitch component at all."""
    tz = 0.01
    t = euler_torques(0.3, 0.2, (0.0, 0.0, tz))
    assert t[0] == 0.0
    assert math.isclose(t[1], -math.sin(0.3) * tz, rel_tol=1e-15)
    assert math.isclose(t[2], math.cos(0.3) * math.cos(0.2) * tz, rel_tol=1e-15)
    q_body, q_euler = Quadrotor(torque_frame=1, phi0=0.3), Quadrotor(phi0=0.3)
    u = [M * G, 0.0, 0.0, tz, *ZERO_D]
    yb, ye = step(q_body, 0.0, u, 1e-3), step(q_euler, 0.0, u, 1e-3)
    assert abs(yb[10] - ye[10]) > 1e-5  # a pitch rate only with body torques (≈ −h·sin φ·τz/J22)


# -- the parameters' ranges -----------------------------------------------------------------------
@pytest.mark.parametrize("name,bad", [("actuation", 2), ("actuation", -1), ("actuation", 0.5),
                                      ("torque_frame", 2), ("tau_motor", -0.01),
                                      ("thrust_to_weight", 0.0), ("thrust_to_weight", -1.0),
                                      ("tau_motor", math.inf), ("thrust_to_weight", math.nan)])
def test_out_of_range_actuator_parameters_are_refused(name, bad):
    with pytest.raises(ParameterError, match=name):
        Quadrotor(**{name: bad})


def test_state_round_trip_with_the_rotors():
    q = Quadrotor(actuation=1, tau_motor=0.03)
    for k in range(30):
        step(q, k * 1e-3, [2 * M * G * (k % 2), 0.05, -0.05, 0.01, *ZERO_D], 1e-3)
    snap = q.get_state()
    assert len(snap) == 21
    r = Quadrotor(actuation=1, tau_motor=0.03)
    r.set_state(snap)
    u = [M * G, 0.0, 0.0, 0.0, *ZERO_D]
    assert step(q, 0.03, u, 1e-3) == step(r, 0.03, u, 1e-3)
    with pytest.raises(ValueError, match="21 values"):
        r.set_state(snap[:15])
