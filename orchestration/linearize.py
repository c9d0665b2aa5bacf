"""Linearized inner- and outer-loop checks with python-control (``quadtrack linearize``).

What is linearized (docs/linearization.md has the reasoning and the measured tables):

* **Attitude loop.** The plant's rotational dynamics (:func:`plant.quadrotor.derivatives`) and
  the *linear part* of the STSM controller: the command filter, λ and k4, with the switching
  terms removed (k1 = k2 = k3 = 0, so the super-twisting integral v stays 0 and is not a
  state). Both are ``control.nlsys`` systems whose update and output functions call the model
  code itself; ``control.linearize`` does the rest. The controller's state equation is the
  derivative at dt = 0 of its own step :meth:`controllers.stsm.STSM.advance`, taken exactly by a
  complex step, so no equation of the controller is written here a second time.
* **Loop broken at the torque input**, one channel at a time (the other two closed):
  L_i(s) = −(controller · plant) from the torque U_{i+1} injected at the plant back to the
  controller's U_{i+1}, so that 1 + L_i = 0 is the closed-loop characteristic equation.
* **Position loop** with the attitude loop ideal (Θ = Θd instantly): APF&PC
  (:class:`controllers.apfpc.APFPC`) + the translational part of ``derivatives`` with the
  commanded attitude, linearized about ρ = ρd. Passivity of its drive system (eq. 19, u → e_v)
  is certified with the paper's storage function ½|e_v|²; ``control.ispassive`` (needs cvxopt)
  is run as well when cvxopt is installed.
* **The plant FMU itself**, through FMI only (:func:`blackbox_jacobian`): a discrete-time Jacobian
  of one communication step by central differences around a saved FMU state, compared with
  the linearization of plant/.
* **Linear vs nonlinear**: 0.05 rad attitude steps through the STSM and plant FMUs (or the
  Python models) in a small fixed-step Gauss-Seidel loop (:func:`attitude_step_run`), against
  the linear prediction.

Units: SI; angles in rad, rates in rad/s, torques in N·m, frequencies in rad/s, times in s.
State order of the attitude loop: ``phi theta psi phi_dot theta_dot psi_dot`` (plant) then
``f_phi f_theta f_psi fd_phi fd_theta fd_psi`` (the filtered reference Θf and its rate).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import control as ct
import numpy as np
from scipy.linalg import expm

from contract.signals import ATTITUDE_REFERENCE, ATTITUDE_STATE, STATE, THRUST_TORQUES
from controllers.apfpc import APFPC, APFPC_POSITION_CONTROLLER, position_law, thrust_and_attitude
from controllers.stsm import STSM, STSM_ATTITUDE_CONTROLLER
from plant.quadrotor import QUADROTOR_PLANT, Quadrotor, derivatives, rk4_step

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_OUTDIR = ROOT / "out" / "linearize"
DEFAULT_FMU_DIR = ROOT / "fmus" / "build"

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
    :func:`plant.quadrotor.derivatives` (hover thrust, no disturbance; the rotation does not
    depend on the translation). ``params``: QuadrotorPlant overrides; ``scale`` multiplies the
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
    whose right side is :func:`plant.quadrotor.derivatives`."""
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
        model.set_state(x[6:9])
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
    from .inprocess import build_models, run
    from .scenarios import scenario

    sc = scenario("ground", "nominal", "pcstsm", t)
    models = build_models(sc)
    res = run(sc, step=step, stop_time=t, models=models)
    by = {m.block.name: m for m in models}
    q, c = by["QuadrotorPlant"], by["STSMAttitudeController"]
    st = c.get_state()
    x = np.array([*q.state[6:12], *st[1:4], *st[4:7]])
    rel = np.array([res[n][-1] - res[f"target_{n}"][-1] for n in "xyz"])
    text = f"ground scenario (nominal) at t = {t:g} s, ρ = {np.linalg.norm(rel):.4f} m"
    raw = np.array([res[n][-1] for n in ATTITUDE_REFERENCE])  # the references STSM last saw
    return AttitudePoint("ground", x, raw, text, rel)


# -- attitude analysis ------------------------------------------------------------------------
@dataclass
class AxisResult:
    """Per-axis results of one attitude linearization.

    ``poles``: the 4 closed-loop poles of the axis block (1/s, complex, slowest first), with
    ``wn`` (rad/s) and ``zeta`` from ``control.damp``. ``bw_ref``: −3 dB bandwidth from the raw
    reference to the angle (rad/s); ``bw_T``: of T = L/(1 + L), the feedback loop alone.
    Margins of L (the loop broken at this torque input): ``gm_up`` the smallest gain factor > 1
    that destabilises (inf if none), ``gm_down`` the largest factor < 1 that does (0 if none),
    ``pm`` (deg) at the gain crossover ``wgc`` (rad/s), ``dm`` the delay margin (s) and ``ms``
    the peak sensitivity max|1/(1 + L)| on 0.01–10⁴ rad/s. ``loop``: L as a ``StateSpace``.
    """

    axis: str
    poles: np.ndarray
    wn: np.ndarray
    zeta: np.ndarray
    bw_ref: float
    bw_T: float
    gm_up: float
    gm_down: float
    pm: float
    wgc: float
    dm: float
    ms: float
    loop: ct.StateSpace = field(repr=False, default=None)


OMEGA = np.logspace(-2, 4, 600)


def loop_margins(L: ct.StateSpace) -> dict[str, float]:
    """Margins of the SISO loop ``L`` (see :class:`AxisResult`), from
    ``control.stability_margins(returnall=True)`` and a frequency grid for the peak
    sensitivity."""
    gm, pm, _sm, _wpc, wgc, _wms = (np.atleast_1d(np.asarray(v, dtype=float))
                                   for v in ct.stability_margins(L, returnall=True))
    up = gm[gm > 1.0]
    down = gm[(gm < 1.0) & (gm > 0.0)]
    if pm.size:
        k = int(np.argmin(pm))
        pm_, wgc_ = float(pm[k]), float(wgc[k])
    else:
        pm_, wgc_ = math.inf, math.nan
    resp = ct.frequency_response(L, OMEGA).complex.ravel()
    return {"gm_up": float(up.min()) if up.size else math.inf,
            "gm_down": float(down.max()) if down.size else 0.0,
            "pm": pm_, "wgc": wgc_,
            "dm": math.radians(pm_) / wgc_ if math.isfinite(pm_) and wgc_ > 0 else math.inf,
            "ms": float(np.max(1.0 / np.abs(1.0 + resp)))}


@dataclass
class AttitudeAnalysis:
    """One linearization of the attitude loop: the closed loop ``closed`` (ss, inputs raw
    references, outputs Θ), the plant and controller linearizations, the per-axis results,
    all 12 closed-loop eigenvalues ``eig`` and ``coupling``: the largest distance of an
    eigenvalue of the full loop from the per-axis blocks' eigenvalues (1/s)."""

    point: AttitudePoint
    scale: float
    closed: ct.StateSpace
    plant: ct.StateSpace
    ctrl: ct.StateSpace
    axes: list[AxisResult]
    eig: np.ndarray
    coupling: float


def linearize_attitude(point: AttitudePoint, scale: float = 1.0, plant_params=None,
                       stsm_params=None, eps: float = 1e-7):
    """``control.linearize`` of the closed attitude loop and of its two parts at ``point``.

    Returns ``(closed, plant, ctrl)`` as ``StateSpace`` with the signal names kept. ``scale``
    multiplies the plant's inertia (the controller keeps the nominal J0, C0).
    """
    loop, plant, ctrl = attitude_loop(plant_params, stsm_params, scale)
    x = np.asarray(point.x, dtype=float)
    closed = ct.linearize(loop, x, point.r, eps=eps, copy_names=True, name="closed")
    # the controller's torque at the operating point is what the plant sees there
    u_c = np.concatenate([x[:6], point.r])
    u0 = ctrl.output(0.0, x[6:], u_c)
    pl = ct.linearize(plant, x[:6], u0, eps=eps, copy_names=True, name="plant")
    kl = ct.linearize(ctrl, x[6:], u_c, eps=eps, copy_names=True, name="stsm")
    return closed, pl, kl


def broken_loop(plant: ct.StateSpace, ctrl: ct.StateSpace, axis: int) -> ct.StateSpace:
    """L_i(s) for the loop broken at the torque input ``U{axis+2}`` (the other two closed).

    ``plant``/``ctrl``: linearizations named ``plant``/``stsm`` (from
    :func:`linearize_attitude`). The references are held (they do not enter L). L is minus the
    transfer from a torque injected at the plant to the controller's torque on that channel,
    so that 1 + L = 0 is the characteristic equation. SISO, 12 states (not minimal).
    """
    conns = [[f"stsm.{s}", f"plant.{s}"] for s in ATTITUDE_STATE]
    conns += [[f"plant.{u}", f"stsm.{u}"] for j, u in enumerate(TORQUES) if j != axis]
    g = ct.interconnect([plant, ctrl], connections=conns, inplist=[f"plant.{TORQUES[axis]}"],
                        outlist=[f"stsm.{TORQUES[axis]}"], inputs=["w"], outputs=["u"],
                        check_unused=False, name=f"L_{AXES[axis]}")
    return ct.ss(g.A, g.B, -g.C, -g.D, inputs=["w"], outputs=["u"], name=f"L_{AXES[axis]}")


