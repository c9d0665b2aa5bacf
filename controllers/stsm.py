"""STSM attitude controller (docs/model.md §4, paper eqs. 35-47).

A 2nd-order command filter turns the raw references Θd into (Θd, Θ̇d, Θ̈d); then

    e1 = Θ − Θd,  e2 = Θ̇ − Θ̇d,  s = λ·e1 + e2                               (39)-(41)
    ṡ = −k1·|s|^½·sgn(s) + v − k3·sgn(s) − k4·s,   v̇ = −k2·sgn(s)             (42)
    τ = C0·Θ̇ + J0·[Θ̈d − λ·e2 − k1·|s|^½·sgn(s) + v − k3·sgn(s) − k4·s]      (43)

with the nominal J0, C0 of the plant model. Inputs (9): ``phi theta psi phi_dot theta_dot
psi_dot phi_d theta_d psi_d``. Outputs (3): ``U2 U3 U4`` (N·m).
"""

from __future__ import annotations

import dataclasses
import math

from ..contract.signals import ATTITUDE_REFERENCE, ATTITUDE_STATE, take
from ..contract.variables import Block, Parameter, check_inputs
from ..plant.quadrotor import IXX, IYY, IZZ, lagrange_terms
from .common import sgn


def _nominal(p: Parameter) -> Parameter:
    return dataclasses.replace(p, description=p.description + " (nominal, J0/C0)")


PARAMETERS = (
    _nominal(IXX), _nominal(IYY), _nominal(IZZ),
    Parameter("lam", 10.0, "1/s", "λ, sliding-surface slope", min=0.0, min_open=True, tunable=True),
    Parameter("k1", 0.5, "1", "k1, power (super-twisting) reaching gain", min=0.0, tunable=True),
    Parameter("k2", 1.0, "rad/s3", "k2, integral twisting gain", min=0.0, tunable=True),
    Parameter("k3", 3.0, "rad/s2", "k3, constant-rate reaching gain (robustness)", min=0.0,
              tunable=True),
    Parameter("k4", 2.0, "1/s", "k4, proportional reaching gain", min=0.0, tunable=True),
    Parameter("filter_wn", 40.0, "rad/s", "ωn, natural frequency of the Θd command filter",
              min=0.0, min_open=True, tag="X", tunable=True),
    Parameter("filter_zeta", 1.0, "1", "ζ, damping ratio of the Θd command filter",
              min=0.0, min_open=True, tag="X", tunable=True),
)

STSM_ATTITUDE_CONTROLLER = Block(
    name="STSMAttitudeController",
    description="STSM attitude controller with the improved reaching law and a command filter",
    inputs=take(*ATTITUDE_STATE, *ATTITUDE_REFERENCE),
    outputs=take("U2", "U3", "U4"),
    parameters=PARAMETERS,
    direct_feedthrough=True,
)


def filter_coefficients(wn: float, zeta: float, dt: float):
    """One RK4 step of f̈ = ωn²(r − f) − 2ζωn·ḟ with r held, as x⁺ = Φ·x + Γ·r.

    Returns ``(p11, p12, p21, p22, g1, g2)``. The system is linear, so RK4 applied to the
    unit vectors gives exactly the map RK4 applies to any state.
    """
    w2, d = wn * wn, 2.0 * zeta * wn

    def f(x, xd, r):
        return xd, w2 * (r - x) - d * xd

    def rk4(x, xd, r):
        a1, b1 = f(x, xd, r)
        a2, b2 = f(x + 0.5 * dt * a1, xd + 0.5 * dt * b1, r)
        a3, b3 = f(x + 0.5 * dt * a2, xd + 0.5 * dt * b2, r)
        a4, b4 = f(x + dt * a3, xd + dt * b3, r)
        return (x + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4), xd + dt / 6 * (b1 + 2 * b2 + 2 * b3 + b4))

    (p11, p21), (p12, p22), (g1, g2) = rk4(1.0, 0.0, 0.0), rk4(0.0, 1.0, 0.0), rk4(0.0, 0.0, 1.0)
    return p11, p12, p21, p22, g1, g2


def reaching_term(s: float, v: float, k1: float, k3: float, k4: float) -> float:
    """The right side of eq. 42 without d̄: −k1|s|^½sgn(s) + v − k3·sgn(s) − k4·s."""
    sg = sgn(s)
    return -k1 * math.sqrt(abs(s)) * sg + v - k3 * sg - k4 * s


