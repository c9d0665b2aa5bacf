"""APF&PC position controller (docs/model.md §3, paper eqs. 8-34).

Artificial potential field J(ρ) = J_a + J_r with equilibrium at ρ = ρd, its velocity field
V_f = −J'(ρ)·n, and a passivity-based virtual control with an adaptive estimate d̂1 of the
translational disturbance:

    e_v = V_r − V_f(P_r)                                            (16)
    U_P = a_d − H·V_r − (α+β)·e_v − J'(ρ)·n − d̂1/m,   d̂̇1 = λ1·e_v    (18), (26), (29)

then thrust U1 and roll/pitch references from U_P (eqs. 32-34). Optional limits (default off,
docs/model.md §3.10): the thrust vector within a cone of half-angle ``tilt_max``
about the vertical and at most ``U1_max``, with d̂1 frozen over a step whose demand was limited
(anti-windup).

Start-up: the law is undefined at ρ = 0 (the quadrotor "on" the target: n has no direction),
which is where a master that passes zeros to every input at initialization puts it (fmpy's SSP
master does). Until the first step whose inputs give a defined, finite law, the controller has
not started: its outputs are hover, U1 = m·g, φd = θd = 0, ψd = ψref (and ρ as computed,
saturated to the largest double), d̂1 is not adapted, and each such step returns a warning
(its reason and :data:`STARTUP_NOTE`) instead of failing. Once started, ρ = 0 is a domain
error again (DivergenceError: the FMU answers Discard), as before.

Inputs (15): ``x y z vx vy vz target_x … target_az``. Outputs (5): ``U1 phi_d theta_d psi_d rho``.
"""

from __future__ import annotations

import math
import sys

from ..contract.signals import POSITION_STATE, TARGET, take
from ..contract.variables import (
    Block,
    DivergenceError,
    Parameter,
    Relation,
    Signal,
    check_inputs,
)
from ..plant.quadrotor import HALF_PI, G
from .common import NOMINAL_MASS, NOT_FINITE, PSI_REF, RHO_D, distance

PARAMETERS = (
    NOMINAL_MASS,
    G,
    Parameter("a", 1.0, "1", "a, potential-field gain", min=0.0, min_open=True, tunable=True),
    Parameter("k", 10.0, "m/s", "k, attraction strength", min=0.0, min_open=True, tunable=True),
    Parameter("c", 2.0, "m", "c, repulsion decay length", min=0.0, min_open=True, tunable=True),
    RHO_D,
    Parameter("rho_min", 0.9589, "m", "ρmin, minimum safe distance (back-solved from b = 16.83)",
              min=0.0, tag="X"),
    Parameter("rho_max", 5.0, "m", "ρmax, maximum distance of the field's action area", tag="X"),
    Parameter("alpha", 0.8, "1/s", "α, passivity damping of the drive system", min=0.0,
              tunable=True),
    Parameter("beta", 2.0, "1/s", "β, passivity feedback gain", min=0.0, tunable=True),
    Parameter("lam1", 4.0, "kg/s", "λ1, adaptation gain of d̂1 (d̂̇1 = λ1·e_v)", min=0.0,
              tunable=True),
    PSI_REF,
    Parameter("tilt_max", 0.0, "rad", "largest tilt of the commanded thrust from the vertical "
              "(a cone on φd, θd); 0 = no limit", min=0.0, max=HALF_PI, max_open=True, tag="X"),
    Parameter("U1_max", 0.0, "N", "largest commanded thrust U1; 0 = no limit", min=0.0,
              tag="X"),
)


def apf_b(k: float, c: float, rho_d: float, rho_min: float) -> float:
    """Repulsion magnitude b (m/s) that puts the field's equilibrium at ρd (eq. 11)."""
    return k * math.exp((rho_d - rho_min) / c)


