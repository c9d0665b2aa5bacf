"""The one run entry point of both routes: the master over a system's FMUs, or the block
models in process. Both go through :func:`run`, so both are checked the same way before
anything runs (the one time grid of :mod:`.grid`, the record size) and both give
:class:`~.results.Results` on the same time points.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from quadtrack.contract.errors import UsageError

from . import inprocess
from .results import Results

ROUTES = ("master", "inprocess")
"""The two routes: ``master``, our master over the FMUs of an SSP system; ``inprocess``, the
block model classes called directly (no FMI)."""


@dataclass
class Models:
    """What the in-process route runs: the model objects of the registered ``system``
    (fmus/blocks.py), wired as it wires them; ``name`` names the run."""

    models: list
    system: str
    name: str = ""
    params: dict = field(default_factory=dict)


def check_route(route: str) -> str:
    """``route`` if it is one of :data:`ROUTES`; UsageError otherwise."""
    if route not in ROUTES:
        raise UsageError(f"unknown route {route!r}; choose from {', '.join(ROUTES)}")
    return route


def run(target, stop_time: float, step: float = 1e-3,
        output_interval: float | None = None, mode: str = "gauss-seidel",
        start_time: float = 0.0, **options) -> Results:
    """Run ``target`` from ``start_time`` to ``stop_time`` (s) at the fixed communication step
    ``step`` (s) in ``mode`` (``gauss-seidel`` | ``jacobi``), recording every output each
    ``output_interval`` (s, a multiple of ``step``; default every step) and the last point.

    ``target``: a :class:`~.system.System` (the master over its FMUs; ``options`` go to
    :func:`.master.simulate`: progress, max_retries, stop, outputs, inputs, echo_level,
    fmi_logger, rates) or :class:`Models` (the in-process route, from t = 0 only; of the
    options only ``rates``). The grid and the
    record size are checked first by each route with the functions of :mod:`.grid`
(GridError, a UsageError). Raises
    SimulationError (MasterError for the master) with the results so far."""
    if not isinstance(target, Models):  # a System: the master (and fmpy) only for this route
        from . import master

        return master.simulate(target, stop_time, step, output_interval, mode, start_time,
                               **options)
    if start_time != 0.0:
        raise UsageError("the in-process route starts at t = 0")
    rates = options.pop("rates", None)
    if options:
        raise UsageError(f"the in-process route takes no {', '.join(sorted(options))}")
    return inprocess.simulate_models(target.models, target.system, stop_time, step,
                                     output_interval, mode,
                                     name=target.name or target.system, rates=rates)


__all__ = ["ROUTES", "Models", "check_route", "run"]
