"""Constants, parameter helpers, the nonlinear systems built from the model functions and the
operating points of the linearization (``control.nlsys``; units SI, angles in rad)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import control as ct
import numpy as np

from quadtrack.contract.signals import ATTITUDE_REFERENCE, ATTITUDE_STATE, STATE, THRUST_TORQUES
from quadtrack.controllers.apfpc import (
    APFPC,
    APFPC_POSITION_CONTROLLER,
    position_law,
    thrust_and_attitude,
)
from quadtrack.controllers.stsm import STSM, STSM_ATTITUDE_CONTROLLER
from quadtrack.plant.quadrotor import QUADROTOR_PLANT, derivatives, rk4_step

AXES = ("phi", "theta", "psi")
AXIS_LABEL = {"phi": "roll φ", "theta": "pitch θ", "psi": "yaw ψ"}
RATES = ATTITUDE_STATE[3:]
TORQUES = THRUST_TORQUES[1:]
FILTER_STATES = tuple(f"f_{a}" for a in AXES) + tuple(f"fd_{a}" for a in AXES)
PLANT_INPUTS = QUADROTOR_PLANT.input_names
SWITCHING = ("k1", "k2", "k3")
#: The plant variations of the scenarios: scale of the plant's m, Ixx, Iyy, Izz.
INERTIA_SCALES = {"nominal": 1.0, "heavy": 1.3, "light": 0.7}
#: Yaw of the hover point: the APF&PC yaw reference ψd = π/3.
PSI_HOVER = APFPC_POSITION_CONTROLLER.defaults()["psi_ref"]
STEP_AMPLITUDE = 0.05
PLANT, CTRL = "plant", "stsm"  # component names of the linearization's systems
_CSTEP = 1e-30  # complex-step size: exact first derivatives of real-analytic arithmetic


# -- small helpers ----------------------------------------------------------------------------
def _plant_params(overrides=None, scale: float = 1.0) -> dict[str, float]:
    """Resolved QuadrotorPlant parameters; ``scale`` multiplies m, Ixx, Iyy, Izz (scenarios)."""
    p = QUADROTOR_PLANT.resolve(overrides)
    if scale != 1.0:
        p = QUADROTOR_PLANT.resolve({**(overrides or {}),
                                     **{k: p[k] * scale for k in ("m", "Ixx", "Iyy", "Izz")}})
    return p


def _stsm_params(overrides=None, linear: bool = True) -> dict[str, float]:
    """Resolved STSM parameters; ``linear`` forces k1 = k2 = k3 = 0 (the switching terms)."""
    over = dict(overrides or {})
    if linear:
        over.update({k: 0.0 for k in SWITCHING})
    return STSM_ATTITUDE_CONTROLLER.resolve(over)


def _rate_of_advance(model, advance: Callable[[complex], None], get: Callable[[], Sequence]):
    """d/dt of a model's internal state: the dt → 0 derivative of its own ``advance(dt)``.

    ``advance`` is called once with the imaginary step i·1e-30; for arithmetic that is
    real-analytic in dt (the RK4 filter map, explicit Euler) Im(state)/1e-30 is the exact
    derivative. ``get()`` returns the state after the call. Returns a numpy array.
    """
    advance(1j * _CSTEP)
    return np.array([complex(v).imag / _CSTEP for v in get()])


# -- nonlinear systems built from the model functions -----------------------------------------
def attitude_plant(params=None, scale: float = 1.0, name: str = "plant") -> ct.NonlinearIOSystem:
    """The plant's rotational dynamics as a continuous-time ``control.nlsys``.

    States and outputs (6): ``phi theta psi`` (rad), ``phi_dot theta_dot psi_dot`` (rad/s).
    Inputs (3): ``U2 U3 U4`` (N·m). The right side is rows 6..11 of
    :func:`quadtrack.plant.quadrotor.derivatives` (hover thrust, no disturbance; the rotation does
    not depend on the translation). ``params``: QuadrotorPlant overrides; ``scale`` multiplies the
    plant's m and inertias (the ±30 % runs).
    """
    p = _plant_params(params, scale)
    args = (p["m"], p["g"], p["Ixx"], p["Iyy"], p["Izz"], p["d2_mode"] == 1)
    u1 = p["m"] * p["g"]

    def rhs(t, x, u, params):
        s = [0.0] * 6 + list(x)
        return np.array(derivatives(s, [u1, *u, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], *args)[6:])

    return ct.nlsys(rhs, lambda t, x, u, params: np.asarray(x), inputs=list(TORQUES),
                    outputs=list(ATTITUDE_STATE), states=list(ATTITUDE_STATE), name=name)


def stsm_linear_part(params=None, name: str = "stsm") -> ct.NonlinearIOSystem:
    """The STSM controller without its switching terms as a continuous-time ``control.nlsys``.

    States (6): ``f_*`` (rad) and ``fd_*`` (rad/s), the command filter's Θf and Θ̇f.
    Inputs (9): the STSM block's, ``phi … psi_dot`` and the raw references ``phi_d theta_d
    psi_d`` (rad). Outputs (3): ``U2 U3 U4`` (N·m) from :meth:`STSM.outputs`; the state
    equation from :meth:`STSM.advance` (see :func:`_rate_of_advance`). k1 = k2 = k3 = 0 is
    forced, so the integral v is identically 0 and left out.
    """
    model = STSM(**_stsm_params(params, linear=True))

    def load(x, u):
        x = [float(v) for v in x]
        u = [float(v) for v in u]
        model.set_state([1.0, *x[:3], *x[3:6], 0.0, 0.0, 0.0])
        return model.outputs(0.0, u)

    def rhs(t, x, u, params):
        load(x, u)
        u = [float(v) for v in u]
        return _rate_of_advance(model, lambda h: model.advance(0.0, u, h),
                                lambda: (*model.ref, *model.ref_dot))

    def out(t, x, u, params):
        return np.array(load(x, u))

    return ct.nlsys(rhs, out, inputs=list(STSM_ATTITUDE_CONTROLLER.input_names),
                    outputs=list(TORQUES), states=list(FILTER_STATES), name=name)


def attitude_loop(plant_params=None, stsm_params=None, scale: float = 1.0):
    """Closed attitude loop (plant + STSM linear part), connected by signal name.

    Inputs: ``phi_d theta_d psi_d`` (rad). Outputs: ``phi theta psi`` (rad). 12 states (plant
    first, then filter). Returns ``(loop, plant, controller)`` (all ``nlsys``).
    """
    plant = attitude_plant(plant_params, scale)
    ctrl = stsm_linear_part(stsm_params)
    loop = ct.interconnect([plant, ctrl], inputs=list(ATTITUDE_REFERENCE), outputs=list(AXES),
                           name="attitude_loop")
    return loop, plant, ctrl


def sampled_attitude_loop(h: float, plant_params=None, stsm_params=None, scale: float = 1.0,
                          name: str = "sampled_loop") -> ct.NonlinearIOSystem:
    """The attitude loop as the co-simulation runs it, a discrete-time ``nlsys`` (dt = ``h``).

    One update is one communication step: the STSM's torques at t_k (:meth:`STSM.outputs`,
    direct feedthrough) held over [t_k, t_k + h] by the plant's :func:`rk4_step`, then
    :meth:`STSM.advance` (``h``). States, inputs and outputs as :func:`attitude_loop`;
    k1 = k2 = k3 = 0 (the linear part).
    """
    p = _plant_params(plant_params, scale)
    args = (p["m"], p["g"], p["Ixx"], p["Iyy"], p["Izz"], p["d2_mode"] == 1)
    u1 = p["m"] * p["g"]
    model = STSM(**_stsm_params(stsm_params, linear=True))

    def upd(t, x, u, params):
        x, u = [float(v) for v in x], [float(v) for v in u]
        model.set_state([1.0, *x[6:9], *x[9:12], 0.0, 0.0, 0.0])
        tau = model.outputs(t, [*x[:6], *u])
        model.advance(t, [*x[:6], *u], h)
        new = rk4_step([0.0] * 6 + x[:6], [u1, *tau, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], h, *args)
        return np.array([*new[6:], *model.ref, *model.ref_dot])

    states = [f"plant_{s}" for s in ATTITUDE_STATE] + [f"stsm_{s}" for s in FILTER_STATES]
    return ct.nlsys(upd, lambda t, x, u, params: np.asarray(x[:3]),
                    inputs=list(ATTITUDE_REFERENCE), outputs=list(AXES), states=states,
                    dt=h, name=name)


def plant_system(params=None, scale: float = 1.0, name: str = "plant") -> ct.NonlinearIOSystem:
    """The whole plant (12 states, the 10 contract inputs, outputs = state) as an ``nlsys``
    whose right side is :func:`quadtrack.plant.quadrotor.derivatives`."""
    p = _plant_params(params, scale)
    args = (p["m"], p["g"], p["Ixx"], p["Iyy"], p["Izz"], p["d2_mode"] == 1)

    def rhs(t, x, u, params):
        return np.array(derivatives(list(x), list(u), *args))

    return ct.nlsys(rhs, lambda t, x, u, params: np.asarray(x), inputs=list(PLANT_INPUTS),
                    outputs=list(STATE), states=list(STATE), name=name)


def position_loop(apfpc_params=None, plant_params=None, name: str = "position_loop"):
    """APF&PC with an ideal attitude loop as a continuous-time ``control.nlsys``.

    States (9): the relative position ``x y z`` (m) and velocity ``vx vy vz`` (m/s) of the
    quadrotor with respect to the target, and the estimate ``dhat_x dhat_y dhat_z`` (N).
    Inputs (3): the disturbance force ``d1_x d1_y d1_z`` (N). Outputs: the states and ``rho``.
    The attitude is the commanded one (φd, θd, ψd) at every instant, so the translation is
    rows 3..5 of ``derivatives`` with the thrust and angles of :meth:`APFPC.outputs`. With an
    ideal attitude the relative dynamics do not depend on the target's motion (U_P contains
    a_d), so the target is at rest at the origin here.
    """
    a = APFPC_POSITION_CONTROLLER.resolve(apfpc_params)
    model = APFPC(**a)
    p = _plant_params(plant_params)
    args = (p["m"], p["g"], p["Ixx"], p["Iyy"], p["Izz"])
    target = [0.0] * 9

    def load(x):
        x = [float(v) for v in x]
        model.set_state([*x[6:9], 1.0])  # d̂1, and started: the running loop
        return x, model.outputs(0.0, [*x[:6], *target])

    def rhs(t, x, u, params):
        x, (U1, phi_d, theta_d, psi_d, _) = load(x)
        s = [*x[:6], phi_d, theta_d, psi_d, 0.0, 0.0, 0.0]
        acc = derivatives(s, [U1, 0.0, 0.0, 0.0, *map(float, u), 0.0, 0.0, 0.0], *args)[3:6]
        dhat = _rate_of_advance(model, lambda h: model.advance(0.0, [*x[:6], *target], h),
                                lambda: model.d_hat)
        return np.array([*x[3:6], *acc, *dhat])

    def out(t, x, u, params):
        x, y = load(x)
        return np.array([*x, y[4]])

    states = ["x", "y", "z", "vx", "vy", "vz", "dhat_x", "dhat_y", "dhat_z"]
    return ct.nlsys(rhs, out, inputs=["d1_x", "d1_y", "d1_z"], outputs=[*states, "rho"],
                    states=states, name=name)


def drive_system(apfpc_params=None, plant_params=None, name: str = "drive"):
    """The drive system of eq. 19 as an ``nlsys``: input u (3, m/s²), output e_v (3, m/s).

    The position law with its passivity feedback u = −∇J − β·e_v (eq. 26) taken out: β = 0 and
    ∇J = J'(ρ)·n = e_v − V_r added back, then u added; d̂1 = d1 = 0. States (6): relative
    position and velocity (m, m/s); ideal attitude as in :func:`position_loop`.
    """
    a = APFPC_POSITION_CONTROLLER.resolve({**(apfpc_params or {}), "beta": 0.0})
    b = APFPC(**a).b
    law = (a["m"], a["a"], a["k"], b, a["c"], a["rho_min"], a["rho_max"], a["alpha"], 0.0)
    p = _plant_params(plant_params)
    args = (p["m"], p["g"], p["Ixx"], p["Iyy"], p["Izz"])

    def law_at(x):
        x = [float(v) for v in x]
        return x, position_law([*x[:6], *([0.0] * 9)], (0.0, 0.0, 0.0), *law)

    def rhs(t, x, u, params):
        x, (ux, uy, uz, ex, ey, ez, _) = law_at(x)
        up = [q + (e - v) + float(w)
              for q, e, v, w in zip((ux, uy, uz), (ex, ey, ez), x[3:6], u, strict=True)]
        U1, phi_d, theta_d = thrust_and_attitude(*up, a["m"], a["g"], a["psi_ref"])
        s = [*x[:6], phi_d, theta_d, a["psi_ref"], 0.0, 0.0, 0.0]
        acc = derivatives(s, [U1] + [0.0] * 9, *args)[3:6]
        return np.array([*x[3:6], *acc])

    def out(t, x, u, params):
        return np.array(law_at(x)[1][3:6])

    states = ["x", "y", "z", "vx", "vy", "vz"]
    return ct.nlsys(rhs, out, inputs=["u_x", "u_y", "u_z"], outputs=["ev_x", "ev_y", "ev_z"],
                    states=states, name=name)


# -- operating points -------------------------------------------------------------------------
@dataclass
class AttitudePoint:
    """An operating point of the attitude loop.

    ``x``: 12 states (plant Θ rad, Θ̇ rad/s; filter Θf rad, Θ̇f rad/s); ``r``: raw references
    (3, rad). ``rel``: the relative position P − P_d there (3, m), for the position loop.
    """

    name: str
    x: np.ndarray
    r: np.ndarray
    description: str
    rel: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 2.0]))


def hover_point(psi: float = PSI_HOVER) -> AttitudePoint:
    """Hover: Θ = (0, 0, ψ), Θ̇ = 0, filter at rest on the reference Θ."""
    th = np.array([0.0, 0.0, psi])
    x = np.concatenate([th, np.zeros(3), th, np.zeros(3)])
    return AttitudePoint("hover", x, th.copy(), f"hover, Θ = (0, 0, {psi:.4g}) rad, Θ̇ = 0")


def ground_point(t: float = 10.0, step: float = 1e-3) -> AttitudePoint:
    """The state of the ground scenario (nominal, no disturbance) at time ``t`` (s), from the
    in-process runner at ``step`` (s): plant Θ, Θ̇, the STSM filter state and raw references.

    Not an equilibrium (the car's path curves, so the references move); a frozen-time point on
    the tracked trajectory.
    """
    from quadtrack.orchestration.catalog import run_scenario, scenario
    from quadtrack.orchestration.cosim.inprocess import build_models

    sc = scenario("ground", "nominal", "pcstsm", t)
    models = build_models(sc.controller, sc.params)
    res = run_scenario(sc, "inprocess", step=step, stop_time=t, models=models)
    by = {m.block.name: m for m in models}
    q, c = by["QuadrotorPlant"], by["STSMAttitudeController"]
    st = c.get_state()
    x = np.array([*q.state[6:12], *st[1:4], *st[4:7]])
    rel = np.array([res[n][-1] - res[f"target_{n}"][-1] for n in "xyz"])
    text = f"ground scenario (nominal) at t = {t:g} s, ρ = {np.linalg.norm(rel):.4f} m"
    raw = np.array([res[n][-1] for n in ATTITUDE_REFERENCE])  # the references STSM last saw
    return AttitudePoint("ground", x, raw, text, rel)