APFPC_POSITION_CONTROLLER = Block(
    name="APFPCPositionController",
    description="APF&PC position controller: potential field + passivity + adaptive d1 estimate",
    inputs=take(*POSITION_STATE, *TARGET),
    outputs=(*take("U1", "phi_d", "theta_d", "psi_d"),
             Signal("rho", "m", "ρ, distance from the quadrotor to the target (diagnostic)")),
    parameters=PARAMETERS,
    direct_feedthrough=True,
    relations=(Relation("rho_min", "<", "rho_d"), Relation("rho_d", "<", "rho_max")),
    calculated=((Signal("b", "m/s", "b, repulsion magnitude, k·exp((ρd − ρmin)/c) (eq. 11)"),
                 lambda p: apf_b(p["k"], p["c"], p["rho_d"], p["rho_min"])),),
)


# -- potential field (eqs. 9-12), ρ in m --------------------------------------------------------
def apf_gradient(rho, a, k, b, c, rho_min, rho_max):
    """J'(ρ) = a·(k − b·exp(−(ρs − ρmin)/c)), ρs = sat(ρ, ρmin, ρmax). m/s."""
    rs = rho_min if rho < rho_min else (rho_max if rho > rho_max else rho)
    return a * (k - b * math.exp(-(rs - rho_min) / c))


def apf_curvature(rho, a, k, b, c, rho_min, rho_max):
    """J''(ρ) = (a·b/c)·exp(−(ρ − ρmin)/c) inside (ρmin, ρmax), 0 outside. 1/s."""
    if rho <= rho_min or rho >= rho_max:
        return 0.0
    return a * b / c * math.exp(-(rho - rho_min) / c)


def apf_potential(rho, a, k, b, c, rho_min, rho_max):
    """J(ρ) = a·k·(ρ − ρmin) + a·b·c·exp(−(ρ − ρmin)/c) (eqs. 9-10), extended linearly
    outside [ρmin, ρmax] so that J' is the saturated gradient. m²/s."""
    rs = rho_min if rho < rho_min else (rho_max if rho > rho_max else rho)
    inside = a * k * (rs - rho_min) + a * b * c * math.exp(-(rs - rho_min) / c)
    return inside + apf_gradient(rho, a, k, b, c, rho_min, rho_max) * (rho - rs)


def velocity_field(pr, a, k, b, c, rho_min, rho_max):
    """V_f(P_r) = −J'(ρ)·n (eq. 12), m/s, for the relative position ``pr`` (3, m)."""
    rho = distance(pr[0], pr[1], pr[2])
    g = apf_gradient(rho, a, k, b, c, rho_min, rho_max) / rho
    return (-g * pr[0], -g * pr[1], -g * pr[2])


def field_hessian(pr, a, k, b, c, rho_min, rho_max):
    """H = ∇²J = J''·n·nᵀ + (J'/ρ)(I − n·nᵀ), 1/s; V̇_f = −H·V_r (eq. 12). Rows of a 3x3."""
    rho = distance(pr[0], pr[1], pr[2])
    n = (pr[0] / rho, pr[1] / rho, pr[2] / rho)
    d1 = apf_gradient(rho, a, k, b, c, rho_min, rho_max)
    d2 = apf_curvature(rho, a, k, b, c, rho_min, rho_max)
    t = d1 / rho
    return tuple(
        tuple((d2 - t) * n[i] * n[j] + (t if i == j else 0.0) for j in range(3)) for i in range(3)
    )


def position_law(u, d_hat, m, a, k, b, c, rho_min, rho_max, alpha, beta):
    """The APF&PC virtual control. ``u``: the 15 inputs; ``d_hat``: d̂1 (3, N).

    Returns ``(Ux, Uy, Uz, ev_x, ev_y, ev_z, rho)``: U_P (m/s²), e_v (m/s), ρ (m).
    Raises DivergenceError at ρ = 0, where the field direction is undefined.
    """
    x, y, z, vx, vy, vz, tx, ty, tz, tvx, tvy, tvz, tax, tay, taz = u
    px, py, pz = x - tx, y - ty, z - tz
    wx, wy, wz = vx - tvx, vy - tvy, vz - tvz
    rho = distance(px, py, pz)
    if not rho > 1e-9:
        raise DivergenceError(f"rho={rho!r}: the quadrotor is at the target, n is undefined")
    nx, ny, nz = px / rho, py / rho, pz / rho
    j1 = apf_gradient(rho, a, k, b, c, rho_min, rho_max)
    j2 = apf_curvature(rho, a, k, b, c, rho_min, rho_max)
    t = j1 / rho
    # H·V_r without forming H: (J'' − J'/ρ)·n·(n·V_r) + (J'/ρ)·V_r
    nv = (j2 - t) * (nx * wx + ny * wy + nz * wz)
    hx, hy, hz = nv * nx + t * wx, nv * ny + t * wy, nv * nz + t * wz
    # e_v = V_r − V_f = V_r + J'·n
    ex, ey, ez = wx + j1 * nx, wy + j1 * ny, wz + j1 * nz
    gain = alpha + beta
    return (
        tax - hx - gain * ex - j1 * nx - d_hat[0] / m,
        tay - hy - gain * ey - j1 * ny - d_hat[1] / m,
        taz - hz - gain * ez - j1 * nz - d_hat[2] / m,
        ex, ey, ez, rho,
    )


