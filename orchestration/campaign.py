"""Running many scenarios: each run is an independent, picklable job, so any
``concurrent.futures.Executor`` can map them (a process pool here; a Dask ``Client``'s
``get_executor()`` for a cluster later).

A job names the route (``master``: our master over the FMUs of an SSP system; ``inprocess``:
the model classes called directly), the scenario and the step settings; its result is a
:class:`~quadtrack.orchestration.results.Results` or the error text.
"""

from __future__ import annotations

import os
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass

from .results import Results
from .scenarios import Scenario


@dataclass(frozen=True)
class Job:
    scenario: Scenario
    route: str = "master"
    step: float = 1e-3
    output_interval: float | None = 1e-2
    mode: str = "gauss-seidel"
    fmu_dir: str | None = None  # master route: FMUs from here instead of fmus/build


@dataclass
class Outcome:
    job: Job
    results: Results | None
    error: str | None = None


def run_job(job: Job) -> Outcome:
    """Run one job; errors are returned, not raised, so a campaign always completes."""
    sc = job.scenario
    try:
        if job.route == "inprocess":
            from .inprocess import run

            res = run(sc, step=job.step, output_interval=job.output_interval, mode=job.mode)
        elif job.route == "master":
            from .master import System, simulate
            from .systems import system_file, variation_files

            system = System.load(system_file(sc.controller, sc.case),
                                 variation_files(sc.variation), fmu_dir=job.fmu_dir)
            res = simulate(system, sc.stop_time, step=job.step,
                           output_interval=job.output_interval, mode=job.mode)
        else:
            raise ValueError(f"unknown route {job.route!r} (master | inprocess)")
    except Exception as exc:  # noqa: BLE001 - reported per job, with the partial results
        return Outcome(job, getattr(exc, "results", None), f"{type(exc).__name__}: {exc}")
    res.meta["scenario"] = sc.name
    return Outcome(job, res)


class WorkerExitError(RuntimeError):
    """Every job finished, but a worker process of the pool did not end with exit status 0
    (a crash at exit is a failure too); ``outcomes`` holds the jobs' outcomes."""

    def __init__(self, message: str, outcomes: list[Outcome]):
        super().__init__(message)
        self.outcomes = outcomes


def _exit_problems(processes) -> list[str]:
    """What is wrong with how the pool's worker ``processes`` ended (after shutdown)."""
    out = []
    for p in processes:
        code = p.exitcode
        if code:
            how = f"signal {-code}" if code < 0 else f"exit status {code}"
            out.append(f"worker process {p.pid} ended with {how}")
    return out


def run_all(jobs, executor: Executor | None = None, workers: int | None = None,
            progress=None) -> list[Outcome]:
    """Run ``jobs`` on ``executor`` (default: a process pool of ``workers`` = cores).

    ``progress(done, total, outcome)`` is called as jobs finish. With its own pool, it then
    checks how every worker process ended: WorkerExitError (with the outcomes) if one did not
    exit with status 0.
    """
    jobs = list(jobs)
    own = executor is None
    if own:
        n = workers or min(len(jobs), os.cpu_count() or 1)
        if n <= 1:
            out = []
            for i, j in enumerate(jobs):
                out.append(run_job(j))
                if progress:
                    progress(i + 1, len(jobs), out[-1])
            return out
        executor = ProcessPoolExecutor(max_workers=n)
    processes = []
    try:
        futures = [executor.submit(run_job, j) for j in jobs]
        # the pool's worker processes (ProcessPoolExecutor's own table, the only place that
        # names them), kept for their exit status once the pool is shut down
        processes = list((getattr(executor, "_processes", None) or {}).values()) if own else []
        out = []
        for i, f in enumerate(futures):
            out.append(f.result())
            if progress:
                progress(i + 1, len(jobs), out[-1])
    finally:
        if own:
            executor.shutdown()
    problems = _exit_problems(processes)
    if problems:
        raise WorkerExitError("; ".join(problems), out)
    return out
