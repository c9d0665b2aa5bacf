"""Running a campaign: the pending (sample, system) runs go to Dask workers (or run in this
process with ``workers=0``), and each batch of finished runs is stored as it arrives.

Default engine: a Dask ``LocalCluster`` of one single-threaded worker process per core
(pythonfmu instances are not thread-safe; each process keeps its own FMU instances, see
worker.py). ``scheduler=ADDRESS`` uses a running cluster instead; its workers must see the
project, its venv and the FMUs at the same paths as the client (a shared path: the spec's
systems are sent as absolute paths, nothing is uploaded). At most a few runs per worker thread
are submitted at a time, so a study of any size keeps the scheduler's memory small. A worker
that dies has its runs rescheduled by Dask; a run that kills workers repeatedly is recorded as
failed (KilledWorker). Runs already in DIR are skipped, so running again resumes.
"""

from __future__ import annotations

import itertools
import logging
import os
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from quadtrack.contract.errors import RunError

from . import store
from .sampling import samples
from .spec import CampaignSpec, SpecError
from .worker import METRICS, Task, run_task


class CampaignError(RunError):
    """The campaign cannot go on (a different campaign in DIR, the scheduler lost...)."""


@dataclass
class CampaignOutcome:
    """What one invocation did. ``total`` counts every (sample, system) of the spec."""

    total: int
    skipped: int = 0
    ok: int = 0
    failed: int = 0
    wall_s: float = 0.0
    failures: list[str] = field(default_factory=list)


def tasks(spec: CampaignSpec, done=frozenset(), trace: bool = False) -> list[Task]:
    """Every run of the spec not in ``done`` ({(sample, system)}), by sample then system."""
    out = []
    for i, values in enumerate(samples(spec)):
        for s in spec.systems:
            if (i, s.name) in done:
                continue
            out.append(Task(s, i, tuple(values.items()), spec.stop_time, spec.step,
                            spec.output_interval, spec.mode, spec.rho_d, spec.band, trace))
    return out


def _failed_row(task: Task, exc: BaseException) -> dict:
    row = {"sample": task.sample, "system": task.system.name, "status": "failed",
           "error": f"{type(exc).__name__}: {exc}"[:1500], "wall_s": float("nan")}
    row.update(dict(task.values))
    row.update(dict.fromkeys(METRICS, float("nan")))
    return row


class _Recorder:
    """Writes rows as they come: traces and ρ first, the runs row last (it marks done)."""

    def __init__(self, spec: CampaignSpec, out: Path):
        self.out = out
        self.runs = store.PartStore(out / store.RUNS, store.runs_schema(spec.columns))
        self.rho = store.PartStore(out / store.RHO, store.RHO_SCHEMA)

    def record(self, rows: list[dict]) -> list[dict]:
        rows = [r for r in rows if (r["sample"], r["system"]) not in self.runs.keys]
        rho = []
        for r in rows:
            trace = r.pop("_trace", None)
            if trace is not None:
                store.write_trace(self.out, r["system"], r["sample"], *trace)
            if "_rho" in r:
                rho.append({"sample": r["sample"], "system": r["system"],
                            "dt_s": r.pop("_rho_dt"), "rho_m": r.pop("_rho")})
        self.rho.append(rho)
        self.runs.append(rows)
        return rows

    def compact(self) -> None:
        self.runs.compact()
        self.rho.compact()


def _check_meta(spec: CampaignSpec, out: Path) -> None:
    meta = store.read_meta(out)
    fp = spec.fingerprint()
    if meta is not None and meta.get("fingerprint") != fp:
        raise CampaignError(f"{out} holds campaign {meta.get('name')!r} of another spec "
                            f"(fingerprint {meta.get('fingerprint')} != {fp}); "
                            "use another --out to start a new campaign")
    store.write_meta(out, {"name": spec.name, "fingerprint": fp, "spec": spec.raw,
                           "parameters": spec.columns,
                           "factor_columns": [f.targets[0] for f in spec.factors],
                           "systems": [s.name for s in spec.systems],
                           "labels": {s.name: s.label for s in spec.systems},
                           "paired": list(spec.paired), "settle_goal_s": spec.settle_goal,
                           "band_m": spec.band, "rho_d_m": spec.rho_d,
                           "samples": spec.samples, "stop_time_s": spec.stop_time})