def thrust_and_attitude(Ux, Uy, Uz, m, g, psi_d):
    """U1 (N), φd, θd (rad) realising U_P = (U1/m)·R·e3 − g·e3 at yaw ψd (eqs. 32-34)."""
    return thrust_vector_attitude(Ux, Uy, Uz + g, m, psi_d)


def limit_demand(Ux, Uy, Uz, m, g, tan_tilt, U1_max):
    """The thrust vector (Ux, Uy, w = Uz + g) (m/s²) limited: with ``tan_tilt`` > 0 its vertical
    part at least 0 (rotors do not pull down) and its horizontal part scaled into the cone
    |(Ux, Uy)| ≤ w·tan_tilt; then with ``U1_max`` > 0 (N) the whole vector scaled to
    m·|·| ≤ U1_max, its direction kept. Returns ``(Ux, Uy, w, limited)``."""
    w = Uz + g
    limited = False
    if tan_tilt > 0.0:
        if w < 0.0:
            w, limited = 0.0, True
        h = math.sqrt(Ux * Ux + Uy * Uy)
        h_max = w * tan_tilt
        if h > h_max:
            s = h_max / h
            Ux, Uy, limited = Ux * s, Uy * s, True
    if U1_max > 0.0:
        U1 = m * math.sqrt(Ux * Ux + Uy * Uy + w * w)
        if U1 > U1_max:
            s = U1_max / U1
            Ux, Uy, w, limited = Ux * s, Uy * s, w * s, True
    return Ux, Uy, w, limited


def thrust_vector_attitude(Ux, Uy, w, m, psi_d):
    """:func:`thrust_and_attitude` of the thrust vector (Ux, Uy, w = Uz + g), m/s²."""
    U1 = m * math.sqrt(Ux * Ux + Uy * Uy + w * w)
    cp, sp = math.cos(psi_d), math.sin(psi_d)
    arg = m * (Ux * sp - Uy * cp) / U1 if U1 > 0.0 else 0.0
    phi_d = math.asin(1.0 if arg > 1.0 else (-1.0 if arg < -1.0 else arg))
    theta_d = math.atan2(Ux * cp + Uy * sp, w)
    return U1, phi_d, theta_d


def storage_function(pr, ev, d_tilde, m, lam1, a, k, b, c, rho_d, rho_min, rho_max):
    """V = J(ρ) − J(ρd) + ½|e_v|² + |d̃1|²/(2·m·λ1) (eqs. 21, 24, 28): never increases along
    the ideal closed position loop."""
    rho = math.sqrt(sum(q * q for q in pr))
    v1 = (apf_potential(rho, a, k, b, c, rho_min, rho_max)
          - apf_potential(rho_d, a, k, b, c, rho_min, rho_max))
    return v1 + 0.5 * sum(q * q for q in ev) + sum(q * q for q in d_tilde) / (2.0 * m * lam1)


#: The warning of a step before the start follows its reason (the native twin's too).
STARTUP_NOTE = "; the controller has not started: hover (U1 = m*g, phi_d = theta_d = 0), " \
               "d_hat not adapted"


