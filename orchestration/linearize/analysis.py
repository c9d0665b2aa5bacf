"""Every check together (:func:`analyze`) and the records it returns."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import control as ct
import numpy as np

from .attitude import (
    AttitudeAnalysis,
    StepMetrics,
    analyze_attitude,
    attitude_step_run,
    linear_step,
    linearize_sampled,
    step_metrics,
)
from .jacobian import JacobianCase, fmu_jacobian_cases, python_jacobian_cases
from .paths import DEFAULT_FMU_DIR
from .position import PositionAnalysis, analyze_position
from .systems import INERTIA_SCALES, STEP_AMPLITUDE, ground_point, hover_point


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


REQUIRED_FMUS = ("QuadrotorPlant.fmu", "STSMAttitudeController.fmu")
"""The FMUs the step runs and the Jacobian use, when a folder has them."""


def _fmus_present(fmu_dir) -> bool:
    if fmu_dir is None:
        return False
    return all((Path(fmu_dir) / n).is_file() for n in REQUIRED_FMUS)


STEP_RUNS = {"filtered": 2.0, "initial": 3.0}
"""The duration (s) of each kind of step run: from a filtered reference, from an initial
attitude error."""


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
        for kind, duration in ((k, STEP_RUNS[k]) for k in ("filtered", "initial")):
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
    for kind, duration in ((k, STEP_RUNS[k]) for k in ("initial", "filtered")):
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
