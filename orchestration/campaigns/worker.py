"""One campaign run, as executed in a worker process.

Each process keeps one :class:`~quadtrack.orchestration.cosim.Cosimulation` per (system, step,
mode): the FMUs are loaded and instantiated once, and every run starts with
:meth:`~quadtrack.orchestration.cosim.Cosimulation.reinitialize` (fmi2Reset, the sample's values,
initialization); the figures and every requirement's robustness (requirements.py) are
computed from its record there. A run that fails is returned as a failed row with its reason,
never raised, and that process's Cosimulation is closed and built again for the next run (an
instance may be left failed or half initialized). A run stopped by a signal (Interrupted) is not
a failed run: it is raised, never stored, so a resume does it again.

Used as a Dask preload (``LocalCluster(preload=[this module])``), :func:`dask_setup` makes
the worker process only record SIGINT, SIGTERM and SIGHUP (:mod:`quadtrack.process`): a
terminal's Ctrl-C reaches every process of its group, and dask's own handler would end the
worker's event loop under a run still inside its FMUs; the client closes the workers. It
also keeps the memory a chunk frees for the next chunk (:func:`quadtrack.process.keep_freed`).
"""

from __future__ import annotations

import atexit
import logging
import math
import signal
import time
from dataclasses import dataclass

from quadtrack import process
from quadtrack.contract.errors import QuadtrackError, RunError

from ..analysis import metrics
from ..cosim import Cosimulation, Interrupted, StopRequest
from ..extras import require
from . import requirements
from .requirements import Requirement
from .spec import SystemRef

#: Metric columns of runs.parquet, in order (units in the names): the run figures.
METRICS = metrics.FIGURES
#: Interval (s) of the decimated ρ(t) kept for every run (the report's envelopes).
RHO_INTERVAL = 0.05
_ERROR_CHARS = 1500

_COSIMS: dict[tuple, object] = {}


@dataclass(frozen=True)
class Task:
    """What a worker needs for one run: all plain, picklable values."""

    system: SystemRef
    sample: int
    values: tuple[tuple[str, float], ...]
    stop_time: float
    step: float
    output_interval: float
    mode: str
    rho_d: float
    band: float
    trace: bool = False
    requirements: tuple[Requirement, ...] = ()
    #: ``batch``: the batched runner where the system can run batched (cosim/batch.py), else
    #: the FMU path; ``fmu``: always the FMU path (a Cosimulation per process)
    engine: str = "batch"


def _cosimulation(task: Task):
    key = (task.system.key, task.step, task.mode)
    co = _COSIMS.get(key)
    if co is None:
        co = Cosimulation(task.system.load(), task.step, task.mode)
        _COSIMS[key] = co
    return key, co


def drop_all() -> None:
    """Close every cached Cosimulation of this process (tests, benchmarks)."""
    while _COSIMS:
        _, co = _COSIMS.popitem()
        co.close()


def _decimated_rho(res, rho=None) -> tuple[float, list[float]]:
    """The run's ρ(t) every :data:`RHO_INTERVAL` (its interval, s; ρ, m); ``rho``: the
    run's ρ computed before (metrics.distance)."""
    t = res.time
    dt = float(t[1] - t[0]) if len(t) > 1 else RHO_INTERVAL
    every = max(1, int(round(RHO_INTERVAL / dt)))
    rho = metrics.distance(res) if rho is None else rho
    return dt * every, rho[::every].tolist()


#: what a Dask worker logs, with a traceback, when a heartbeat was in flight as the cluster
#: closed it (distributed 2026.8's shutdown race: the scheduler drops the worker's comm first)
HEARTBEAT_FAILED = "Failed to communicate with scheduler during heartbeat"


class ClosingHeartbeat(logging.Filter):
    """Drops :data:`HEARTBEAT_FAILED` while ``worker`` is closing: a stopped campaign (a
    signal, the end of the runs) printed it now and then. While the worker runs, the same
    failure (the scheduler is gone) is still logged."""

    def __init__(self, worker) -> None:
        super().__init__()
        self.worker = worker

    def filter(self, record: logging.LogRecord) -> bool:
        Status = require("distributed.core").Status

        closing = self.worker.status in (Status.closing, Status.closing_gracefully,
                                         Status.closed)
        return not (closing and record.getMessage().startswith(HEARTBEAT_FAILED))


