"""The attitude (inner) loop: linearization, margins at the torque input, and the nonlinear
step runs through the plant and STSM FMUs (a two-component System in the master's
:class:`~quadtrack.orchestration.cosim.Cosimulation`) or the Python models, with step metrics."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import control as ct
import numpy as np

from quadtrack.contract.signals import ATTITUDE_REFERENCE, ATTITUDE_STATE, STATE
from quadtrack.controllers.stsm import STSM, STSM_ATTITUDE_CONTROLLER
from quadtrack.plant.quadrotor import QUADROTOR_PLANT, Quadrotor

from .systems import (
    AXES,
    CTRL,
    PLANT,
    PLANT_INPUTS,
    PSI_HOVER,
    STEP_AMPLITUDE,
    TORQUES,
    AttitudePoint,
    _plant_params,
    _stsm_params,
    attitude_loop,
    hover_point,
    sampled_attitude_loop,
)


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


def two_component_system(fmu_dir, plant_params: dict, stsm_params: dict):
    """The plant and STSM FMUs of ``fmu_dir`` as a :class:`~quadtrack.orchestration.cosim.System`
    (components ``plant`` and ``stsm``) wired by name (orchestration/catalog/systems.py): the STSM
    reads the attitude state, the plant the torques; U1, the disturbances and the attitude
    reference are unconnected inputs with the start values in the parameter dicts."""
    from quadtrack.orchestration.catalog import connections_by_name
    from quadtrack.orchestration.cosim import System
    from quadtrack.orchestration.cosim.ssp import ComponentDesc, SystemDesc

    fmu_dir = Path(fmu_dir)
    names = {QUADROTOR_PLANT.name: PLANT, STSM_ATTITUDE_CONTROLLER.name: CTRL}
    conns = [(names[a], o, names[b], i)
             for a, o, b, i in connections_by_name([QUADROTOR_PLANT, STSM_ATTITUDE_CONTROLLER])]
    comps = [ComponentDesc(PLANT, fmu_dir / f"{QUADROTOR_PLANT.name}.fmu", dict(plant_params)),
             ComponentDesc(CTRL, fmu_dir / f"{STSM_ATTITUDE_CONTROLLER.name}.fmu",
                           dict(stsm_params))]
    return System(SystemDesc("attitude_loop", None, comps, conns))


class _ModelLoop:
    """The plant and STSM Python models stepped with
    :class:`~quadtrack.orchestration.cosim.Cosimulation`'s outside interface (``exchange``,
    ``values``, ``column_index``, ``advance``) in the same Gauss-Seidel order, so
    :func:`attitude_step_run` has one loop for both backends."""

    def __init__(self, plant_params, stsm_params, u1: float, ref, h: float):
        self.plant, self.ctrl, self.h = Quadrotor(**plant_params), STSM(**stsm_params), h
        self.u_plant = [u1] + [0.0] * (len(PLANT_INPUTS) - 1)
        self.ref = list(ref)
        self.names = [*STATE, *TORQUES]
        self.y = np.zeros(len(self.names))

    def column_index(self, names):
        return np.array([self.names.index(n) for n in names], dtype=np.intp)

    def values(self):
        return self.y

    def exchange(self, inputs=None):
        for key, value in (inputs or {}).items():
            self.ref[ATTITUDE_REFERENCE.index(key.partition(".")[2])] = value
        x = list(self.plant.outputs(0.0, self.u_plant))[:len(STATE)]  # not U*_applied
        self.u_ctrl = [*x[6:12], *self.ref]
        tau = list(self.ctrl.outputs(0.0, self.u_ctrl))
        self.y[:] = [*x, *tau]
        self.u_plant[1:4] = tau

    def advance(self):
        self.plant.advance(0.0, self.u_plant, self.h)
        self.ctrl.advance(0.0, self.u_ctrl, self.h)

    def close(self):
        pass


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
    Gauss-Seidel order as :mod:`quadtrack.orchestration.cosim.inprocess` and the co-simulation
    master: at t_k the plant's outputs feed the controller, the controller's torques (direct
    feedthrough) feed the plant, then both advance over [t_k, t_k + h]. U1 = m·g holds the altitude;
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
    base = np.array([0.0, 0.0, psi])
    stepped = base.copy()
    stepped[axis] += amplitude
    u1 = pp["m"] * pp["g"]
    first_ref = base if filtered else stepped
    if fmu_dir is None:
        loop, backend = _ModelLoop(pp, sp, u1, first_ref, h), "python"
    else:
        from quadtrack.orchestration.cosim import Cosimulation

        plant_start = {k: pp[k] for k in QUADROTOR_PLANT.parameter_names}
        plant_start[PLANT_INPUTS[0]] = u1
        ref_start = dict(zip(ATTITUDE_REFERENCE, first_ref, strict=True))
        system = two_component_system(fmu_dir, plant_start, {**sp, **ref_start})
        loop, backend = Cosimulation(system, h), "fmu"
    n = int(round(duration / h)) + int(round(t_step / h))
    ts, th, tq, rf = (np.empty(n + 1), np.empty((n + 1, 3)), np.empty((n + 1, 3)),
                      np.empty((n + 1, 3)))
    at_theta, at_tau = loop.column_index(STATE[6:9]), loop.column_index(TORQUES)
    ref, change = first_ref, None
    try:
        for k in range(n + 1):
            t = k * h
            if filtered and ref is base and t >= t_step - 1e-12:
                ref = stepped
                change = {f"{CTRL}.{n}": v
                          for n, v in zip(ATTITUDE_REFERENCE, ref, strict=True)}
            loop.exchange(change)
            change = None
            y = loop.values()
            ts[k], th[k], tq[k], rf[k] = t, y[at_theta], y[at_tau], ref
            if k == n:
                break
            loop.advance()
    finally:
        loop.close()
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