def _axis_blocks(sys_: ct.StateSpace) -> list[np.ndarray]:
    """Indices of the states of each axis (Θi, Θ̇i, f_i, fd_i) in a closed attitude loop."""
    names = list(sys_.state_labels)
    out = []
    for k, a in enumerate(AXES):
        want = (f"plant_{a}", f"plant_{a}_dot", f"stsm_f_{a}", f"stsm_fd_{a}")
        if all(w in names for w in want):
            out.append(np.array([names.index(w) for w in want]))
        else:  # the known order: plant (6) then filter (6)
            out.append(np.array([k, 3 + k, 6 + k, 9 + k]))
    return out


def _finite(v) -> float:
    v = float(v)
    return v if math.isfinite(v) else math.inf


def analyze_attitude(point: AttitudePoint, scale: float = 1.0, plant_params=None,
                     stsm_params=None) -> AttitudeAnalysis:
    """Poles, damping, bandwidths and torque-input margins per axis at ``point``."""
    closed, pl, kl = linearize_attitude(point, scale, plant_params, stsm_params)
    eig = np.linalg.eigvals(closed.A)
    blocks = _axis_blocks(closed)
    axes, block_eigs = [], []
    for i, a in enumerate(AXES):
        idx = blocks[i]
        sub = ct.ss(closed.A[np.ix_(idx, idx)], np.zeros((4, 1)), np.zeros((1, 4)), 0)
        wn, zeta, poles = ct.damp(sub, doprint=False)
        order = np.argsort(-poles.real)
        poles, wn, zeta = poles[order], wn[order], zeta[order]
        block_eigs.extend(poles)
        L = broken_loop(pl, kl, i)
        T = ct.feedback(L, 1)
        axes.append(AxisResult(
            axis=a, poles=poles, wn=wn, zeta=zeta,
            bw_ref=_finite(ct.bandwidth(closed[i, i])), bw_T=_finite(ct.bandwidth(T)),
            loop=L, **loop_margins(L)))
    block_eigs = np.array(block_eigs)
    coupling = max(float(np.min(np.abs(block_eigs - e))) for e in eig)
    return AttitudeAnalysis(point, scale, closed, pl, kl, axes, eig, coupling)


def predicted_error_poles(scale: float, lam: float | None = None, k4: float | None = None):
    """The two error-dynamics poles per axis the analysis predicts at hover (1/s).

    With J = scale·J0 (uniform inertia scaling) and the linear part of eq. 43,
    Θ̈ = γ·(Θ̈f − (λ + k4)·ė − λ·k4·e) with γ = 1/scale, so the error poles are the roots of
    s² + γ(λ + k4)s + γλk4 (γ = 1: −λ and −k4). The command filter's −ωn (double) does not
    move. Returns the two roots sorted slow first.
    """
    d = STSM_ATTITUDE_CONTROLLER.defaults()
    lam = d["lam"] if lam is None else lam
    k4 = d["k4"] if k4 is None else k4
    g = 1.0 / scale
    r = np.roots([1.0, g * (lam + k4), g * lam * k4])
    return r[np.argsort(-r.real)]


# -- nonlinear step runs (FMU or Python models) -----------------------------------------------
class _PyPlant:
    """The plant model behind the small interface of the step loop."""

    def __init__(self, params):
        self.model = Quadrotor(**params)
        self.u = [0.0] * len(PLANT_INPUTS)

    def set_inputs(self, u):
        self.u = list(u)

    def outputs(self):
        return self.model.outputs(0.0, self.u)

    def step(self, h):
        self.model.advance(0.0, self.u, h)

    def close(self):
        pass


class _PyCtrl:
    """The STSM model behind the small interface of the step loop."""

    def __init__(self, params):
        self.model = STSM(**params)
        self.u = None

    def set_inputs(self, u):
        self.u = list(u)

    def outputs(self):
        return self.model.outputs(0.0, self.u)

    def step(self, h):
        self.model.advance(0.0, self.u, h)

    def close(self):
        pass


class FmuInstance:
    """One FMI 2.0 co-simulation instance through fmpy's low-level ``FMU2Slave``.

    ``inputs``/``outputs`` name the variables :meth:`set_inputs` and :meth:`outputs` use (by
    default the FMU's own inputs and outputs, in model-description order). ``params`` are set
    before initialization. Keeps the communication time; :meth:`snapshot`/:meth:`restore`
    wrap fmi2GetFMUstate/SetFMUstate together with it.
    """

    def __init__(self, path, params=None, inputs=None, outputs=None, instance_name="lin"):
        from fmpy.fmi2 import FMU2Slave

        from .fmu import FmuFile, LogBook

        self.path = Path(path)
        file = FmuFile(self.path)  # one extraction per FMU file and process (see fmu.py)
        self.md = file.md
        cs = self.md.coSimulation
        self.can_save = bool(cs.canGetAndSetFMUstate)
        self._dir = str(file.unzipdir)
        self.logbook = LogBook()
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.in_names = list(inputs or [v.name for v in self.md.modelVariables
                                        if v.causality == "input"])
        self.out_names = list(outputs or [v.name for v in self.md.modelVariables
                                          if v.causality == "output"])
        self._in_vr = [self.vars[n].valueReference for n in self.in_names]
        self._out_vr = [self.vars[n].valueReference for n in self.out_names]
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self._dir,
                             modelIdentifier=cs.modelIdentifier, instanceName=instance_name)
        self.fmu.instantiate(callbacks=self.logbook.callbacks, loggingOn=True)
        self._live = True
        self.time = 0.0
        try:
            self._initialize(params or {})
        except Exception:
            self.close()
            raise

    def _initialize(self, params):
        self.fmu.setupExperiment(startTime=0.0)
        for name, value in params.items():
            v = self.vars[name]
            if v.type == "Integer":
                self.fmu.setInteger([v.valueReference], [int(value)])
            elif v.type == "Boolean":
                self.fmu.setBoolean([v.valueReference], [bool(value)])
            else:
                self.fmu.setReal([v.valueReference], [float(value)])
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.time = 0.0

    def reinitialize(self, params=None):
        """fmi2Reset (or, if the FMU refuses it, a fresh instance), then the parameters and a
        new initialization at t = 0."""
        try:
            self.fmu.reset()
        except Exception:
            with contextlib.suppress(Exception):
                self.fmu.fmi2FreeInstance(self.fmu.component)
            self.fmu.instantiate(callbacks=self.logbook.callbacks, loggingOn=True)
        self._initialize(params or {})

    def set_inputs(self, u):
        self.fmu.setReal(self._in_vr, [float(v) for v in u])

    def outputs(self):
        return list(self.fmu.getReal(self._out_vr))

    def get(self, names):
        return list(self.fmu.getReal([self.vars[n].valueReference for n in names]))

    def step(self, h):
        self.fmu.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
        self.time += h

    def snapshot(self):
        if not self.can_save:
            raise RuntimeError(f"{self.path.name} does not support fmi2GetFMUstate")
        return self.fmu.getFMUstate(), self.time

    def restore(self, snap):
        self.fmu.setFMUstate(snap[0])
        self.time = snap[1]

    def release(self, snap):
        self.fmu.freeFMUstate(snap[0])

    def close(self):
        if self._live:
            self._live = False
            with contextlib.suppress(Exception):
                self.fmu.terminate()
            with contextlib.suppress(Exception):
                # not freeInstance(): that also unloads the library (see orchestration/fmu.py)
                self.fmu.fmi2FreeInstance(self.fmu.component)
            self.logbook.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@dataclass
class StepRun:
    """A recorded attitude step: time (s), Θ (n, 3) rad, torques (n, 3) N·m, raw reference
    (n, 3) rad, the stepped ``axis`` index, its ``amplitude`` (rad) and the ``backend``."""

    time: np.ndarray
    theta: np.ndarray
    torque: np.ndarray
    ref: np.ndarray
    axis: int
    amplitude: float
    backend: str
    t_step: float

    def response(self) -> tuple[np.ndarray, np.ndarray]:
        """(t − t_step, Θ_axis − Θ_axis(t_step)) from the step on (s, rad)."""
        k = int(np.searchsorted(self.time, self.t_step - 1e-12))
        return self.time[k:] - self.t_step, self.theta[k:, self.axis] - self.theta[k, self.axis]