def dask_setup(worker) -> None:
    """Dask's preload hook, in the worker process's main thread: signals recorded only, no
    heartbeat traceback while the worker is closed (:class:`ClosingHeartbeat`), and the
    memory a chunk frees kept for the next one (:func:`quadtrack.process.keep_freed`: a
    run's minor page faults and system time: bench.study split)."""
    process.worker()
    process.keep_freed()
    logging.getLogger("distributed.worker").addFilter(ClosingHeartbeat(worker))


def dask_teardown(worker) -> None:
    """Dask's preload hook as the worker closes (distributed's ``Worker.close``: the preloads'
    teardown, then the executors' shutdown, which waits for the task in progress). Two things
    made a closed cluster (a stopped falsification or campaign) wait seconds for its workers
    (1.8 s reported, 3 to 4 s measured on a loaded machine): the run in progress went on to
    its end, and each worker process, once its exit handlers had run, spent seconds in the
    interpreter's own teardown (freeing every module). So the run in progress stops between
    two steps, as on a signal to this process (which only records it: :func:`dask_setup`),
    and the process ends right after its exit handlers (:func:`_end_closed_worker`)."""
    signal.raise_signal(signal.SIGTERM)
    atexit.register(_end_closed_worker)


def _end_closed_worker() -> None:
    """The first exit handler of a worker its cluster closed (registered last, it runs
    first): the process's own work is done by then (multiprocessing ran its finalizers, the
    FMUs' extraction folders removed, when the worker's run returned, and joined its
    threads); the log and the streams are flushed and the process ends with status 0,
    without the interpreter's teardown (the ``quadtrack`` command ends the same way:
    :func:`quadtrack.process.guard_exit`)."""
    logging.shutdown()
    process.end_now(0)


class _Never(StopRequest):
    """A stop request no signal sets (a Dask worker thread: the client stops the workers)."""

    __slots__ = ()

    @property
    def signum(self) -> int:
        return 0


def run_task(task: Task, watch: bool = True) -> dict:
    """Run one sample on one system; a row of runs.parquet (with a ``req.NAME`` robustness
    per requirement, NaN when the run failed) plus ``_rho`` (decimated ρ, m), ``_rho_dt`` (s)
    and, if asked, ``_trace`` (column names, data array). ``watch``: the run stops on the
    process's signals (Interrupted, raised). The FMU path, whatever ``task.engine``."""
    t0 = time.perf_counter()
    res = exc_of = None
    try:
        key, co = _cosimulation(task)
        try:
            co.reinitialize(dict(task.values))
            res = co.run(task.stop_time, task.output_interval,
                         stop=StopRequest() if watch else _Never())
            return _row(task, res, None, t0)
        except BaseException:
            _COSIMS.pop(key, None)
            co.close()
            raise
    except Interrupted:
        raise  # a signal is not a failure of the run: not stored, done again on resume
    except (QuadtrackError, OSError) as exc:  # every failure is data: kept with its reason
        exc_of = exc
    return _row(task, None, exc_of, t0)


def _row(task: Task, res, exc, t0: float, evaluated=None, arrays=None) -> dict:
    """The runs.parquet row of ``task`` from its record ``res`` or its failure ``exc``
    (figures and requirements computed here, or the requirements ``evaluated`` already:
    ``(values, errors)`` of requirements.evaluate_many; a failure of theirs is the run's).
    ``arrays``: the run's ρ − ρd, ‖Θ − Θd‖∞ and ρ computed before (:func:`_derived`)."""
    row = {"sample": task.sample, "system": task.system.name, "status": "ok", "error": None}
    row.update(task.values)
    if exc is None:
        try:
            row.update(metrics.figures(res, task.rho_d, task.band) if arrays is None else
                       metrics.figures_of(res.time, arrays[0], arrays[1], task.band))
            unevaluated: list[str] = []
            if evaluated is None:
                evaluated = (requirements.evaluate(task.requirements, res, task.rho_d,
                                                   task.band, task.output_interval,
                                                   unevaluated), [])
            row.update(evaluated[0])
            unevaluated += evaluated[1]
            if unevaluated:  # the run is good; a requirement had no value on it
                row["error"] = "; ".join(unevaluated)[:_ERROR_CHARS]
        except (QuadtrackError, OSError) as e:
            exc = e
    if exc is not None:
        row["status"] = "failed"
        row["error"] = f"{type(exc).__name__}: {exc}"[:_ERROR_CHARS]
        row.update(dict.fromkeys(METRICS, math.nan))
        row.update(dict.fromkeys((r.column for r in task.requirements), math.nan))
        res = exc.results if isinstance(exc, RunError) else None
        arrays = None
    row["wall_s"] = time.perf_counter() - t0
    if res is not None and len(res) > 1 and all(f"target_{q}" in res for q in "xyz"):
        row["_rho_dt"], row["_rho"] = _decimated_rho(res, None if arrays is None
                                                     else arrays[2])
        if task.trace:
            row["_trace"] = (list(res.names), res.data)
    return row