def run_campaign(spec: CampaignSpec, out, *, workers: int | None = None,
                 scheduler: str | None = None, client=None, save_traces: bool = False,
                 progress=None, on_rows=None, on_dashboard=None) -> CampaignOutcome:
    """Run every pending run of ``spec`` into the folder ``out``.

    ``workers``: processes of the LocalCluster (default: cores; 0 runs serially in this
    process); ``scheduler``: address of a running Dask scheduler; ``client``: a Dask client to
    use as it is. ``progress(done, failed, total)`` is called after each batch;
    ``on_rows(rows)`` gets every batch stored (tests); ``on_dashboard(link)`` gets the Dask
    dashboard's address once the cluster is up (not without bokeh, which serves it).
    Raises CampaignError.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _check_meta(spec, out)
    rec = _Recorder(spec, out)
    rec.compact()  # the parts of an interrupted invocation, merged
    total = spec.samples * len(spec.systems)
    todo = tasks(spec, rec.runs.keys, save_traces)
    res = CampaignOutcome(total=total, skipped=total - len(todo))
    t0 = time.perf_counter()

    def stored(rows):
        rows = rec.record(rows)
        for r in rows:
            if r["status"] == "ok":
                res.ok += 1
            else:
                res.failed += 1
                res.failures.append(f"sample {r['sample']} {r['system']}: {r['error']}")
        if on_rows is not None:
            on_rows(rows)
        if progress is not None:
            progress(res.skipped + res.ok + res.failed, res.failed, total)

    if progress is not None:
        progress(res.skipped, 0, total)
    if todo:
        if workers == 0 and client is None and scheduler is None:
            for task in todo:
                stored([run_task(task)])
        else:
            _run_dask(todo, stored, workers, scheduler, client, on_dashboard)
    rec.compact()
    res.wall_s = time.perf_counter() - t0
    return res


def dashboard_link(client) -> str | None:
    """The address of the Dask dashboard of ``client``'s cluster, or None when bokeh, which
    distributed needs to serve it, is not installed."""
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return None
    return client.dashboard_link


def _run_dask(todo: list[Task], stored, workers, scheduler, client, on_dashboard=None) -> None:
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    own = client is None
    if own:
        if scheduler:
            try:
                client = Client(scheduler, timeout="20s")
            except OSError as exc:
                raise CampaignError(f"cannot reach the Dask scheduler {scheduler}: {exc}") \
                    from exc
        else:
            n = workers or os.cpu_count() or 1
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=logging.ERROR)
            client = Client(cluster)
    try:
        link = dashboard_link(client) if on_dashboard is not None else None
        if link:
            on_dashboard(link)
        threads = sum(client.nthreads().values()) or 1
        token = uuid.uuid4().hex[:8]
        pending = iter(todo)
        owner = {}

        def submit(task):
            f = client.submit(run_task, task, pure=False,
                              key=f"quadtrack-{task.system.name}-{task.sample}-{token}")
            owner[f.key] = task
            return f

        ac = as_completed([submit(t) for t in itertools.islice(pending, 4 * threads)])
        for batch in ac.batches():
            rows = []
            for f in batch:
                task = owner.pop(f.key)
                if f.status == "finished":
                    rows.append(f.result())
                elif f.status == "cancelled":
                    raise CampaignError(f"the run of sample {task.sample} on "
                                        f"{task.system.name} was cancelled (scheduler lost?)")
                else:  # e.g. KilledWorker: this run took workers down with it
                    rows.append(_failed_row(task, f.exception()))
                f.release()
                nxt = next(pending, None)
                if nxt is not None:
                    ac.add(submit(nxt))
            stored(rows)
    finally:
        if own:
            client.close(timeout=20)
            if cluster is not None:
                cluster.close(timeout=20)


__all__ = ["CampaignError", "CampaignOutcome", "SpecError", "dashboard_link", "run_campaign",
           "tasks"]
