"""The plant's discrete-time Jacobian of one communication step through FMI only (a
one-component System in :class:`~quadtrack.orchestration.cosim.Cosimulation`, snapshot/restore),
compared with the analytic and model Jacobians."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import control as ct
import numpy as np
from scipy.linalg import expm

from quadtrack.contract.signals import STATE
from quadtrack.plant.quadrotor import Quadrotor, rk4_step

from .systems import PLANT, PLANT_INPUTS, PSI_HOVER, _plant_params, plant_system


# -- the plant FMU's discrete-time Jacobian ---------------------------------------------------
class _PythonPlant:
    """The Python plant behind the part of :class:`~quadtrack.orchestration.cosim.Cosimulation`'s
    interface :func:`blackbox_jacobian` uses (what a one-FMU system gives)."""

    def __init__(self, params, h: float):
        self.h = h
        self.reinitialize({f"{PLANT}.{k}": v for k, v in params.items()})

    def reinitialize(self, params):
        self.model = Quadrotor(**{k.partition(".")[2]: v for k, v in params.items()})
        self.u = [0.0] * len(PLANT_INPUTS)

    def exchange(self, inputs):
        self.u = [float(inputs[f"{PLANT}.{n}"]) for n in PLANT_INPUTS]

    def advance(self):
        self.model.advance(0.0, self.u, self.h)

    def outputs(self, names=None):  # the states: the plant's first outputs
        return np.array(self.model.outputs(0.0, self.u)[:len(STATE)], dtype=float)

    def snapshot(self):
        return self.model.get_state()

    def restore(self, snap):
        self.model.set_state(snap)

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

    ``instance``: a :class:`~quadtrack.orchestration.cosim.Cosimulation` of a one-component system,
    the plant named ``plant`` (or the Python stand-in) with the plant's 10 inputs and its 12
    outputs (= the full state), stepped at ``h``; it supports snapshot/restore and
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
    probe = _Probe(instance, pre_inputs)
    probe.reinit(start)
    snap0 = probe.run_pre()
    x1 = probe.state()
    snap1 = instance.snapshot()
    try:
        dus = du * np.maximum(1.0, np.abs(u0))
        B = np.column_stack([(probe.step_from(snap1, u0 + e) - probe.step_from(snap1, u0 - e))
                             / (2 * dus[j]) for j, e in enumerate(np.diag(dus))])
        dX, dY = _rate_directions(probe, snap0, np.asarray(pre_inputs[-1], float), u0, B, dx)
    finally:
        for s in (snap0, snap1):
            instance.release(s)
    for x, y in _start_directions(probe, start, u0, dx):
        dX.append(x)
        dY.append(y)
    DX, DY = np.column_stack(dX), np.column_stack(dY)
    cond = float(np.linalg.cond(DX / np.linalg.norm(DX, axis=0)))
    At, *_ = np.linalg.lstsq(DX.T, DY.T, rcond=None)
    A = At.T
    residual = float(np.max(np.abs(A @ DX - DY)) / np.max(np.abs(DY)))
    return Jacobian(A, B, x1, u0, h, cond, residual)


class _Probe:
    """The plant seen through FMI, one step at a time: inputs (10) in, state (12) out."""

    def __init__(self, instance, pre_inputs):
        self.inst, self.pre = instance, pre_inputs
        self.keys = [f"{PLANT}.{n}" for n in PLANT_INPUTS]

    def step(self, u) -> None:
        self.inst.exchange(dict(zip(self.keys, u, strict=True)))
        self.inst.advance()

    def state(self) -> np.ndarray:
        return np.array(self.inst.outputs(STATE), dtype=float)

    def reinit(self, values: dict) -> None:
        """fmi2Reset and a new initialization with the start ``values``."""
        self.inst.reinitialize({f"{PLANT}.{k}": v for k, v in values.items()})

    def run_pre(self):
        """The pre-steps from the start; the snapshot taken before the last one."""
        for k, u in enumerate(self.pre):
            if k == len(self.pre) - 1:
                snap_last = self.inst.snapshot()
            self.step(u)
        return snap_last

    def step_from(self, snap, u) -> np.ndarray:
        """The state one step with ``u`` after the snapshot ``snap``."""
        self.inst.restore(snap)
        self.step(u)
        return self.state()


def _rate_directions(probe: _Probe, snap0, u_last, u0, B, dx: float):
    """(ΔX, ΔY) column lists for the velocity and rate directions: one input of the last
    pre-step perturbed by ± a size that moves the state by about ``dx``."""
    dX, dY = [], []
    for j in range(u0.size):
        size = dx / max(float(np.linalg.norm(B[:, j])), 1e-300)
        pair = []
        for sign in (1.0, -1.0):
            e = np.zeros(u0.size)
            e[j] = sign * size
            xp = probe.step_from(snap0, u_last + e)
            s = probe.inst.snapshot()
            yp = probe.step_from(s, u0)
            probe.inst.release(s)
            pair.append((xp, yp))
        dX.append(pair[0][0] - pair[1][0])
        dY.append(pair[0][1] - pair[1][1])
    return dX, dY


def _start_directions(probe: _Probe, start: dict, u0, dx: float):
    """(Δx, Δy) per position/angle direction: the start values x0 … psi0 ± dx."""
    for name in START_NAMES:
        pair = []
        for sign in (1.0, -1.0):
            probe.reinit({**start, name: start[name] + sign * dx})
            probe.inst.release(probe.run_pre())
            xp = probe.state()
            probe.step(u0)
            pair.append((xp, probe.state()))
        yield pair[0][0] - pair[1][0], pair[0][1] - pair[1][1]


def model_jacobian(params: dict, x, u, h: float, dx: float = 1e-6) -> tuple[np.ndarray, ...]:
    """(A, B) of :func:`quadtrack.plant.quadrotor.rk4_step` at state ``x`` (12) and input ``u`` (10)
    for one step ``h`` (s), by central differences of the model function itself."""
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
    from quadtrack.orchestration.cosim import Cosimulation, System
    from quadtrack.orchestration.cosim.ssp import ComponentDesc, SystemDesc

    def factory(start):
        desc = SystemDesc("jacobian", None, [ComponentDesc(PLANT, Path(fmu_path), dict(start))],
                          [])
        return Cosimulation(System(desc), h)
    return jacobian_cases(factory, h, "fmu")


def python_jacobian_cases(h: float = 1e-3) -> list[JacobianCase]:
    """:func:`jacobian_cases` through the Python plant (the same black-box procedure)."""
    return jacobian_cases(lambda start: _PythonPlant(start, h), h, "python")
