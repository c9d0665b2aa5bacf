"""The lines ``quadtrack simulate`` prints after a run: what ran and how fast, and how well it
tracked (the distance's settle time, or "not settled"), in words rather than ``inf``."""

from __future__ import annotations

import math

from ..cosim import Results
from . import metrics


def speed_text(factor: float) -> str:
    """A real-time factor with the digits it needs: ``0.0061``, ``0.53``, ``4.8``, ``130``."""
    if not math.isfinite(factor):
        return "∞"
    return f"{factor:.2g}" if factor < 10 else f"{factor:.0f}"


def tracked(res: Results) -> Results | None:
    """``res`` with the true target under the contract names (``target_x`` ...), or None if it
    does not hold the quadrotor's and the target's positions (``--output-variables`` may drop
    them). A sensed system records the true target as ``TargetTrajectory.target_x``."""
    from ..catalog import TRUE_TARGET
    from .sensing import true_view

    if all(n in res for n in ("x", "y", "z", "target_x", "target_y", "target_z")):
        return res
    if all(n in res for n in ("x", "y", "z")) and all(n in res for n in TRUE_TARGET[:3]):
        return true_view(res)
    return None


def settle_text(seconds: float, band: float = metrics.RHO_BAND,
                hold: float = metrics.MIN_HOLD) -> str:
    """The distance's settle time in words: ``"1.660 s"``, or ``"not settled"`` with why."""
    if math.isfinite(seconds):
        return f"{seconds:.3f} s"
    return f"not settled (|ρ − ρd| ≤ {band * 100:g} cm not held for {hold:g} s before the end)"


def run_lines(name: str, span: float, wall: float, mode: str, step: float) -> list[str]:
    """What ran: simulated and wall time, real-time factor, scheme and step."""
    factor = span / wall if wall > 0 else math.inf
    return [f"{name}: {span:g} s simulated in {wall:.2f} s wall ({speed_text(factor)}× real "
            f"time), {mode}, step {step:g} s"]


def tracking_lines(res: Results, rho_d: float = metrics.RHO_D,
                   band: float = metrics.RHO_BAND) -> list[str]:
    """How the run tracked the target (nothing if the record lacks the positions)."""
    view = tracked(res)
    if view is None or not len(view):
        return []
    settle = metrics.distance_convergence_time(view, rho_d, band)
    error = abs(metrics.distance_error(view, rho_d)[-1])
    return [f"distance ρ settles to ρd = {rho_d:g} m ± {band * 100:g} cm: "
            f"{settle_text(settle, band)}; |ρ − ρd| at t = {view.time[-1]:g} s: {error:.4f} m"]


__all__ = ["run_lines", "settle_text", "speed_text", "tracked", "tracking_lines"]