class STSM:
    """The STSM block (:class:`~quadtrack.contract.Model`). State: command-filter (Θd, Θ̇d) and the
    super-twisting integral v, all 3-vectors.

    The filter starts at the first reference it is advanced with (Θd(0) = raw Θd(0),
    Θ̇d(0) = 0); before that, :meth:`outputs` computes as if it had started at ``u``'s reference.
    """

    block = STSM_ATTITUDE_CONTROLLER

    def __init__(self, **params: float) -> None:
        p = self.block.resolve(params)
        self.params = p
        self._I = (p["Ixx"], p["Iyy"], p["Izz"])
        self._g = (p["lam"], p["k1"], p["k2"], p["k3"], p["k4"])
        self._wn, self._zeta = p["filter_wn"], p["filter_zeta"]
        self._w2 = self._wn * self._wn
        self._d = 2.0 * self._zeta * self._wn
        self._coef_dt = None
        self._coef = None
        self.reset()

    def reset(self) -> None:
        self.started = False
        self.ref = [0.0, 0.0, 0.0]       # filtered Θd (rad)
        self.ref_dot = [0.0, 0.0, 0.0]   # Θ̇d (rad/s)
        self.v = [0.0, 0.0, 0.0]         # super-twisting integral (rad/s²)

    def _filter(self, u):
        """(Θd, Θ̇d) of the filter, or where it starts for ``u`` if it has not started."""
        if self.started:
            return self.ref, self.ref_dot
        return [u[6], u[7], u[8]], [0.0, 0.0, 0.0]

    def outputs(self, t: float, u) -> list[float]:
        """``U2 U3 U4`` (N·m) for the 9 inputs ``u`` (``t`` is not used)."""
        check_inputs(self.block.input_names, u)
        phi, theta, psi, dp, dt_, dy, rp, rt, ry = u
        lam, k1, _, k3, k4 = self._g
        w2, d = self._w2, self._d
        (f1, f2, f3), (g1, g2, g3) = self._filter(u)
        v1, v2, v3 = self.v
        # per axis (unrolled for speed): Θ̈d from the filter, e2, s and the bracket of eq. 43
        e2a, e2b, e2c = dp - g1, dt_ - g2, dy - g3
        sa = lam * (phi - f1) + e2a
        sb = lam * (theta - f2) + e2b
        sc = lam * (psi - f3) + e2c
        wa = w2 * (rp - f1) - d * g1 - lam * e2a + reaching_term(sa, v1, k1, k3, k4)
        wb = w2 * (rt - f2) - d * g2 - lam * e2b + reaching_term(sb, v2, k1, k3, k4)
        wc = w2 * (ry - f3) - d * g3 - lam * e2c + reaching_term(sc, v3, k1, k3, k4)
        Ixx, Iyy, Izz = self._I
        j13, j22, j23, j33, h1, h2, h3 = lagrange_terms(phi, theta, dp, dt_, dy, Ixx, Iyy, Izz)
        return [h1 + Ixx * wa + j13 * wc, h2 + j22 * wb + j23 * wc,
                h3 + j13 * wa + j23 * wb + j33 * wc]

    def sliding_variable(self, u) -> tuple[float, float, float]:
        """s = λ·e1 + e2 (rad/s) for the 9 inputs ``u`` and the current filter state."""
        lam = self._g[0]
        (f1, f2, f3), (g1, g2, g3) = self._filter(u)
        return (lam * (u[0] - f1) + (u[3] - g1), lam * (u[1] - f2) + (u[4] - g2),
                lam * (u[2] - f3) + (u[5] - g3))

    def advance(self, t: float, u, h: float) -> None:
        """v += −k2·sgn(s)·h (Euler, s of the held ``u``) and one RK4 step of the command
        filter towards ``u``'s raw reference."""
        check_inputs(self.block.input_names, u)
        if not self.started:
            self.ref, self.ref_dot = self._filter(u)
            self.started = True
        if self._coef_dt != h:
            self._coef = filter_coefficients(self._wn, self._zeta, h)
            self._coef_dt = h
        p11, p12, p21, p22, g1, g2 = self._coef
        lam, _, k2, _, _ = self._g
        k2dt = k2 * h
        (f1, f2, f3), (d1, d2, d3), (r1, r2, r3) = self.ref, self.ref_dot, u[6:9]
        # s as in sliding_variable (inlined: this runs every step)
        sa = lam * (u[0] - f1) + (u[3] - d1)
        sb = lam * (u[1] - f2) + (u[4] - d2)
        sc = lam * (u[2] - f3) + (u[5] - d3)
        v1, v2, v3 = self.v
        self.ref = [p11 * f1 + p12 * d1 + g1 * r1, p11 * f2 + p12 * d2 + g1 * r2,
                    p11 * f3 + p12 * d3 + g1 * r3]
        self.ref_dot = [p21 * f1 + p22 * d1 + g2 * r1, p21 * f2 + p22 * d2 + g2 * r2,
                        p21 * f3 + p22 * d3 + g2 * r3]
        self.v = [v1 - k2dt * sgn(sa), v2 - k2dt * sgn(sb), v3 - k2dt * sgn(sc)]

    def get_state(self) -> list[float]:
        return [float(self.started), *self.ref, *self.ref_dot, *self.v]

    def set_state(self, state) -> None:
        s = [float(x) for x in state]
        if len(s) != 10:
            raise ValueError(f"{self.block.name} state has 10 values (started, Θd, Θ̇d, v), "
                             f"not {len(s)}")
        self.started = bool(s[0])
        self.ref, self.ref_dot, self.v = s[1:4], s[4:7], s[7:10]
