"""2-SMC baseline (docs/model.md §5; after Zheng, Xiong & Luo, ISA Trans. 53(4), 2014).

Four sliding manifolds, each with the reaching law ṡ = −ε·sgn(s) − η·s:
z (U1), ψ (U4), x–θ (U3) and y–φ (U2). The reference is a fixed stand-off point
P_ref = P_d + ρd·n0, n0 = P_r(0)/|P_r(0)|, taken at the first sample.

``variant=0`` is the literal law (the x–θ and y–φ manifolds in inertial axes, cψ in the
coefficients); it ignores the x↔φ / y↔θ coupling through sin ψ and diverges at ψd = π/3.
``variant=1`` (default) rotates the horizontal errors into the heading frame, drops cψ from the
coefficients and adds attitude feed-forward for the reference acceleration.

Start-up: n0 is undefined at ρ = 0 (the quadrotor "on" the target), which is where a master
that passes zeros to every input at initialization puts it (fmpy's SSP master does), and the
law is undefined where the thrust cannot act vertically or its gain vanishes. Until the first
step whose inputs give a defined, finite law, the controller has not started: its outputs are
hover, U1 = m·g, U2 = U3 = U4 = 0, φd = θd = 0, ψd = ψref, n0 is not fixed, and each such step
returns a warning (its reason and :data:`STARTUP_NOTE`) instead of failing. Once started, those
points are domain errors again (DivergenceError: the FMU answers Discard), as before.

Inputs (21): the 12 states and ``target_x … target_az``. Outputs (7): ``U1 U2 U3 U4`` and the
diagnostic attitude references ``phi_d theta_d psi_d``.
"""

from __future__ import annotations

import dataclasses
import math

from ..contract.signals import STATE, TARGET, THRUST_TORQUES, take
from ..contract.variables import Block, DivergenceError, Parameter, check_inputs
from ..plant.quadrotor import IXX, IYY, IZZ, G
from .common import NOMINAL_MASS, NOT_FINITE, PSI_REF, RHO_D, distance, sgn


def _gain(name, default, unit, text):
    return Parameter(name, default, unit, text, min=0.0, tunable=True)


PARAMETERS = (
    NOMINAL_MASS,
    G,
    *(dataclasses.replace(p, description=p.description + " (nominal)") for p in (IXX, IYY, IZZ)),
    _gain("cz", 1.0, "1/s", "c_z, slope of the altitude manifold"),
    _gain("cpsi", 1.0, "1/s", "c_ψ, slope of the yaw manifold"),
    _gain("eps1", 1.0, "m/s2", "ε1, switching gain, altitude manifold"),
    _gain("eps2", 1.0, "rad/s2", "ε2, switching gain, yaw manifold"),
    _gain("eps3", 0.5, "1", "ε3, switching gain, x–θ manifold"),
    _gain("eps4", 0.5, "1", "ε4, switching gain, y–φ manifold"),
    _gain("eta1", 1.0, "1/s", "η1, proportional reaching gain, altitude manifold"),
    _gain("eta2", 1.0, "1/s", "η2, proportional reaching gain, yaw manifold"),
    _gain("eta3", 4.0, "1/s", "η3, proportional reaching gain, x–θ manifold"),
    _gain("eta4", 4.0, "1/s", "η4, proportional reaching gain, y–φ manifold"),
    RHO_D,
    PSI_REF,
    Parameter("variant", 1, "", "0 = literal law, 1 = heading frame + feed-forward (default)",
              kind="Integer", tag="X", choices={0: "literal", 1: "heading frame + feed-forward"}),
)

SMC2_CONTROLLER = Block(
    name="SMC2Controller",
    description="Second-order sliding mode baseline (2-SMC), replaces both APF&PC and STSM",
    inputs=take(*STATE, *TARGET),
    # φd θd ψd are diagnostics: the attitude the x–θ / y–φ manifolds settle to (feed-forward
    # angles of variant 1, zero roll/pitch for variant 0), for the attitude metrics.
    outputs=take(*THRUST_TORQUES, "phi_d", "theta_d", "psi_d"),
    parameters=PARAMETERS,
    direct_feedthrough=True,
)

# Manifold coefficients of the paper (c1..c8 = 10, 5, 1, 5 and −10, −5, 1, 5, scaled by m/U1).
_C1, _C2, _C3, _C4 = 10.0, 5.0, 1.0, 5.0


#: The warning of a step before the start follows its reason (the native twin's too).
STARTUP_NOTE = "; the controller has not started: hover (U1 = m*g, U2 = U3 = U4 = 0), " \
               "n0 not fixed"