def attitude_step_run(axis: int = 0, amplitude: float = STEP_AMPLITUDE, *, filtered=True,
                      duration: float = 1.0, h: float = 1e-3, scale: float = 1.0,
                      stsm_params=None, linear: bool = True, fmu_dir=None,
                      t_step: float = 0.05, psi: float = PSI_HOVER) -> StepRun:
    """A 0.05 rad attitude reference step on ``axis`` (0 φ, 1 θ, 2 ψ) from hover, closed loop.

    The STSM and the plant are stepped together at the fixed step ``h`` (s) in the same
    Gauss-Seidel order as :mod:`orchestration.inprocess` and the co-simulation master: at t_k
    the plant's outputs feed the controller, the controller's torques (direct feedthrough) feed
    the plant, then both advance over [t_k, t_k + h]. U1 = m·g holds the altitude;
    disturbances are 0. ``fmu_dir``: a directory with ``QuadrotorPlant.fmu`` and
    ``STSMAttitudeController.fmu`` (driven through FMI) or None for the Python models.

    ``filtered``: the raw reference steps at ``t_step`` (s) after the loop has rested at hover,
    so it passes the command filter; otherwise it is there from t = 0, the filter starts on it
    (as the STSM starts on its first reference) and the step is an initial attitude error of
    −``amplitude``. ``linear``: k1 = k2 = k3 = 0, i.e. the loop that was linearized; False
    keeps the paper's switching gains. ``scale`` multiplies the plant's m and inertias.
    """
    pp = _plant_params({"x0": 0.0, "y0": 0.0, "z0": 1.5, "phi0": 0.0, "theta0": 0.0,
                        "psi0": psi}, scale)
    sp = _stsm_params(stsm_params, linear=linear)
    t_step = t_step if filtered else 0.0
    if fmu_dir is None:
        plant, ctrl, backend = _PyPlant(pp), _PyCtrl(sp), "python"
    else:
        fmu_dir = Path(fmu_dir)
        plant_over = {k: pp[k] for k in QUADROTOR_PLANT.parameter_names}
        plant = FmuInstance(fmu_dir / "QuadrotorPlant.fmu", plant_over,
                            inputs=PLANT_INPUTS, outputs=STATE, instance_name="plant")
        try:
            ctrl = FmuInstance(fmu_dir / "STSMAttitudeController.fmu", sp,
                               inputs=STSM_ATTITUDE_CONTROLLER.input_names,
                               outputs=TORQUES, instance_name="stsm")
        except Exception:
            plant.close()
            raise
        backend = "fmu"
    base = np.array([0.0, 0.0, psi])
    stepped = base.copy()
    stepped[axis] += amplitude
    u1 = pp["m"] * pp["g"]
    n = int(round(duration / h)) + int(round(t_step / h))
    ts, th, tq, rf = (np.empty(n + 1), np.empty((n + 1, 3)), np.empty((n + 1, 3)),
                      np.empty((n + 1, 3)))
    try:
        for k in range(n + 1):
            t = k * h
            y = plant.outputs()
            r = stepped if (not filtered or t >= t_step - 1e-12) else base
            ctrl.set_inputs([*y[6:12], *r])
            tau = ctrl.outputs()
            ts[k], th[k], tq[k], rf[k] = t, y[6:9], tau, r
            if k == n:
                break
            plant.set_inputs([u1, *tau, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
            plant.step(h)
            ctrl.step(h)
    finally:
        plant.close()
        ctrl.close()
    return StepRun(ts, th, tq, rf, axis, amplitude, backend, t_step)


def linearize_sampled(h: float, point: AttitudePoint | None = None, scale: float = 1.0,
                      plant_params=None, stsm_params=None) -> ct.StateSpace:
    """``control.linearize`` of :func:`sampled_attitude_loop` at ``point`` (default hover): a
    discrete-time ``StateSpace`` with dt = ``h`` (s)."""
    point = point or hover_point()
    loop = sampled_attitude_loop(h, plant_params, stsm_params, scale)
    return ct.linearize(loop, np.asarray(point.x, float), point.r, eps=1e-7, copy_names=True,
                        name="sampled")


def linear_step(sys_: ct.StateSpace, axis: int, amplitude: float, time,
                filtered: bool = True) -> np.ndarray:
    """The linear prediction of :func:`attitude_step_run`'s response Θ_axis − Θ_axis(0) (rad).

    ``sys_``: a closed attitude loop linearization, continuous (``AttitudeAnalysis.closed``)
    or sampled (:func:`linearize_sampled`; then ``time`` must be k·dt). ``time`` (s, from 0).
    Filtered: the response to the reference step; unfiltered: to the initial error
    Θ_axis(0) = −``amplitude`` with the filter at rest on the new reference, plus ``amplitude``.
    """
    time = np.asarray(time, dtype=float)
    if sys_.isdtime(strict=True):
        time = np.round(time / sys_.dt) * sys_.dt
    if filtered:
        u = np.zeros((3, time.size))
        u[axis] = amplitude
        return ct.forced_response(sys_, time, u).outputs[axis]
    x0 = np.zeros(sys_.nstates)
    x0[_axis_blocks(sys_)[axis][0]] = -amplitude
    return ct.initial_response(sys_, time, x0).outputs[axis] + amplitude


@dataclass
class StepMetrics:
    """Rise time 10–90 % (s), overshoot (% of the step), settling time to ±2 % (s), all from
    linearly interpolated crossings of a response y(t) that goes from 0 to ``final``."""

    rise: float
    overshoot: float
    settle: float


def _crossing(t, y, level):
    """First time y crosses ``level`` upward (linear interpolation); nan if never."""
    k = np.nonzero(y >= level)[0]
    if k.size == 0:
        return math.nan
    k = int(k[0])
    if k == 0:
        return float(t[0])
    return float(t[k - 1] + (level - y[k - 1]) * (t[k] - t[k - 1]) / (y[k] - y[k - 1]))


def settle_time(t, err, band) -> float:
    """Last exit of |err| from [0, band] (interpolated), s; inf if still outside at the end."""
    t, err = np.asarray(t, dtype=float), np.abs(np.asarray(err, dtype=float))
    out = np.nonzero(err > band)[0]
    if out.size == 0:
        return float(t[0])
    k = int(out[-1])
    if k == t.size - 1:
        return math.inf
    return float(t[k] + (err[k] - band) * (t[k + 1] - t[k]) / (err[k] - err[k + 1]))


def step_metrics(t, y, final: float, band: float = 0.02) -> StepMetrics:
    """:class:`StepMetrics` of ``y`` (rising from 0 toward ``final`` > 0 or falling toward
    ``final`` < 0)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float) / final
    rise = _crossing(t, y, 0.9) - _crossing(t, y, 0.1)
    over = max(0.0, float(np.max(y)) - 1.0) * 100.0
    return StepMetrics(rise, over, settle_time(t, y - 1.0, band))


# -- position (outer) loop --------------------------------------------------------------------
@dataclass
class PositionAnalysis:
    """Linearized APF&PC loop about ρ = ρd (ideal attitude). ``poles`` (9, 1/s); ``radial`` and
    ``tangential`` poles (the latter once per tangential direction); ``neutral``: eigenvalues
    with |λ| ≤ tol, the drift along the sphere ρ = ρd of equilibria; ``neutral_tangent``:
    largest component of their eigenvectors off the tangent plane of positions (0 = purely
    tangential position). Passivity of the drive system: ``kyp_residual`` (the KYP conditions
    with P = CᵀC, i.e. storage ½|e_v|²: max eigenvalue of AᵀP + PA and |PB − Cᵀ|, both ≤ ~0),
    ``ispassive`` (True/False, or None when cvxopt is missing)."""

    n0: np.ndarray
    linear: ct.StateSpace
    poles: np.ndarray
    radial: np.ndarray
    tangential: np.ndarray
    neutral: np.ndarray
    neutral_tangent: float
    drive: ct.StateSpace
    kyp_lyapunov: float
    kyp_coupling: float
    ispassive: bool | None
    ispassive_note: str


def _orthonormal_frame(n0):
    n0 = np.asarray(n0, dtype=float) / np.linalg.norm(n0)
    a = np.eye(3)[int(np.argmin(np.abs(n0)))]
    t1 = np.cross(n0, a)
    t1 /= np.linalg.norm(t1)
    return np.column_stack([n0, t1, np.cross(n0, t1)])


def analyze_position(n0=(0.0, 0.0, 1.0), apfpc_params=None, plant_params=None,
                     tol: float = 1e-6) -> PositionAnalysis:
    """Linearize :func:`position_loop` at P_r = ρd·n0, V_r = 0, d̂1 = d1 = 0 and split the
    poles into the radial and tangential subsystems with the frame (n0, t1, t2)."""
    a = APFPC_POSITION_CONTROLLER.resolve(apfpc_params)
    n0 = np.asarray(n0, dtype=float) / np.linalg.norm(n0)
    sys_ = position_loop(apfpc_params, plant_params)
    x0 = np.concatenate([a["rho_d"] * n0, np.zeros(6)])
    lin = ct.linearize(sys_, x0, np.zeros(3), eps=1e-7, copy_names=True, name="position")
    poles = np.linalg.eigvals(lin.A)
    # the same dynamics in the frame (n0, t1, t2): block diagonal by symmetry
    R = _orthonormal_frame(n0)
    Tm = np.kron(np.eye(3), R)  # x = Tm·z with z = (radial, t1, t2) per block
    Az = Tm.T @ lin.A @ Tm
    sel = {d: [d, 3 + d, 6 + d] for d in range(3)}
    radial = np.linalg.eigvals(Az[np.ix_(sel[0], sel[0])])
    tang = np.concatenate([np.linalg.eigvals(Az[np.ix_(sel[d], sel[d])]) for d in (1, 2)])
    w, v = np.linalg.eig(lin.A)
    neutral_idx = np.nonzero(np.abs(w) <= tol)[0]
    off = 0.0
    for i in neutral_idx:
        vec = v[:, i] / np.linalg.norm(v[:, i])
        off = max(off, float(abs(vec[:3] @ n0)), float(np.linalg.norm(vec[3:])))
    # passivity of the drive system u -> e_v
    drive = ct.linearize(drive_system(apfpc_params, plant_params), x0[:6], np.zeros(3),
                         eps=1e-7, copy_names=True, name="drive")
    A, B, C = drive.A, drive.B, drive.C
    P = C.T @ C
    lyap = float(np.max(np.linalg.eigvalsh(A.T @ P + P @ A)))
    coup = float(np.max(np.abs(P @ B - C.T)))
    try:
        ok = bool(ct.ispassive(drive))
        note = "control.ispassive"
    except ModuleNotFoundError:
        ok, note = None, "skipped: cvxopt is not installed"
    return PositionAnalysis(n0, lin, poles, radial, tang, w[neutral_idx], off, drive, lyap,
                            coup, ok, note)


# -- the plant FMU's discrete-time Jacobian ---------------------------------------------------
class _PyPlantInstance:
    """The Python plant with the interface :func:`blackbox_jacobian` uses (what an FMU gives)."""

    def __init__(self, params):
        self.params = dict(params)
        self.model = Quadrotor(**self.params)
        self.u = [0.0] * len(PLANT_INPUTS)
        self.time = 0.0

    def reinitialize(self, params):
        self.__init__(params)

    def set_inputs(self, u):
        self.u = [float(v) for v in u]

    def outputs(self):
        return self.model.outputs(self.time, self.u)

    def step(self, h):
        self.model.advance(self.time, self.u, h)
        self.time += h

    def snapshot(self):
        return self.model.get_state(), self.time

    def restore(self, snap):
        self.model.set_state(snap[0])
        self.time = snap[1]

    def release(self, snap):
        pass

    def close(self):
        pass


START_NAMES = ("x0", "y0", "z0", "phi0", "theta0", "psi0")
#: The state each start value sets.
START_STATE = (0, 1, 2, 6, 7, 8)


@dataclass
class Jacobian:
    """x_{k+1} ≈ x1' + A·(x_k − x1) + B·(u_k − u0) around the state ``x1`` (12) reached after
    the pre-steps, for one step of ``h`` (s). ``A`` (12, 12), ``B`` (12, 10) in the contract
    order (STATE, plant inputs). ``cond``: condition number of the state perturbations used;
    ``residual``: largest relative misfit of the least-squares fit of A."""

    A: np.ndarray
    B: np.ndarray
    x1: np.ndarray
    u0: np.ndarray
    h: float
    cond: float
    residual: float


def blackbox_jacobian(instance, start: dict, pre_inputs: Sequence[Sequence[float]],
                      u0: Sequence[float], h: float, dx: float = 1e-5,
                      du: float = 1e-4) -> Jacobian:
    """Discrete-time Jacobian of one step of a plant seen only through its FMI-like interface.

    ``instance``: an initialized :class:`FmuInstance` (or the Python stand-in) with the plant's
    10 inputs and its 12 outputs (= the full state), which supports snapshot/restore and
    ``reinitialize(params)``. ``start``: its start parameters; ``pre_inputs``: one input vector
    (10) per pre-step (at least one) taking it from the start to the base point x1 (with
    velocities and rates if the inputs accelerate it); ``u0``: the input (10) at the base point.

    How every state direction is reached without writing the state: the outputs are the
    state, so perturbed states need only be *produced* and then *read*. Velocity/rate
    directions come from perturbing one input of the last pre-step by ±du (scaled per input),
    position/angle directions from the start values x0 … psi0 ± dx (fmi2Reset and a new
    initialization, then the same pre-steps). Each perturbed state is read, snapshotted and
    stepped once with u0; A solves A·ΔX = ΔY in least squares over the ± pair differences
    (central differences, so second-order terms cancel). B comes from ±du on u0 at x1.
    """
    if not pre_inputs:
        raise ValueError("at least one pre-step is needed to reach the base point")
    u0 = np.asarray(u0, dtype=float)
    nu = u0.size

    def run_pre(inst):
        for k, u in enumerate(pre_inputs):
            if k == len(pre_inputs) - 1:
                snap_last = inst.snapshot()
            inst.set_inputs(u)
            inst.step(h)
        return snap_last

    def step_from(inst, snap, u):
        inst.restore(snap)
        inst.set_inputs(u)
        inst.step(h)
        return np.array(inst.outputs(), dtype=float)

    instance.reinitialize(start)
    snap0 = run_pre(instance)
    x1 = np.array(instance.outputs(), dtype=float)
    snap1 = instance.snapshot()
    n = x1.size
    dus = du * np.maximum(1.0, np.abs(u0))
    B = np.empty((n, nu))
    for j in range(nu):
        e = np.zeros(nu)
        e[j] = dus[j]
        B[:, j] = (step_from(instance, snap1, u0 + e) - step_from(instance, snap1, u0 - e)) \
            / (2 * dus[j])
    dX, dY = [], []
    # velocity and rate directions: perturb one input of the last pre-step
    u_last = np.asarray(pre_inputs[-1], dtype=float)
    for j in range(nu):
        size = dx / max(float(np.linalg.norm(B[:, j])), 1e-300)
        pair = []
        for sign in (1.0, -1.0):
            e = np.zeros(nu)
            e[j] = sign * size
            xp = step_from(instance, snap0, u_last + e)
            s = instance.snapshot()
            yp = step_from(instance, s, u0)
            instance.release(s)
            pair.append((xp, yp))
        dX.append(pair[0][0] - pair[1][0])
        dY.append(pair[0][1] - pair[1][1])
    for s in (snap0, snap1):
        instance.release(s)
    # position and angle directions: the start values
    for name in START_NAMES:
        pair = []
        for sign in (1.0, -1.0):
            instance.reinitialize({**start, name: start[name] + sign * dx})
            snap_a = run_pre(instance)
            instance.release(snap_a)
            xp = np.array(instance.outputs(), dtype=float)
            instance.set_inputs(u0)
            instance.step(h)
            pair.append((xp, np.array(instance.outputs(), dtype=float)))
        dX.append(pair[0][0] - pair[1][0])
        dY.append(pair[0][1] - pair[1][1])
    DX, DY = np.column_stack(dX), np.column_stack(dY)
    scale = np.linalg.norm(DX, axis=0)
    cond = float(np.linalg.cond(DX / scale))
    At, *_ = np.linalg.lstsq(DX.T, DY.T, rcond=None)
    A = At.T
    residual = float(np.max(np.abs(A @ DX - DY)) / np.max(np.abs(DY)))
    return Jacobian(A, B, x1, u0, h, cond, residual)


def model_jacobian(params: dict, x, u, h: float, dx: float = 1e-6) -> tuple[np.ndarray, ...]:
    """(A, B) of :func:`plant.quadrotor.rk4_step` at state ``x`` (12) and input ``u`` (10) for
    one step ``h`` (s), by central differences of the model function itself."""
    p = _plant_params(params)
    args = (p["m"], p["g"], p["Ixx"], p["Iyy"], p["Izz"], p["d2_mode"] == 1)
    x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)

    def f(xx, uu):
        return np.array(rk4_step(list(xx), list(uu), h, *args))

    A = np.empty((x.size, x.size))
    B = np.empty((x.size, u.size))
    for j in range(x.size):
        e = np.zeros(x.size)
        e[j] = dx * max(1.0, abs(x[j]))
        A[:, j] = (f(x + e, u) - f(x - e, u)) / (2 * e[j])
    for j in range(u.size):
        e = np.zeros(u.size)
        e[j] = dx * max(1.0, abs(u[j]))
        B[:, j] = (f(x, u + e) - f(x, u - e)) / (2 * e[j])
    return A, B


def analytic_discrete(params: dict, x, u, h: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH discretization over ``h`` (s) of ``control.linearize`` of :func:`plant_system` at
    (``x``, ``u``): exp([[A, B], [0, 0]]·h). At an equilibrium with a nilpotent A (hover) this
    equals the Jacobian of the plant's RK4 step exactly."""
    lin = ct.linearize(plant_system(params), np.asarray(x, float), np.asarray(u, float),
                       eps=1e-8)
    n, m = lin.B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = lin.A, lin.B
    E = expm(M * h)
    return E[:n, :n], E[:n, n:]


def analytic_rk4(params: dict, x, u, h: float) -> tuple[np.ndarray, np.ndarray]:
    """The exact (A, B) of one RK4 step of ``derivatives`` over ``h`` (s) at (``x``, ``u``),
    by the chain rule through the four stages, each stage's Jacobian from ``control.linearize``
    of :func:`plant_system` (the continuous linearization of plant/, at the stage's point)."""
    sys_ = plant_system(params)
    x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
    n = x.size
    eye = np.eye(n)

    def stage(xs):
        lin = ct.linearize(sys_, xs, u, eps=1e-8)
        return np.asarray(sys_._rhs(0.0, xs, u), dtype=float), lin.A, lin.B

    k1, A1, B1 = stage(x)
    k2, A2, B2 = stage(x + 0.5 * h * k1)
    k3, A3, B3 = stage(x + 0.5 * h * k2)
    _, A4, B4 = stage(x + h * k3)
    D1, E1 = A1, B1
    D2, E2 = A2 @ (eye + 0.5 * h * D1), A2 @ (0.5 * h * E1) + B2
    D3, E3 = A3 @ (eye + 0.5 * h * D2), A3 @ (0.5 * h * E2) + B3
    D4, E4 = A4 @ (eye + h * D3), A4 @ (h * E3) + B4
    return (eye + h / 6 * (D1 + 2 * D2 + 2 * D3 + D4), h / 6 * (E1 + 2 * E2 + 2 * E3 + E4))


def relative_error(J, ref, identity: bool = False) -> float:
    """max|J − ref| / max|ref − I| (``identity``) or / max|ref|: the error relative to the
    part of the matrix that a step actually changes."""
    J, ref = np.asarray(J), np.asarray(ref)
    base = ref - np.eye(ref.shape[0]) if identity else ref
    return float(np.max(np.abs(J - ref)) / np.max(np.abs(base)))


@dataclass
class JacobianCase:
    """One base point of the FMU Jacobian check. ``err_A``/``err_B``: against
    :func:`analytic_rk4` (see :func:`relative_error`); ``err_*_zoh``: against the ZOH of the
    continuous linearization at the base point; ``err_*_fd``: against central differences of
    plant/'s ``rk4_step`` (:func:`model_jacobian`)."""

    name: str
    source: str
    jac: Jacobian
    err_A: float
    err_B: float
    err_A_zoh: float
    err_B_zoh: float
    err_A_fd: float
    err_B_fd: float


def jacobian_cases(instance_factory, h: float = 1e-3, source: str = "fmu") -> list[JacobianCase]:
    """The two base points of the check, through ``instance_factory(start) -> instance``:

    * ``hover``: Θ = (0, 0, π/3), at rest, U1 = m·g (2 pre-steps at hover);
    * ``moving``: from Θ0 = (0.2, 0.2, 0.5), 20 pre-steps of 1 ms with torques, d1 and 2 %
      extra thrust, reaching rates of ~0.2 rad/s and velocities of ~0.1 m/s; then inputs with
      torques and d2 (the Coriolis terms and the angle couplings are all active).

    At hover A is nilpotent, so the RK4 Jacobian equals the ZOH of (A, B) exactly; at the
    moving point the two differ by O(h).
    """
    p = _plant_params()
    mg = p["m"] * p["g"]
    hover_u = [mg] + [0.0] * 9
    hover = {"x0": 0.0, "y0": 0.0, "z0": 1.5, "phi0": 0.0, "theta0": 0.0, "psi0": PSI_HOVER}
    moving = {"x0": 0.3, "y0": -0.2, "z0": 1.5, "phi0": 0.2, "theta0": 0.2, "psi0": 0.5}
    kick = [mg * 1.02, 0.04, -0.03, 0.05, 0.05, -0.04, 0.03, 0.0, 0.0, 0.0]
    moving_u = [mg, 0.01, -0.02, 0.01, 0.0, 0.0, 0.0, 0.1, 0.0, -0.1]
    out = []
    inst = instance_factory(hover)
    try:
        for name, start, pre, u0 in (("hover", hover, [hover_u] * 2, hover_u),
                                     ("moving", moving, [kick] * 20, moving_u)):
            jac = blackbox_jacobian(inst, start, pre, u0, h)
            Aa, Ba = analytic_rk4({}, jac.x1, jac.u0, h)
            Az, Bz = analytic_discrete({}, jac.x1, jac.u0, h)
            Am, Bm = model_jacobian({}, jac.x1, jac.u0, h)
            out.append(JacobianCase(name, source, jac,
                                    relative_error(jac.A, Aa, True), relative_error(jac.B, Ba),
                                    relative_error(jac.A, Az, True), relative_error(jac.B, Bz),
                                    relative_error(jac.A, Am, True), relative_error(jac.B, Bm)))
    finally:
        inst.close()
    return out


def fmu_jacobian_cases(fmu_path, h: float = 1e-3) -> list[JacobianCase]:
    """:func:`jacobian_cases` through a plant FMU (ours or any with the plant's contract that
    supports fmi2Get/SetFMUstate)."""
    def factory(start):
        return FmuInstance(fmu_path, start, inputs=PLANT_INPUTS, outputs=STATE,
                           instance_name="jacobian")
    return jacobian_cases(factory, h, "fmu")


def python_jacobian_cases(h: float = 1e-3) -> list[JacobianCase]:
    """:func:`jacobian_cases` through the Python plant (the same black-box procedure)."""
    return jacobian_cases(lambda start: _PyPlantInstance(start), h, "python")


# -- the whole analysis -----------------------------------------------------------------------
@dataclass
class StepCase:
    """One linear-vs-nonlinear step comparison. ``kind``: ``filtered`` (reference step through
    the command filter) or ``initial`` (initial attitude error). ``prediction``: which linear
    model (``sampled`` at the run's step or ``continuous``). Times in s, angles in rad."""

    kind: str
    variation: str
    axis: int
    h: float
    backend: str
    prediction: str
    t: np.ndarray
    y: np.ndarray
    y_lin: np.ndarray
    nonlinear: StepMetrics
    linear: StepMetrics

    @property
    def rise_error(self) -> float:
        """(t_r,nonlinear − t_r,linear)/t_r,linear."""
        return (self.nonlinear.rise - self.linear.rise) / self.linear.rise

    @property
    def overshoot_error(self) -> float:
        """Overshoot difference in percentage points of the step."""
        return self.nonlinear.overshoot - self.linear.overshoot


@dataclass
class ReachingCase:
    """The reaching law against the linear part: an initial error of 0.05 rad on ``axis``.
    ``t`` (s), responses (rad) of the linear prediction, the loop with k1 = k2 = k3 = 0 and
    with the paper's gains; ``settle``: their 2 % convergence times (s)."""

    axis: int
    h: float
    backend: str
    kind: str
    t: np.ndarray
    y_lin: np.ndarray
    y_k0: np.ndarray
    y_paper: np.ndarray
    settle: dict[str, float]
    rise: dict[str, float]


@dataclass
class Linearization:
    """Everything ``quadtrack linearize`` reports (see :func:`analyze`)."""

    attitude: dict[tuple[str, str], AttitudeAnalysis]
    sampled: dict[str, ct.StateSpace]
    steps: list[StepCase]
    reaching: list[ReachingCase]
    position: PositionAnalysis
    jacobian: list[JacobianCase]
    backend: str
    notes: list[str]
    h: float
    h_fine: float


def _fmus_present(fmu_dir) -> bool:
    if fmu_dir is None:
        return False
    d = Path(fmu_dir)
    return (d / "QuadrotorPlant.fmu").is_file() and (d / "STSMAttitudeController.fmu").is_file()


def analyze(fmu_dir=DEFAULT_FMU_DIR, h: float = 1e-3, h_fine: float = 1e-4,
            axes: Sequence[int] = (0, 1, 2), fine_axes: Sequence[int] = (1,),
            require_fmus: bool = False) -> Linearization:
    """Run every check. ``fmu_dir``: where QuadrotorPlant.fmu and STSMAttitudeController.fmu
    are (None or missing: the Python models run the loop, and the Jacobian procedure runs on
    the Python plant; ``require_fmus`` makes that an error). ``h``: the co-simulation step (s)
    of the step runs; ``h_fine``: the smaller step at which the continuous prediction is
    compared; ``axes``/``fine_axes``: which axes are stepped at ``h``/``h_fine``."""
    notes = []
    use_fmu = _fmus_present(fmu_dir)
    if not use_fmu:
        if require_fmus:
            raise FileNotFoundError(f"no QuadrotorPlant.fmu / STSMAttitudeController.fmu in "
                                    f"{fmu_dir}")
        where = "not used" if fmu_dir is None else f"not found in {fmu_dir}"
        notes.append(f"FMUs {where}: the step runs used the Python models in the same loop, "
                     "and the Jacobian procedure ran on the Python plant.")
    run_dir = Path(fmu_dir) if use_fmu else None
    backend = "FMU" if use_fmu else "Python"
    hover, ground = hover_point(), ground_point()
    attitude = {(pt.name, v): analyze_attitude(pt, s)
                for pt in (hover, ground) for v, s in INERTIA_SCALES.items()}
    sampled = {v: linearize_sampled(h, hover, s) for v, s in INERTIA_SCALES.items()}
    steps = []
    for v, s in INERTIA_SCALES.items():
        for kind, duration in (("filtered", 2.0), ("initial", 3.0)):
            filt = kind == "filtered"
            for step, prediction, which in ((h, "sampled", axes), (h_fine, "continuous",
                                                                   fine_axes)):
                for ax in which:
                    run = attitude_step_run(ax, filtered=filt, duration=duration, h=step,
                                            scale=s, fmu_dir=run_dir)
                    t, y = run.response()
                    model = sampled[v] if prediction == "sampled" else attitude["hover", v].closed
                    y_lin = linear_step(model, ax, STEP_AMPLITUDE, t, filt)
                    steps.append(StepCase(kind, v, ax, step, backend, prediction, t, y, y_lin,
                                          step_metrics(t, y, STEP_AMPLITUDE),
                                          step_metrics(t, y_lin, STEP_AMPLITUDE)))
    reaching = []
    for kind, duration in (("initial", 3.0), ("filtered", 2.0)):
        filt = kind == "filtered"
        for ax in axes:
            r0 = attitude_step_run(ax, filtered=filt, duration=duration, h=h, fmu_dir=run_dir)
            r1 = attitude_step_run(ax, filtered=filt, duration=duration, h=h, fmu_dir=run_dir,
                                   linear=False)
            t, y0 = r0.response()
            _, y1 = r1.response()
            y_lin = linear_step(attitude["hover", "nominal"].closed, ax, STEP_AMPLITUDE, t, filt)
            ys = {"linear": y_lin, "k1=k2=k3=0": y0, "paper gains": y1}
            mets = {k: step_metrics(t, y, STEP_AMPLITUDE) for k, y in ys.items()}
            reaching.append(ReachingCase(ax, h, backend, kind, t, y_lin, y0, y1,
                                         {k: m.settle for k, m in mets.items()},
                                         {k: m.rise for k, m in mets.items()}))
    position = analyze_position(ground.rel)
    if use_fmu:
        jac = fmu_jacobian_cases(Path(fmu_dir) / "QuadrotorPlant.fmu", h)
    else:
        jac = python_jacobian_cases(h)
    if position.ispassive is None:
        notes.append("control.ispassive was skipped: cvxopt is not installed (the KYP "
                     "certificate with the paper's storage function does not need it).")
    return Linearization(attitude, sampled, steps, reaching, position, jac, backend, notes, h,
                         h_fine)


# -- formatting -------------------------------------------------------------------------------
def _num(v: float, nd: int = 3) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if math.isinf(v):
        return "∞" if v > 0 else "−∞"
    return f"{v:.{nd}f}".replace("-", "−")


def _pole(p: complex, nd: int = 2) -> str:
    if abs(p.imag) <= 1e-3 * max(abs(p), 1.0):
        return _num(p.real, nd)
    sign = "+" if p.imag > 0 else "−"
    return f"{_num(p.real, nd)} {sign} {abs(p.imag):.{nd}f}j"


def _group(values, fmt, tol=1e-2) -> str:
    """Values with repeats shown once as ``v (×n)``."""
    out, counts = [], []
    for v in values:
        for i, w in enumerate(out):
            if abs(v - w) <= tol * max(abs(w), 1.0):
                counts[i] += 1
                break
        else:
            out.append(v)
            counts.append(1)
    return ", ".join(fmt(v) + (f" (×{c})" if c > 1 else "") for v, c in zip(out, counts,
                                                                             strict=True))


def _table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def _gm(v: float, down: bool = False) -> str:
    if down and v == 0.0:
        return "none"
    if math.isinf(v):
        return "∞"
    return f"{v:.3g} ({20 * math.log10(v):.0f} dB)".replace("-", "−")


def attitude_tables(rep: Linearization) -> tuple[str, str]:
    """(poles/damping table, bandwidth/margin table) in Markdown."""
    rows1, rows2 = [], []
    for (pt, v), an in rep.attitude.items():
        for a in an.axes:
            rows1.append([pt, v, AXIS_LABEL[a.axis], _group(a.poles, _pole),
                          _group(a.wn, lambda w: _num(w, 2)), _group(a.zeta, lambda z: _num(z, 3))])
            rows2.append([pt, v, AXIS_LABEL[a.axis], _num(a.bw_ref, 2), _num(a.bw_T, 2),
                          _gm(a.gm_up), _gm(a.gm_down, True), _num(a.pm, 1), _num(a.wgc, 2),
                          _num(a.dm * 1e3, 0), _num(a.ms, 3)])
    t1 = _table(["point", "plant", "axis", "closed-loop poles (1/s)", "ωn (rad/s)", "ζ"], rows1)
    t2 = _table(["point", "plant", "axis", "BW r→Θ (rad/s)", "BW T (rad/s)", "GM ↑", "GM ↓",
                 "PM (°)", "ω_gc (rad/s)", "delay margin (ms)", "Ms"], rows2)
    return t1, t2


def inertia_table(rep: Linearization) -> str:
    """Error poles at hover: predicted (s² + γ(λ+k4)s + γλk4) vs linearized, per variation."""
    rows = []
    for v, s in INERTIA_SCALES.items():
        pred = predicted_error_poles(s)
        got = rep.attitude["hover", v].axes
        lin = [sorted((p for p in a.poles if abs(p.real) < 30), key=lambda p: -p.real)
               for a in got]
        worst = max(abs(lp - pp) / abs(pp) for ax in lin for lp, pp in zip(ax, pred,
                                                                           strict=True))
        rows.append([v, f"{s:g}", f"{1 / s:.4f}", ", ".join(_pole(p, 4) for p in pred),
                     ", ".join(_pole(p, 4) for p in lin[0]), f"{worst:.1e}"])
    return _table(["plant", "J/J0", "γ = J0/J", "predicted error poles", "linearized (roll)",
                   "max rel. diff. (3 axes)"], rows)


def sampled_table(rep: Linearization) -> str:
    """The sampled loop's poles as s = ln(z)/h against the continuous ones (hover)."""
    rows = []
    for v, sd in rep.sampled.items():
        z = np.linalg.eigvals(sd.A)
        s_eq = np.log(z.astype(complex)) / sd.dt
        cont = rep.attitude["hover", v].eig
        rows.append([v, _group(sorted(s_eq, key=lambda p: -p.real), _pole),
                     _group(sorted(cont, key=lambda p: -p.real), _pole)])
    return _table(["plant", f"sampled loop, h = {rep.h:g} s: ln(z)/h", "continuous"], rows)


def step_table(rep: Linearization) -> str:
    rows = []
    for c in rep.steps:
        rows.append([c.kind, c.variation, AXIS_LABEL[AXES[c.axis]], f"{c.h:g}", c.prediction,
                     _num(c.linear.rise * 1e3, 2), _num(c.nonlinear.rise * 1e3, 2),
                     f"{100 * c.rise_error:+.3f} %".replace("-", "−"),
                     _num(c.linear.overshoot, 2), _num(c.nonlinear.overshoot, 2),
                     f"{c.overshoot_error:+.3f}".replace("-", "−"),
                     _num(c.linear.settle, 3), _num(c.nonlinear.settle, 3)])
    return _table(["step", "plant", "axis", "h (s)", "linear model", "t_r lin (ms)",
                   f"t_r {rep.backend} (ms)", "Δt_r", "OS lin (%)", f"OS {rep.backend} (%)",
                   "ΔOS (pp)", "t_s lin (s)", f"t_s {rep.backend} (s)"], rows)


def reaching_table(rep: Linearization) -> str:
    rows = []
    for c in rep.reaching:
        s = c.settle
        rows.append([c.kind, AXIS_LABEL[AXES[c.axis]], _num(s["linear"], 3),
                     _num(s["k1=k2=k3=0"], 3), _num(s["paper gains"], 3),
                     f"{s['k1=k2=k3=0'] / s['paper gains']:.2f}×",
                     _num(c.rise["k1=k2=k3=0"] * 1e3, 1), _num(c.rise["paper gains"] * 1e3, 1)])
    b = rep.backend
    return _table(["step", "axis", "t_s linear prediction (s)", f"t_s linear part, {b} (s)",
                   f"t_s paper gains, {b} (s)", "speed-up", "t_r linear part (ms)",
                   "t_r paper gains (ms)"], rows)


def position_table(rep: Linearization) -> str:
    p = rep.position
    rows = [["radial (along n0)", _group(sorted(p.radial, key=lambda q: -q.real), _pole)],
            ["tangential (t1 and t2)", _group(sorted(p.tangential, key=lambda q: -q.real),
                                              _pole)],
            ["all 9", _group(sorted(p.poles, key=lambda q: -q.real), _pole)]]
    return _table(["subsystem", "poles (1/s)"], rows)


def jacobian_table(rep: Linearization) -> str:
    rows = []
    for c in rep.jacobian:
        x = c.jac.x1
        rows.append([c.name, c.source, f"{np.max(np.abs(x[9:])):.3g}",
                     f"{c.err_A:.1e}", f"{c.err_B:.1e}", f"{c.err_A_fd:.1e}", f"{c.err_B_fd:.1e}",
                     f"{c.err_A_zoh:.1e}", f"{c.err_B_zoh:.1e}", f"{c.jac.cond:.2f}",
                     f"{c.jac.residual:.1e}"])
    return _table(["base point", "plant", "max rate (rad/s)", "err A", "err B",
                   "err A, FD of rk4_step", "err B, FD of rk4_step", "err A, ZOH", "err B, ZOH",
                   "cond ΔX", "LSQ residual"], rows)


# -- figures (matplotlib Figure + Agg canvas; the pyplot backend is never touched) ------------
def _figure(w: float, h: float):
    from matplotlib.figure import Figure

    return Figure(figsize=(w, h), layout="constrained")


def _save(fig, path: Path) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=110)
    return path


VARIATION_STYLE = {"nominal": ("tab:blue", "-"), "heavy": ("tab:orange", "--"),
                   "light": ("tab:purple", "-.")}


def _phase(resp: np.ndarray) -> np.ndarray:
    """Unwrapped phase (rad), shifted by whole turns so that the last (highest-frequency)
    value lies in (−3π/2, π/2]: L rolls off like 1/s there, at −90°."""
    ph = np.unwrap(np.angle(resp))
    return ph - 2 * np.pi * np.round((ph[-1] + np.pi / 2) / (2 * np.pi))


def plot_bode(rep: Linearization, path: Path) -> Path:
    """Bode plots of L_i (loop broken at each torque input): hover for the three plants, and
    the ground point (nominal) dotted; |T| of the nominal loop in grey."""
    fig = _figure(12, 6.5)
    ax = fig.subplots(2, 3, sharex=True)
    w = np.logspace(-1, 3, 800)
    for i, a in enumerate(AXES):
        for v, (col, ls) in VARIATION_STYLE.items():
            L = rep.attitude["hover", v].axes[i].loop
            fr = ct.frequency_response(L, w)
            mag, ph = np.abs(fr.complex.ravel()), _phase(fr.complex.ravel())
            ax[0, i].semilogx(w, 20 * np.log10(mag), color=col, ls=ls, label=f"L, hover, {v}")
            ax[1, i].semilogx(w, np.degrees(ph), color=col, ls=ls)
            r = rep.attitude["hover", v].axes[i]
            ax[0, i].plot([r.wgc], [0.0], "o", color=col, ms=4)
        Lg = rep.attitude["ground", "nominal"].axes[i].loop
        fr = ct.frequency_response(Lg, w)
        ax[0, i].semilogx(w, 20 * np.log10(np.abs(fr.complex.ravel())), "k:", lw=1.5,
                          label="L, ground point, nominal")
        ax[1, i].semilogx(w, np.degrees(_phase(fr.complex.ravel())), "k:", lw=1.5)
        T = ct.feedback(rep.attitude["hover", "nominal"].axes[i].loop, 1)
        frT = ct.frequency_response(T, w)
        ax[0, i].semilogx(w, 20 * np.log10(np.abs(frT.complex.ravel())), color="0.6",
                          label="T = L/(1+L), hover, nominal")
        ax[0, i].axhline(0.0, color="0.3", lw=0.6)
        ax[1, i].axhline(-180.0, color="0.3", lw=0.6)
        ax[0, i].set_title(f"{AXIS_LABEL[a]}: loop broken at {TORQUES[i]}")
        ax[1, i].set_xlabel("ω (rad/s)")
        ax[0, i].set_ylim(-60, 80)
        ax[0, i].grid(True, which="both", alpha=0.3)
        ax[1, i].grid(True, which="both", alpha=0.3)
    ax[0, 0].set_ylabel("|L| (dB)")
    ax[1, 0].set_ylabel("∠L (°)")
    ax[0, 0].legend(fontsize=7, loc="lower left")
    return _save(fig, path)


def plot_pzmap(rep: Linearization, path: Path) -> Path:
    """Closed-loop poles per axis (hover: three plants; ground point) and the poles/zeros of
    the broken loop L_i (nominal, hover)."""
    fig = _figure(12, 4.2)
    ax = fig.subplots(1, 3, sharey=True)
    for i, a in enumerate(AXES):
        for k, (v, (col, _)) in enumerate(VARIATION_STYLE.items()):
            p = rep.attitude["hover", v].axes[i].poles
            ax[i].plot(p.real, p.imag + 0.25 * (k - 1), "x", color=col, ms=8,
                       label=f"closed loop, hover, {v}")
        pg = rep.attitude["ground", "nominal"].axes[i].poles
        ax[i].plot(pg.real, pg.imag - 0.5, "+", color="k", ms=8,
                   label="closed loop, ground point, nominal")
        L = rep.attitude["hover", "nominal"].axes[i].loop
        pl, zl = _minimal_pz(L)
        ax[i].plot(zl.real, zl.imag, "o", mfc="none", color="tab:red",
                   label="zeros of L (hover, nominal)")
        ax[i].plot(pl.real, pl.imag, "s", mfc="none", color="tab:red",
                   label=f"poles of L ({_group(pl, _pole)})")
        ax[i].axvline(0.0, color="0.3", lw=0.6)
        ax[i].axhline(0.0, color="0.3", lw=0.6)
        ax[i].set_xlim(-45, 3)
        ax[i].set_ylim(-1.5, 1.5)
        ax[i].set_title(AXIS_LABEL[a])
        ax[i].set_xlabel("Re s (1/s)")
        ax[i].grid(True, alpha=0.3)
    ax[0].set_ylabel("Im s (1/s)  (markers offset vertically to separate the plants)")
    ax[0].legend(fontsize=7, loc="upper left")
    return _save(fig, path)


def _minimal_pz(L: ct.StateSpace, tol: float = 1e-5) -> tuple[np.ndarray, np.ndarray]:
    """(poles, zeros) of the SISO ``L`` with the pole-zero pairs of its uncontrollable or
    unobservable modes cancelled (closer than ``tol`` relative)."""
    z = [q for q in np.atleast_1d(ct.zeros(L)).astype(complex) if abs(q) < 1e6]
    p = list(np.atleast_1d(ct.poles(L)).astype(complex))
    keep = []
    for q in z:
        d = [abs(q - pp) for pp in p]
        if d and min(d) <= tol * max(abs(q), 1.0):
            p.pop(int(np.argmin(d)))
        else:
            keep.append(q)
    return np.array(p), np.array(keep)


def plot_steps(rep: Linearization, path: Path, axis: int = 1) -> Path:
    """Linear vs nonlinear 0.05 rad steps on ``axis``: rows filtered / initial error, columns
    the three plants; the runs at h and h_fine with their linear predictions."""
    fig = _figure(12, 6.5)
    ax = fig.subplots(2, 3, sharex="row")
    for r, kind in enumerate(("filtered", "initial")):
        for c, v in enumerate(INERTIA_SCALES):
            a = ax[r, c]
            for case in rep.steps:
                if (case.kind, case.variation, case.axis) != (kind, v, axis):
                    continue
                lab = f"h = {case.h:g} s"
                a.plot(case.t, case.y, lw=2.2 if case.prediction == "sampled" else 1.2,
                       alpha=0.6, label=f"{rep.backend} loop, {lab}")
                style = "k--" if case.prediction == "sampled" else "r:"
                name = (f"sampled linearization, {lab}" if case.prediction == "sampled"
                        else "continuous linearization")
                a.plot(case.t, case.y_lin, style, lw=1.3, label=name)
            a.axhline(STEP_AMPLITUDE, color="0.4", lw=0.6)
            a.set_title(f"{kind} step, {v} plant, {AXIS_LABEL[AXES[axis]]}")
            a.set_xlabel("t − t_step (s)")
            a.grid(True, alpha=0.3)
            if kind == "filtered":
                a.set_xlim(0, 0.6)
        ax[r, 0].set_ylabel("Θ − Θ(0) (rad)")
    ax[0, 0].legend(fontsize=7)
    return _save(fig, path)


def plot_reaching(rep: Linearization, path: Path, axis: int = 1) -> Path:
    """The reaching law's effect: initial attitude error of 0.05 rad, linear part alone
    (prediction and k1 = k2 = k3 = 0 loop) vs the paper's gains; response and |e| (log)."""
    case = next(c for c in rep.reaching if c.axis == axis and c.kind == "initial")
    fig = _figure(11, 4.2)
    ax = fig.subplots(1, 2)
    g = STSM_ATTITUDE_CONTROLLER.defaults()
    gains = ", ".join(f"{g[k]:g}" for k in ("k1", "k2", "k3", "k4"))
    series = ((f"{rep.backend} loop, k1 = k2 = k3 = 0", case.y_k0, "tab:blue", "-", 3.0),
              (f"{rep.backend} loop, paper gains k1..k4 = {gains}", case.y_paper, "tab:red", "-",
               1.5),
              ("linear prediction (continuous)", case.y_lin, "k", "--", 1.2))
    for name, y, col, ls, lw in series:
        ax[0].plot(case.t, y, color=col, ls=ls, lw=lw, label=name)
        ax[1].semilogy(case.t, np.maximum(np.abs(STEP_AMPLITUDE - y), 1e-7), color=col, ls=ls,
                       lw=lw)
    band = 0.02 * STEP_AMPLITUDE
    ax[1].axhline(band, color="0.3", lw=0.8)
    for key, col in (("linear", "k"), ("k1=k2=k3=0", "tab:blue"), ("paper gains", "tab:red")):
        ts = case.settle[key]
        if math.isfinite(ts):
            ax[1].axvline(ts, color=col, lw=0.8, ls=":")
    ax[1].text(case.t[-1], band * 1.2, "2 % band", ha="right", fontsize=8)
    ax[0].set_title(f"{AXIS_LABEL[AXES[axis]]}: initial error 0.05 rad, h = {case.h:g} s")
    ax[1].set_title(f"|e| = |Θd − Θ|; 2 % convergence: linear {case.settle['linear']:.2f} s, "
                    f"paper gains {case.settle['paper gains']:.2f} s", fontsize=9)
    for a in ax:
        a.set_xlabel("t (s)")
        a.grid(True, which="both", alpha=0.3)
    ax[0].set_ylabel("Θ − Θ(0) (rad)")
    ax[1].set_ylabel("|e| (rad)")
    ax[1].set_ylim(1e-6, 0.1)
    ax[0].legend(fontsize=8)
    return _save(fig, path)


def plot_position_poles(rep: Linearization, path: Path) -> Path:
    """Poles of the linearized APF&PC loop (ideal attitude) about ρ = ρd."""
    p = rep.position
    fig = _figure(6, 4.2)
    a = fig.subplots()
    a.plot(p.radial.real, p.radial.imag, "x", ms=9, color="tab:blue", label="radial")
    a.plot(p.tangential.real, p.tangential.imag, "+", ms=11, color="tab:green",
           label="tangential (×2)")
    a.axvline(0.0, color="0.3", lw=0.6)
    a.axhline(0.0, color="0.3", lw=0.6)
    a.set_xlabel("Re s (1/s)")
    a.set_ylabel("Im s (1/s)")
    a.set_title("APF&PC loop about ρ = ρd (ideal attitude)")
    a.grid(True, alpha=0.3)
    a.legend(fontsize=8)
    return _save(fig, path)


FIGURES = {"bode": "attitude_bode.png", "pzmap": "attitude_pzmap.png",
           "steps": "step_linear_vs_nonlinear.png", "reaching": "reaching_law.png",
           "position": "position_poles.png"}


def write_figures(rep: Linearization, outdir) -> dict[str, Path]:
    """Write the PNGs of :data:`FIGURES` into ``outdir``; returns name -> path."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    return {"bode": plot_bode(rep, outdir / FIGURES["bode"]),
            "pzmap": plot_pzmap(rep, outdir / FIGURES["pzmap"]),
            "steps": plot_steps(rep, outdir / FIGURES["steps"]),
            "reaching": plot_reaching(rep, outdir / FIGURES["reaching"]),
            "position": plot_position_poles(rep, outdir / FIGURES["position"])}


# -- Markdown, CLI and the report hook --------------------------------------------------------
TITLE = "Linearized inner-loop checks"


def markdown(rep: Linearization, link_prefix: str = "") -> str:
    """The Markdown section (without its title); images linked as ``link_prefix + file``."""
    d = STSM_ATTITUDE_CONTROLLER.defaults()
    t1, t2 = attitude_tables(rep)
    pa = rep.position
    n_ok = sum(1 for c in rep.steps if abs(c.rise_error) <= 0.05
               and abs(c.overshoot_error) <= 5.0)
    def worst(kind):
        cases = [abs(c.rise_error) for c in rep.steps if c.prediction == kind]
        return 100 * max(cases) if cases else math.nan

    reach = next(c for c in rep.reaching if c.kind == "initial")
    pas = ("passive (control.ispassive)" if pa.ispassive else "NOT passive (control.ispassive)"
           ) if pa.ispassive is not None else pa.ispassive_note
    jac_ok = all(c.err_A <= 1e-5 and c.err_B <= 1e-5 for c in rep.jacobian)
    min_dm = min(a.dm for an in rep.attitude.values() for a in an.axes)

    def img(key, alt):
        return f"![{alt}]({link_prefix}{FIGURES[key]})"

    parts = [
        f"Generated by `quadtrack linearize` (python-control {ct.__version__}); step runs "
        f"through the {rep.backend} blocks. The attitude subsystem is the plant's rotational "
        f"dynamics with the linear part of the STSM (command filter ωn = {d['filter_wn']:g} "
        f"rad/s, ζ = {d['filter_zeta']:g}; λ = {d['lam']:g}, k4 = {d['k4']:g}; k1 = k2 = k3 = 0), "
        "linearized with `control.linearize` from `control.nlsys` systems that call the model "
        "code. Points: **hover** (Θ = (0, 0, π/3)) and the **ground** scenario's tracked state "
        "at t = 10 s; plants: nominal and ±30 % m, I (the controller keeps J0).",
        "",
        "### Closed-loop poles per axis",
        "",
        t1,
        "",
        f"Largest distance between an eigenvalue of the full 12-state loop and the per-axis "
        f"blocks: {max(a.coupling for a in rep.attitude.values()):.1e} 1/s (the axes are "
        "decoupled to that accuracy). With J0 = J the controller cancels J and C exactly, so "
        "the poles are −k4, −λ and the filter's −ωn (×2) at every operating point.",
        "",
        "### Bandwidth and margins (loop broken at the torque input)",
        "",
        t2,
        "",
        "GM ↑/↓: the gain factors above/below 1 at which the loop goes unstable. None above. "
        "At hover L_i = γ((λ + k4)s + λk4)/s² (a zero at −λk4/(λ + k4) = "
        f"−{d['lam'] * d['k4'] / (d['lam'] + d['k4']):.2f} 1/s, a double "
        "pole at 0), stable for every gain > 0. At the ground point the weak coupling through "
        "C(Θ, Θ̇) and the other two closed axes moves the double pole to a pair within 0.08 1/s "
        "of the origin, so L(0) can be finite and negative: the ↓ values are the DC gain "
        "reductions that would destabilise the loop. Ms = max|1/(1 + L)|. The smallest delay "
        f"margin, {1e3 * min_dm:.0f} ms, is {min_dm / rep.h:.0f}× the {1e3 * rep.h:g} ms "
        "communication step.",
        "",
        img("bode", "Bode plots of the broken attitude loops"),
        "",
        img("pzmap", "Closed-loop poles and zeros of L per axis"),
        "",
        "### ±30 % inertia",
        "",
        inertia_table(rep),
        "",
        "### The sampled loop",
        "",
        f"The co-simulation loop itself (STSM outputs at t_k held over the step by the plant's "
        f"RK4, then the STSM advances) linearized as a discrete-time `nlsys` at h = {rep.h:g} s "
        "(hover):",
        "",
        sampled_table(rep),
        "",
        "### Linear prediction vs the nonlinear loop (0.05 rad steps)",
        "",
        "*filtered*: the raw reference steps after the loop has rested, through the command "
        "filter; *initial*: the reference is there from t = 0, so the filter starts on it and "
        "the step is an initial attitude error. Rise time 10–90 %, overshoot in % of the step "
        "(ΔOS in percentage points), settling ±2 %.",
        "",
        step_table(rep),
        "",
        f"{n_ok} of {len(rep.steps)} comparisons agree within 5 % in rise time and 5 points "
        f"of overshoot. Against the sampled linearization at h = {rep.h:g} s the largest "
        f"rise-time difference is {worst('sampled'):.1e} %; against the continuous "
        f"one at h = {rep.h_fine:g} s it is {worst('continuous'):.2f} %. At "
        f"h = {rep.h:g} s the filtered steps overshoot more than the continuous model says: "
        "the feedforward Θ̈f(t_k) is held over the step while the filter's acceleration falls "
        "fast after a raw step, which the sampled linearization reproduces and which shrinks "
        "∝ h.",
        "",
        img("steps", "Linear vs nonlinear steps"),
        "",
        "### What the reaching law buys",
        "",
        reaching_table(rep),
        "",
        "*initial*: from an initial error the linear part converges with its slow pole "
        f"−k4 = "
        f"−{d['k4']:g} 1/s (2 % in {reach.settle['linear']:.2f} s); the paper's switching gains "
        f"drive s to 0 in finite time, after which e decays with −λ: "
        f"{reach.settle['paper gains']:.2f} s, "
        f"{reach.settle['k1=k2=k3=0'] / reach.settle['paper gains']:.1f}× faster. *filtered*: "
        f"at h = {rep.h:g} s the switching terms also remove the overshoot the sampled "
        "feedforward causes (above); the loop then settles as the continuous linear model "
        "predicts.",
        "",
        img("reaching", "Reaching law vs the linear part"),
        "",
        "### Position loop (APF&PC, ideal attitude) about ρ = ρd",
        "",
        position_table(rep),
        "",
        f"Two poles are 0 (|λ| ≤ {np.max(np.abs(pa.neutral)):.0e}): the tangential drift along "
        "the sphere ρ = ρd, every point of which is an equilibrium (the field is radial, "
        f"J'(ρd) = 0); their eigenvectors are tangential positions (off-plane part "
        f"{pa.neutral_tangent:.0e}). All other poles are in the left half-plane. Drive "
        f"system u → e_v (eq. 19): the KYP conditions with P = CᵀC (storage ½|e_v|²) hold, "
        f"max eig(AᵀP + PA) = {pa.kyp_lyapunov:.1e}, max|PB − Cᵀ| = {pa.kyp_coupling:.1e}; "
        f"passivity LMI: {pas}.",
        "",
        img("position", "Position loop poles"),
        "",
        "### The plant FMU's Jacobian through FMI",
        "",
        jacobian_table(rep),
        "",
        "x_{k+1} = A·x_k + B·u_k over one step of h = "
        f"{rep.h:g} s, built through FMI only (get/set FMU state, inputs and start values "
        "perturbed, the state read from the outputs) and compared with the analytic "
        "linearization of plant/: `control.linearize` of `derivatives` at the four RK4 stages, "
        "chained. Errors are max|ΔA|/max|A − I| and max|ΔB|/max|B|; "
        f"{'all within' if jac_ok else 'NOT all within'} 1e-5. The ZOH of the continuous "
        "linearization is exact at hover (A nilpotent) and O(h) off at the moving point.",
    ]
    if rep.notes:
        parts += ["", "Notes: " + " ".join(rep.notes)]
    return "\n".join(parts) + "\n"


def report_section(outdir, fmu_dir=DEFAULT_FMU_DIR, link_prefix: str | None = None,
                   rep: Linearization | None = None) -> tuple[str, str]:
    """(title, Markdown) of the linearization section for the report.

    Runs :func:`analyze` (unless ``rep`` is given; FMUs from ``fmu_dir`` when they are there)
    and writes its PNGs into ``outdir``. The Markdown links them as ``link_prefix + file``;
    the default ``"<outdir name>/"`` fits a report in the parent of ``outdir`` (``quadtrack
    reproduce`` writes ``out/report.md`` and passes ``out/linearize``); pass ``""`` for a
    document inside ``outdir``. The section's own headings are ``###``.
    """
    rep = rep or analyze(fmu_dir)
    write_figures(rep, outdir)
    prefix = f"{Path(outdir).name}/" if link_prefix is None else link_prefix
    return TITLE, markdown(rep, prefix)


def main(argv=None) -> int:
    """``quadtrack linearize``: print the tables, write the PNGs and ``linearize.md``."""
    ap = argparse.ArgumentParser(prog="quadtrack linearize", description=__doc__.split("\n")[0])
    ap.add_argument("-o", "--out", "--outdir", dest="outdir", type=Path, default=DEFAULT_OUTDIR,
                    help=f"output directory (default {DEFAULT_OUTDIR.relative_to(ROOT)})")
    ap.add_argument("--fmu-dir", type=Path, default=DEFAULT_FMU_DIR,
                    help="directory with QuadrotorPlant.fmu and STSMAttitudeController.fmu")
    ap.add_argument("--no-fmu", action="store_true", help="use the Python models only")
    ap.add_argument("--step", type=float, default=1e-3, help="co-simulation step, s")
    ap.add_argument("--fine-step", type=float, default=1e-4,
                    help="step of the runs compared with the continuous linearization, s")
    ap.add_argument("--quick", action="store_true",
                    help="step runs on the pitch axis only, no fine-step runs")
    args = ap.parse_args(argv)
    if not (args.step > 0 and args.fine_step > 0):
        ap.error("steps must be positive")
    fmu_dir = None if args.no_fmu else args.fmu_dir
    axes, fine = ((1,), ()) if args.quick else ((0, 1, 2), (1,))
    try:
        rep = analyze(fmu_dir, h=args.step, h_fine=args.fine_step, axes=axes, fine_axes=fine)
    except Exception as exc:  # report any failure of the analysis plainly
        print(f"error: {exc}", file=sys.stderr)
        return 1
    title, md = report_section(args.outdir, fmu_dir, link_prefix="", rep=rep)
    path = Path(args.outdir) / "linearize.md"
    path.write_text(f"## {title}\n\n{md}")
    print(f"## {title}\n")
    print("\n\n".join(p for p in md.split("\n\n") if not p.startswith("![")))
    print(f"\nwrote {path} and {len(FIGURES)} PNGs to {args.outdir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
