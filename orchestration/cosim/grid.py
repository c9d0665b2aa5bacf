"""The one time grid of a run, for both routes (the master and the in-process runner).

A run from ``start`` to ``stop`` at the fixed communication step ``step`` has the
communication points t_k = start + k*step, k = 0 ... n (an integer count: no accumulated
rounding), the last one labelled ``stop`` exactly; it records every ``every``-th point and
always the last one. A step that does not divide the run is refused, on both routes.
"""

from __future__ import annotations

import math
import sys

from .errors import GridError

MAX_RECORD_BYTES = 1 << 30
"""Largest record the master allocates (rows x columns x 8 bytes): 1 GiB."""


def time_grid(start: float, stop: float, step: float,
              output_interval: float | None = None) -> tuple[int, int, int]:
    """``(n_steps, every, rows)`` of a run from ``start`` to ``stop`` (s) at ``step`` (s),
    recording each ``every`` steps (``output_interval`` rounded to a multiple of the step,
    at least one step; default every step) plus the last point: ``rows`` points in all.

    The run ends at ``stop``, so the step must divide the run: a step that leaves more than
    rounding (1e-9 of a step) over is refused with a step that would do, as is a step longer
    than the run. t_k = start + k*step (an integer count, no accumulated rounding), and the
    last row is labelled ``stop`` exactly (t_n differs from it by rounding only: every step
    has the same size, so a resumed run repeats one long run bit for bit). Raises
    GridError."""
    if not (math.isfinite(start) and math.isfinite(stop) and stop > start):
        raise GridError(f"the stop time {stop!r} s must be finite and after the start time "
                        f"{start!r} s")
    if not (step > 0 and math.isfinite(step)):
        raise GridError(f"the step must be a positive number of seconds, got {step!r}")
    span = stop - start
    ratio = span / step
    if not math.isfinite(ratio):  # -1e308 to 1e308, or a step of 5e-324: no count of steps
        raise GridError(f"the run of {span:g} s at a step of {step:g} s has more steps than "
                        "can be counted; choose a shorter run or a longer step")
    n = round(ratio)
    if n < 1:
        raise GridError(f"the step {step:g} s is longer than the run ({span:g} s from "
                        f"t = {start:g} s to {stop:g} s); choose a step of at most {span:g} s")
    if abs(ratio - n) > 1e-9 + 4 * sys.float_info.epsilon * n:
        better = span / math.ceil(ratio)
        raise GridError(f"the step {step:g} s does not divide the run of {span:g} s "
                        f"({ratio:.6g} steps), so it would not end at {stop:g} s; "
                        f"choose a step that does, e.g. {better:.6g} s")
    if output_interval is not None and not (output_interval > 0
                                            and math.isfinite(output_interval)):
        raise GridError(f"the output interval must be a positive number of seconds, "
                        f"got {output_interval!r}")
    every = 1 if output_interval is None else max(1, round(output_interval / step))
    every = min(every, n)
    return n, every, n // every + 1 + (1 if n % every else 0)


def check_record_size(rows: int, columns: int, limit: int = MAX_RECORD_BYTES,
                      hint: str = "record less often (a longer output interval, "
                                  "--output-interval) or run a shorter time") -> int:
    """The record's size in bytes (rows x columns x 8); GridError above ``limit``, saying
    what to do (``hint``)."""
    size = rows * columns * 8
    if size > limit:
        raise GridError(f"the results would take {size / 1e9:.3g} GB ({rows} rows x "
                        f"{columns} columns x 8 bytes), more than the {limit / 2**30:g} GiB "
                        f"the master allocates; {hint}")
    return size


def grid_time(start: float, step: float, k: int, n_steps: int, stop: float) -> float:
    """The time (s) of communication point ``k`` of the grid: start + k*step, and ``stop``
    exactly for the last point (k == n_steps)."""
    return stop if k == n_steps else start + k * step


def is_recorded(i: int, every: int, n_steps: int) -> bool:
    """True if point ``i`` of a grid of ``n_steps`` steps is recorded: every ``every``-th
    point and the last one."""
    return i % every == 0 or i == n_steps


__all__ = ["MAX_RECORD_BYTES", "check_record_size", "grid_time", "is_recorded", "time_grid"]