class SMC2:
    """The 2-SMC block (:class:`~quadtrack.contract.Model`). State: the stand-off direction n0,
    fixed by the first :meth:`advance` whose inputs give a defined law (module docstring)."""

    block = SMC2_CONTROLLER

    def __init__(self, **params: float) -> None:
        p = self.block.resolve(params)
        self.params = p
        self.reset()

    def reset(self) -> None:
        self.started = False
        self.n0 = [0.0, 0.0, 0.0]

    def outputs(self, t: float, u) -> list[float]:
        """``U1 U2 U3 U4 phi_d theta_d psi_d`` for the 21 inputs ``u`` (``t`` is not used).
        Before the start the stand-off direction is the one ``u`` gives."""
        check_inputs(self.block.input_names, u)
        if self.started:
            return self._law(u, self.n0)
        return self._startup(u)[0]

    def _startup(self, u) -> tuple[list[float], str | None]:
        """(outputs, None) where the law is defined and finite at ``u`` with the n0 it gives,
        else (hover, the warning): the controller before its start."""
        try:
            y = self._law(u, stand_off_direction(u))
            if all(math.isfinite(v) for v in y):
                return y, None
            why = NOT_FINITE
        except DivergenceError as exc:
            why = str(exc)
        p = self.params
        return ([p["m"] * p["g"], 0.0, 0.0, 0.0, 0.0, 0.0, p["psi_ref"]],
                why + STARTUP_NOTE)

    def _law(self, u, n0) -> list[float]:
        """The outputs for the inputs ``u`` and the stand-off direction ``n0``; DivergenceError
        where the law is undefined."""
        p = self.params
        m, g, Ixx, Iyy, Izz = p["m"], p["g"], p["Ixx"], p["Iyy"], p["Izz"]
        (x, y, z, vx, vy, vz, phi, theta, psi, dp, dt_, dy,
         tx, ty, tz, tvx, tvy, tvz, tax, tay, taz) = u
        rd = p["rho_d"]
        ex, ey, ez = x - tx - rd * n0[0], y - ty - rd * n0[1], z - tz - rd * n0[2]
        dex, dey, dez = vx - tvx, vy - tvy, vz - tvz
        cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)

        # B1: altitude
        sz = p["cz"] * ez + dez
        cfct = cf * ct
        if abs(cfct) < 1e-6:
            raise DivergenceError(f"cos(phi)cos(theta)={cfct:.3g}: thrust cannot act vertically")
        U1 = m * (g + taz - p["cz"] * dez - p["eps1"] * sgn(sz) - p["eta1"] * sz) / cfct
        # B2: yaw (ψd constant)
        epsi = psi - p["psi_ref"]
        spsi = p["cpsi"] * epsi + dy
        U4 = (Izz * (-p["cpsi"] * dy - p["eps2"] * sgn(spsi) - p["eta2"] * spsi)
              - (Ixx - Iyy) * dp * dt_)

        k = U1 / m
        ax = k * (cf * st * cp + sf * sp)      # ẍ and ÿ from eq. 32, d1 unknown to the controller
        ay = k * (cf * st * sp - sf * cp)
        eax, eay = ax - tax, ay - tay
        if p["variant"] == 1:
            # heading frame: rotate by −ψ; there ẍ_h = k·cφ·sθ and ÿ_h = −k·sφ decouple
            def rot(a, b):
                return cp * a + sp * b, -sp * a + cp * b
            ex, ey = rot(ex, ey)
            dex, dey = rot(dex, dey)
            eax, eay = rot(eax, eay)
            rax, ray = rot(tax, tay)
            theta_ff = math.atan2(rax, g + taz)
            phi_ff = math.atan2(-ray * math.cos(theta_ff), g + taz)
            kx, ky = k * cf, k
        else:
            theta_ff = phi_ff = 0.0
            kx, ky = k * cf * cp, k * cp
        if abs(kx) < 1e-9 or abs(ky) < 1e-9:
            raise DivergenceError(
                "thrust gain U1·cos(phi)(·cos(psi))/m vanished in the x/y manifold")
        c1, c2 = _C1 / kx, _C2 / kx
        c5, c6 = -_C1 / ky, -_C2 / ky
        # B3: x–θ, B4: y–φ (c3 = c7 = 1, c4 = c8 = 5)
        sx = c1 * dex + c2 * ex + _C3 * dt_ + _C4 * (theta - theta_ff)
        sy = c5 * dey + c6 * ey + _C3 * dp + _C4 * (phi - phi_ff)
        U3 = (Iyy / _C3) * (-p["eps3"] * sgn(sx) - p["eta3"] * sx - c1 * eax - c2 * dex
                            - _C4 * dt_) - (Izz - Ixx) * dp * dy
        U2 = (Ixx / _C3) * (-p["eps4"] * sgn(sy) - p["eta4"] * sy - c5 * eay - c6 * dey
                            - _C4 * dp) - (Iyy - Izz) * dt_ * dy
        return [U1, U2, U3, U4, phi_ff, theta_ff, p["psi_ref"]]

    def advance(self, t: float, u, h: float) -> str | None:
        """Nothing integrates inside 2-SMC; the first step fixes n0 from the inputs ``u``. Before
        the start, a step whose law is undefined changes nothing and returns the warning."""
        if not self.started:
            check_inputs(self.block.input_names, u)
            _, note = self._startup(u)
            if note is not None:
                return note
            self.n0 = stand_off_direction(u)
            self.started = True
        return None

    def get_state(self) -> list[float]:
        return [float(self.started), *self.n0]

    def set_state(self, state) -> None:
        s = [float(v) for v in state]
        if len(s) != 4:
            raise ValueError(f"{self.block.name} state has 4 values (started, n0), not {len(s)}")
        self.started, self.n0 = bool(s[0]), s[1:4]


def stand_off_direction(u) -> list[float]:
    """n0 = P_r/|P_r| from the 21 inputs ``u``; DivergenceError at ρ = 0."""
    x, y, z, tx, ty, tz = u[0], u[1], u[2], u[12], u[13], u[14]
    r = distance(x - tx, y - ty, z - tz)
    if not r > 1e-9:
        raise DivergenceError("rho=0 at the first sample: the stand-off direction is undefined")
    return [(x - tx) / r, (y - ty) / r, (z - tz) / r]