class APFPC:
    """The APF&PC block (:class:`~quadtrack.contract.Model`). State: d̂1 (N) and whether it has
    started. ``outputs(t, u)`` is the feedthrough for the inputs ``u``; ``advance(t, u, h)``
    integrates d̂1 over the step (explicit Euler with the e_v of the held ``u``). Before the
    start, see the module docstring."""

    block = APFPC_POSITION_CONTROLLER

    def __init__(self, **params: float) -> None:
        p = self.block.resolve(params)
        self.params = p
        self.b = apf_b(p["k"], p["c"], p["rho_d"], p["rho_min"])
        self._law = (p["m"], p["a"], p["k"], self.b, p["c"], p["rho_min"], p["rho_max"],
                     p["alpha"], p["beta"])
        self._m, self._g, self._psi = p["m"], p["g"], p["psi_ref"]
        self._lam1 = p["lam1"]
        self._limits = (p["tilt_max"] > 0.0 or p["U1_max"] > 0.0)
        self._limit_args = (self._m, self._g, math.tan(p["tilt_max"]), p["U1_max"])
        self.reset()

    def reset(self) -> None:
        self.started = False
        self.d_hat = [0.0, 0.0, 0.0]
        self._memo = None  # see _law_at

    def _law_at(self, u):
        """``position_law`` of ``u`` and the current d̂1. A host reads the outputs and then
        advances with the same inputs, so the last result is kept (a cache of a pure
        function, keyed by everything it reads: not state)."""
        if type(u) is not list:  # e.g. a tuple or an array: as a list, to compare in C
            u = list(u)
        memo, d_hat = self._memo, self.d_hat
        if memo is not None and memo[0] == u and memo[1] == d_hat:
            return memo[2]
        check_inputs(self.block.input_names, u)
        law = position_law(u, d_hat, *self._law)
        self._memo = (list(u), list(d_hat), law)
        return law

    def _law_outputs(self, u) -> list[float]:
        Ux, Uy, Uz, _, _, _, rho = self._law_at(u)
        if self._limits:
            Ux, Uy, w, _ = limit_demand(Ux, Uy, Uz, *self._limit_args)
            U1, phi_d, theta_d = thrust_vector_attitude(Ux, Uy, w, self._m, self._psi)
        else:
            U1, phi_d, theta_d = thrust_and_attitude(Ux, Uy, Uz, self._m, self._g, self._psi)
        return [U1, phi_d, theta_d, self._psi, rho]

    def _startup(self, u) -> tuple[list[float], str | None]:
        """(outputs, None) where the law is defined and finite at ``u``, else (hover, the
        warning): the controller before its start."""
        try:
            y = self._law_outputs(u)
            if all(math.isfinite(v) for v in y):
                return y, None
            why = NOT_FINITE
        except DivergenceError as exc:
            why = str(exc)
        x, y_, z = u[0] - u[6], u[1] - u[7], u[2] - u[8]
        rho = distance(x, y_, z)
        hover = [self._m * self._g, 0.0, 0.0, self._psi,
                 rho if math.isfinite(rho) else sys.float_info.max]
        return hover, why + STARTUP_NOTE

    def outputs(self, t: float, u) -> list[float]:
        """``U1 phi_d theta_d psi_d rho`` for the 15 inputs ``u`` (``t`` is not used)."""
        if self.started:
            return self._law_outputs(u)
        return self._startup(u)[0]

    def advance(self, t: float, u, h: float) -> str | None:
        """d̂1 += λ1·e_v·h, e_v from the held inputs ``u`` and d̂1 at t, unless a limit acted on
        the demand at ``u`` (anti-windup: d̂1 held). Before the start, a step whose law is
        undefined changes nothing and returns the warning."""
        if not self.started:
            _, note = self._startup(u)
            if note is not None:
                return note
            self.started = True
        Ux, Uy, Uz, ex, ey, ez, _ = self._law_at(u)
        if self._limits and limit_demand(Ux, Uy, Uz, *self._limit_args)[3]:
            return None
        g = self._lam1 * h
        d = self.d_hat
        self.d_hat = [d[0] + g * ex, d[1] + g * ey, d[2] + g * ez]
        return None

    def get_state(self) -> list[float]:
        return [*self.d_hat, float(self.started)]

    def set_state(self, state) -> None:
        s = [float(v) for v in state]
        if len(s) != 4:
            raise ValueError(f"{self.block.name} state has 4 values (d̂1, started), not "
                             f"{len(s)}")
        self.d_hat, self.started = s[:3], bool(s[3])