def _derived(outcomes, rho_d: float) -> tuple[dict, list]:
    """The signals of a chunk's records stacked (requirements.Stacked, per group of
    requirements.groups) and, per outcome, its rows of ρ − ρd, ‖Θ − Θd‖∞ and ρ (None for a
    run without a record, or a group whose records lack the columns: its row computes them
    itself, and says what is missing). Each is computed once for the figures, the
    requirements and the decimated ρ."""
    stacks: dict = {}
    arrays: list = [None] * len(outcomes)
    for key, idx in requirements.groups(outcomes).items():
        cols = stacks[key] = requirements.Stacked([outcomes[i] for i in idx])
        try:
            err, e_att, rho = (cols.derived(n, rho_d) for n in ("rho_error", "att_error",
                                                                 "rho"))
        except (QuadtrackError, KeyError):
            continue
        for j, i in enumerate(idx):
            arrays[i] = (err[j], e_att[j], rho[j])
    return stacks, arrays


_SYSTEMS: dict[tuple, object] = {}


def _system(task: Task):
    """The task's System, loaded once per process."""
    got = _SYSTEMS.get(task.system.key)
    if got is None:
        got = _SYSTEMS[task.system.key] = task.system.load()
    return got


def engine_of(task: Task) -> str:
    """The engine that runs ``task`` here: ``batch`` where asked and its system can run
    batched, else ``fmu``."""
    from ..cosim import batch

    if task.engine != "batch":
        return "fmu"
    return "fmu" if batch.why_not(_system(task)) else "batch"


def run_chunk(chunk: list[Task], watch: bool = True) -> list[dict]:
    """Run a chunk of tasks of one system and grid: their rows, in order. With the batch
    engine (:func:`engine_of`) every sample is stepped by the batched runner in one call (one
    thread: a worker process is one core's), and a sample it hands back runs on the FMU
    path (:func:`run_task`), so a row is the one the FMU path gives. Interrupted when a
    signal stops it (no row is stored then)."""
    first = chunk[0]
    same = {(t.system.key, t.stop_time, t.step, t.output_interval, t.mode, t.rho_d, t.band,
             t.requirements) for t in chunk}
    if len(same) > 1 or engine_of(first) == "fmu":
        return [run_task(t, watch) for t in chunk]
    t0 = time.perf_counter()
    got = step_chunk(chunk, watch)
    # every world's derived signals and requirements at once (arrays over the worlds)
    stacks, arrays = _derived(got.outcomes, first.rho_d)
    values, errors = requirements.evaluate_many(first.requirements, got.outcomes, first.rho_d,
                                                first.band, first.output_interval,
                                                stacks=stacks)
    wall = (time.perf_counter() - t0) / len(chunk)
    # a row's wall time: its share of the chunk's stepping and requirements, its own figures
    return [run_task(t, watch) if res is None
            else _row(t, res, None, time.perf_counter() - wall, (v, e), a)
            for t, res, v, e, a in zip(chunk, got.outcomes, values, errors, arrays,
                                       strict=True)]


def step_chunk(chunk: list[Task], watch: bool = True):
    """The batched runner's :class:`~quadtrack.orchestration.cosim.batch.Batch` of a chunk
    of one system and grid (one thread; a sample it hands back has the outcome None)."""
    from ..cosim import batch

    first = chunk[0]
    return batch.run_batch(_system(first), [dict(t.values) for t in chunk], first.stop_time,
                           first.step, first.output_interval, first.mode, threads=1,
                           stop=StopRequest() if watch else _Never(), hand_back=False)
