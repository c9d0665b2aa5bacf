"""Running a campaign: the pending (sample, system) runs go to Dask workers (or run in this
process with ``workers=0``), and each batch of finished runs is stored as it arrives.

Default engine: a Dask ``LocalCluster`` of one single-threaded worker process per core
(pythonfmu instances are not thread-safe; each process keeps its own FMU instances, see
worker.py). ``scheduler=ADDRESS`` uses a running cluster instead; its workers must see the
project, its venv and the FMUs at the same paths as the client (a shared path: the spec's
systems are sent as absolute paths, nothing is uploaded). At most a few chunks per worker
thread are submitted at a time, made as they are submitted (:func:`iter_tasks`), so a study of
any size keeps the scheduler's and the client's memory bounded. A worker
that dies has its runs rescheduled by Dask; a run that kills workers repeatedly is recorded as
failed (KilledWorker). Runs already in DIR are skipped, so running again resumes.

The folder DIR must be missing, empty, or a campaign of the same spec (its campaign.json),
or of the same spec at fewer samples of a design that grows (sampling.GROWS): then only the
samples it lacks run, and the folder ends as a fresh campaign of the larger count would;
anything else is refused before any run, so a campaign never writes into a folder of the
user's. A part file that does not read is set aside (DIR/set-aside/) and its runs are done
again (store.py). A scheduler address is tried for ``connect_timeout`` seconds (an address
that accepts connections and never answers hung dask's Client for ever). Signals
(:mod:`quadtrack.process`): a run stopped by one is not a failed run and is never stored;
the local cluster's workers only record signals (their run stops between two steps), and
the client closes them.
"""

from __future__ import annotations

import itertools
import logging
import os
import shutil
import tempfile
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from quadtrack import process
from quadtrack.contract.errors import RunError, UsageError

from ..cosim import Interrupted, StopRequest
from ..extras import installed, require
from . import recheck, store
from .sampling import growth_problem, iter_samples
from .spec import CampaignSpec, SpecError, growth_key
from .store import CampaignFolderError
from .worker import METRICS, Task, drop_all, run_chunk

ENGINES = ("batch", "fmu")
#: runs of one system in one Dask task with the batch engine (one C call steps them all; a
#: worker holds at most a few chunks' records: its memory stays bounded). 256, not 32: each
#: task costs the client and a worker a few ms of Dask and a store part whatever its size;
#: robustness.toml at --samples 256 took 12.8 ms of CPU a run instead of 15.5 (load 13)
CHUNK_RUNS = 256
#: the same in this process (``workers=0``): smaller, so that the store keeps up with the
#: runs (a killed client loses at most this many)
SERIAL_CHUNK_RUNS = 4
#: What distributed keeps for its own debugging, per comm and per log, while our cluster
#: runs (``distributed.admin.low-level-log-length``, default 1000): each comm's
#: ``BatchedSend`` keeps its last that many batches sent, so the scheduler (in the client's
#: process with a LocalCluster) kept each worker's last 1000 ``compute-task`` messages,
#: every chunk's unpickled Tasks with them (about 1 KB a run: up to 2 x 1000 chunks of 32
#: runs with 2 workers), and the transition, event and worker stimulus logs as many entries.
#: A few are kept, enough to read what a stuck cluster did last.
DASK_LOG_LENGTH = 16
#: How often distributed's own periodic callbacks run in our cluster's processes (the client
#: holds a LocalCluster's scheduler and nannies): its event loops' tick watch (default 20 ms;
#: it warns of a loop blocked past ``distributed.admin.tick.limit``, 3 s, either way), the
#: system monitor behind the dashboard's plots (500 ms), the nanny's check of its worker's
#: memory against the limit (100 ms), and each worker's statistical profiler (the
#: dashboard's profile page: a sample of the running thread's stack every 10 ms, rolled up
#: every second). At dask's defaults an idle cluster of 2 workers cost the client about 5 %
#: of a core and each worker about 3.5 %; with these about 1 % and 0.7 % (bench.study idle;
#: docs/campaigns.md, "A run's cost beside the C call").
DASK_INTERVALS = {"distributed.admin.tick.interval": "1s",
                  "distributed.admin.system-monitor.interval": "2s",
                  "distributed.worker.memory.monitor-interval": "1s",
                  "distributed.worker.profile.interval": "100ms",
                  "distributed.worker.profile.cycle": "10s"}
DASK_CONFIG = {"distributed.admin.low-level-log-length": DASK_LOG_LENGTH, **DASK_INTERVALS}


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
    engines: dict[str, str] = field(default_factory=dict)  # system -> batch | fmu
    #: the recheck of changed files that held: campaign.json's entry (recheck.history_entry)
    rechecked: dict | None = None


def task(spec: CampaignSpec, system: str, sample: int, values: dict[str, float],
         trace: bool = False, engine: str = "batch") -> Task:
    """The Task of one parameter set on one system of the spec."""
    return Task(spec.system(system), sample, tuple(values.items()), spec.stop_time, spec.step,
                spec.output_interval, spec.mode, spec.rho_d, spec.band, trace,
                spec.requirements, check_engine(engine))


def check_engine(engine: str) -> str:
    """``engine`` if it is one of :data:`ENGINES`; UsageError otherwise."""
    if engine not in ENGINES:
        raise UsageError(f"unknown engine {engine!r}; choose from {', '.join(ENGINES)}")
    return engine


def tasks(spec: CampaignSpec, done=frozenset(), trace: bool = False,
          engine: str = "batch") -> list[Task]:
    """Every run of the spec not in ``done`` ({(sample, system)}), by sample then system."""
    return list(iter_tasks(spec, done, trace, engine))


def iter_tasks(spec: CampaignSpec, done=frozenset(), trace: bool = False,
               engine: str = "batch"):
    """:func:`tasks` one at a time, made as they are asked for (a campaign builds its chunks
    as it submits them: a Task is about 1.8 KB, 10^6 of them would not fit in 1 GiB)."""
    for i, values in enumerate(iter_samples(spec)):
        for s in spec.systems:
            if (i, s.name) not in done:
                yield task(spec, s.name, i, values, trace, engine)


def pending(spec: CampaignSpec, done=frozenset()) -> int:
    """How many runs :func:`iter_tasks` gives (every (sample, system) not in ``done``)."""
    names = {s.name for s in spec.systems}
    return spec.points * len(names) - sum(
        1 for i, name in done if name in names and 0 <= i < spec.points)


def chunks(todo: list[Task], size: int = CHUNK_RUNS):
    """``todo`` in chunks of at most ``size`` runs of one system and grid, in the order their
    last run comes (one run each with the fmu engine: one Dask task per run, as before)."""
    open_: dict[tuple, list[Task]] = {}
    for t in todo:
        key = (t.system.key, t.stop_time, t.step, t.output_interval, t.mode, t.engine)
        got = open_.setdefault(key, [])
        got.append(t)
        if t.engine != "batch" or len(got) >= size:
            yield open_.pop(key)
    yield from open_.values()


def engines(spec: CampaignSpec, engine: str = "batch") -> dict[str, str]:
    """System name -> the engine that runs it (``batch`` where asked and it can)."""
    from .worker import engine_of

    return {s.name: engine_of(task(spec, s.name, 0, {}, engine=engine)) for s in spec.systems}


def _failed_row(task: Task, exc: BaseException) -> dict:
    row = {"sample": task.sample, "system": task.system.name, "status": "failed",
           "error": f"{type(exc).__name__}: {exc}"[:1500], "wall_s": float("nan")}
    row.update(dict(task.values))
    row.update(dict.fromkeys(METRICS, float("nan")))
    row.update(dict.fromkeys((r.column for r in task.requirements), float("nan")))
    return row


class _Recorder:
    """Writes rows as they come: traces and ρ first, the runs row last (it marks done)."""

    def __init__(self, spec: CampaignSpec, out: Path):
        self.out = out
        self.runs = store.PartStore(out / store.RUNS, store.runs_schema(
            spec.columns, [r.column for r in spec.requirements]))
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


#: what a refusal for changed files offers (store.check_files)
RECHECK_HINT = ("restore the file(s); or --recheck-files re-runs a sample of the stored runs "
                "with them and goes on if every value is the same; or give another --out")


def check_folder(spec: CampaignSpec, out: Path, recheck_files: bool = False) -> None:
    """``out`` must be missing, an empty folder, or a campaign of ``spec`` (the same
    fingerprint, or fewer samples of it); CampaignFolderError (a UsageError) otherwise,
    before anything is written. The files its runs read must be those it recorded, unless
    ``recheck_files`` (then the campaign rechecks them: :mod:`.recheck`)."""
    out = Path(out)
    if not out.exists():
        return
    if not out.is_dir():
        raise CampaignFolderError(f"--out {out} is not a folder")
    meta = store.read_meta(out)
    if meta is None:
        store.refuse_foreign(out, store.META)
        return
    fp = spec.fingerprint()
    if meta.get("fingerprint") != fp:
        _check_growth(spec, out, meta)
    if not recheck_files:
        store.check_files(out, meta, spec.files, RECHECK_HINT)


def held_samples(meta: dict) -> int | None:
    """The sample count of the campaign a folder's ``campaign.json`` describes (its
    "samples", else its stored spec's), None if it names none."""
    n = meta.get("samples")
    if n is None:
        n = ((meta.get("spec") or {}).get("sampling") or {}).get("samples")
    return int(n) if isinstance(n, int | float) and not isinstance(n, bool) else None


def growing(spec: CampaignSpec, out: Path) -> int | None:
    """The sample count ``out`` holds when ``spec`` would grow it (the same spec at fewer
    samples), else None. Checks nothing: :func:`check_folder` does."""
    meta = store.read_meta(out) if Path(out).is_dir() else None
    if meta is None or meta.get("fingerprint") == spec.fingerprint():
        return None
    held = held_samples(meta)
    return held if held is not None and held < spec.samples else None


def _check_growth(spec: CampaignSpec, out: Path, meta: dict) -> None:
    """``out`` holds a campaign of another fingerprint: accepted only if it is ``spec`` at
    fewer samples of a design that grows (sampling.GROWS); CampaignFolderError otherwise.
    The folder's spec is read as stored (:func:`~.spec.growth_key`), so folders written
    before campaigns could grow grow too."""
    raw = meta.get("spec")
    held = held_samples(meta)
    if not isinstance(raw, dict) or held is None or growth_key(raw) != spec.growth_key():
        moved = _moved(raw, spec)
        if moved:
            raise CampaignFolderError(f"{out} holds campaign {meta.get('name')!r} of this spec "
                                      f"with its systems' files elsewhere ({moved}): run it "
                                      "from there, or use another --out")
        raise CampaignFolderError(f"{out} holds campaign {meta.get('name')!r} of another spec "
                                  f"(fingerprint {meta.get('fingerprint')} != "
                                  f"{spec.fingerprint()}); use another --out to start a new "
                                  "campaign")
    why = growth_problem(spec.method)
    if why is not None:
        raise CampaignFolderError(f"{out} holds this spec at --samples {held}, and a "
                                  f"{spec.method} design cannot grow to {spec.samples} ({why}): "
                                  f"run --samples {spec.samples} into another --out")
    if spec.samples < held:
        raise CampaignFolderError(f"{out} holds this spec at --samples {held}; a folder only "
                                  f"grows, never shrinks to {spec.samples}: give --samples "
                                  f"{held} or more (its report's convergence figure shows the "
                                  "indices at smaller prefixes), or another --out")


def _moved(raw, spec: CampaignSpec) -> str:
    """Where a folder's stored spec differs from ``spec`` only in where the systems' files
    are (the spec holds their absolute paths: the same spec from another checkout is another
    spec), the first system's path there and here; else ""."""
    if not isinstance(raw, dict) or not isinstance(raw.get("system"), list):
        return ""
    if growth_key({**raw, "system": None}) != growth_key({**spec.raw, "system": None}):
        return ""
    theirs, here = (next((e.get("ssd") for e in r.get("system") or () if isinstance(e, dict)),
                         "?") for r in (raw, spec.raw))
    return f"{theirs}, here {here}"


def files_changed(spec: CampaignSpec, out: Path) -> list[str]:
    """The files whose digest differs from the one the campaign folder ``out`` recorded
    (store.changed_files); none if it records none."""
    old = (store.read_meta(out) or {}).get("files") if Path(out).is_dir() else None
    return store.changed_files(old, spec.files) if isinstance(old, dict) else []


def _check_meta(spec: CampaignSpec, out: Path, rerun=None,
                engine: str = "batch") -> dict | None:
    """Check the folder again (under its lock) and write its campaign.json. ``rerun`` (a
    Runner's call, or None): recheck a folder whose files changed with it (:mod:`.recheck`)
    before anything is written, and record the recheck; its entry, or None."""
    check_folder(spec, out, recheck_files=rerun is not None)
    fp = spec.fingerprint()
    old = store.read_meta(out) or {}
    rechecks, entry = list(old.get("rechecks", ())), None
    changed = files_changed(spec, out) if rerun is not None else []
    if changed:
        counts = recheck.recheck(spec, out, rerun, lambda *a: task(*a, engine=engine),
                                 changed=changed)
        entry = recheck.history_entry(old["files"], spec.files, counts)
        rechecks.append(entry)
    history = [int(n) for n in old.get("grown_from", ())]
    held = growing(spec, out)
    if held is not None:  # the counts this folder held before, oldest first
        history.append(held)
    store.write_meta(out, {"name": spec.name, "fingerprint": fp, "spec": spec.raw,
                           "grown_from": history, "rechecks": rechecks,
                           "parameters": spec.columns,
                           "factor_columns": [f.targets[0] for f in spec.factors],
                           "systems": [s.name for s in spec.systems],
                           "labels": {s.name: s.label for s in spec.systems},
                           "paired": list(spec.paired), "settle_goal_s": spec.settle_goal,
                           "band_m": spec.band, "rho_d_m": spec.rho_d,
                           "samples": spec.samples, "points": spec.points,
                           "method": spec.method, "seed": spec.seed,
                           "factors": [f.name for f in spec.factors],
                           "requirements": [vars(r) for r in spec.requirements],
                           "stop_time_s": spec.stop_time, "files": spec.files,
                           # what every run had, for the report (scenario.py)
                           "values": spec.values, "scenario": spec.scenario})
    return entry


def run_campaign(spec: CampaignSpec, out, *, workers: int | None = None,
                 scheduler: str | None = None, client=None, save_traces: bool = False,
                 progress=None, on_rows=None, connect_timeout: float = 30.0,
                 on_dashboard=None, engine: str = "batch",
                 recheck_files: bool = False) -> CampaignOutcome:
    """Run every pending run of ``spec`` into the folder ``out``.

    ``workers``: processes of the LocalCluster (default: cores; 0 runs serially in this
    process); ``scheduler``: address of a running Dask scheduler, given up on after
    ``connect_timeout`` s without an answer; ``client``: a Dask client to use as it is.
    ``progress(done, failed, total)`` is called after each batch; ``on_rows(rows)`` gets
    every batch stored (tests); ``on_dashboard(link)`` gets the Dask dashboard's address once
    the cluster is up (not without bokeh, which serves it); ``engine``: ``batch`` (default:
    the batched runner for every system that can run batched, :func:`engines`) or ``fmu``
    (every run through the master); ``recheck_files``: a folder whose recorded files changed
    is rechecked (:mod:`.recheck`: a sample of its runs again, every value compared) instead
    of refused. Raises CampaignError,
    CampaignFolderError (the folder), UsageError (the scheduler address), and Interrupted
    when a signal stopped it (every run stored so far is kept; the same call resumes).
    """
    out = Path(out)
    check_folder(spec, out, recheck_files)
    with store.locked(out, "campaign"):  # one writer at a time; checked again under the lock
        return _run_locked(spec, out, workers, scheduler, client, save_traces, progress,
                           on_rows, connect_timeout, on_dashboard, engine, recheck_files)


def _run_locked(spec, out, workers, scheduler, client, save_traces, progress, on_rows,
                connect_timeout, on_dashboard, engine, recheck_files) -> CampaignOutcome:
    def rerun(todo):  # the recheck's runs, on the campaign's engine and cluster settings
        with Runner(workers, scheduler, client, connect_timeout) as runner:
            return runner(todo)

    entry = _check_meta(spec, out, rerun if recheck_files else None, engine)
    rec = _Recorder(spec, out)
    rec.compact()  # the parts of an interrupted invocation, merged
    total = spec.points * len(spec.systems)
    count = pending(spec, rec.runs.keys)
    todo = iter_tasks(spec, rec.runs.keys, save_traces, engine)  # made as chunks are submitted
    res = CampaignOutcome(total=total, skipped=total - count, engines=engines(spec, engine),
                          rechecked=entry)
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
    if count:
        with Runner(workers, scheduler, client, connect_timeout, on_dashboard) as runner:
            runner.stream(todo, stored, count)
    rec.compact()
    res.wall_s = time.perf_counter() - t0
    return res


def dashboard_link(client) -> str | None:
    """The address of the Dask dashboard of ``client``'s cluster, or None when bokeh, which
    distributed needs to serve it, is not installed."""
    return client.dashboard_link if installed("bokeh") else None


def _probe_scheduler(address: str, timeout: float) -> None:
    """Connect to the scheduler at ``address`` and ask its identity, all within ``timeout``
    s: UsageError for an address that is not one, CampaignError for no answer. (dask's Client
    waits for ever on a server that accepts the connection and never answers.)"""
    import asyncio

    connect = require("distributed.comm").connect

    async def probe():
        comm = await connect(address, timeout=timeout)
        try:
            await asyncio.wait_for(comm.write({"op": "identity", "reply": True}), timeout)
            return await asyncio.wait_for(comm.read(), timeout)
        finally:
            comm.abort()

    try:
        answer = asyncio.run(asyncio.wait_for(probe(), timeout))
    except (ValueError, TypeError) as exc:
        raise UsageError(f"--scheduler {address!r} is not a scheduler address "
                         f"(tcp://HOST:PORT): {exc}") from None
    except (TimeoutError, OSError, EOFError) as exc:
        raise CampaignError(f"the Dask scheduler {address} did not answer within {timeout:g} "
                            f"s ({type(exc).__name__}: {exc}); --connect-timeout S waits "
                            "longer") from None
    except Exception as exc:  # noqa: BLE001 - dask's comms raise their own kinds (CommClosed)
        raise CampaignError(f"the Dask scheduler {address} did not answer as one "
                            f"({type(exc).__name__}: {exc})") from None
    if not isinstance(answer, dict) or answer.get("type") != "Scheduler":
        raise CampaignError(f"{address} answered, but not as a Dask scheduler ({answer!r:.100})")


class Runner:
    """Where runs execute, opened once for any number of batches (a campaign streams one long
    batch, the falsifier one batch per generation): this process (``workers=0``), a
    LocalCluster of ``workers`` single-threaded processes (default: one per core), a running
    scheduler at ``scheduler``, or ``client`` as it is (not closed at the end)."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None, client=None,
                 connect_timeout: float = 30.0, on_dashboard=None):
        self.workers, self.scheduler, self.client = workers, scheduler, client
        self.connect_timeout, self.on_dashboard = connect_timeout, on_dashboard
        self.serial = workers == 0 and client is None and scheduler is None
        self._own = client is None and not self.serial
        self._cluster = self._scratch = self._config = None

    def __enter__(self) -> Runner:
        if not self._own:
            return self
        dask, distributed = require("dask"), require("distributed")
        Client, LocalCluster = distributed.Client, distributed.LocalCluster

        # for the cluster's whole life: a comm made later (a worker restarted by its nanny,
        # which passes the config on to it) reads the setting when it is made
        self._config = dask.config.set(DASK_CONFIG)
        try:
            if self.scheduler:
                self._connect(Client)
            else:
                self._start_local(dask, LocalCluster, Client)
        except BaseException:
            self.__exit__()
            raise
        link = dashboard_link(self.client) if self.on_dashboard is not None else None
        if link:
            self.on_dashboard(link)
        return self

    def _connect(self, Client) -> None:
        """The client of the running scheduler at ``self.scheduler``."""
        _probe_scheduler(self.scheduler, self.connect_timeout)
        try:
            self.client = Client(self.scheduler, timeout=f"{self.connect_timeout}s")
        except (OSError, ValueError) as exc:
            raise CampaignError(f"cannot reach the Dask scheduler {self.scheduler}: "
                                f"{exc}") from exc

    def _start_local(self, dask, LocalCluster, Client) -> None:
        """A LocalCluster of ``self.workers`` processes (default: one per core), its client."""
        n = self.workers or os.cpu_count() or 1
        # dask's scratch folders (the scheduler's, the workers') stay behind in
        # TMPDIR/dask-scratch-space: the cluster gets a folder of ours, removed with it
        self._scratch = _scratch()
        # the workers' signals: recorded only (worker.dask_setup); the client stops them.
        # They start with the signals blocked (the cluster's threads, and so the processes
        # they start, inherit the mask), so that a Ctrl-C cannot hit a worker still
        # importing, before its handler is on
        with process.blocked(), dask.config.set({"temporary-directory": self._scratch}):
            self._cluster = LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True,
                dashboard_address=":0", silence_logs=logging.ERROR,
                local_directory=self._scratch,
                preload=["quadtrack.orchestration.campaigns.worker"])
            self.client = Client(self._cluster)

    def __exit__(self, *exc) -> None:
        try:
            if self._own and self.client is not None:
                self.client.close(timeout=20)
            if self._own and self._cluster is not None:
                self._cluster.close(timeout=20)
        finally:
            if self._scratch is not None:
                shutil.rmtree(self._scratch, ignore_errors=True)
            if self._config is not None:
                self._config.__exit__(None, None, None)  # dask's own settings back
            self._cluster = self._scratch = self._config = None
            if self._own:
                self.client = None

    def __call__(self, todo: list[Task]) -> list[dict]:
        """Run ``todo`` and return their rows in the same order."""
        got: dict[tuple[int, str], dict] = {}
        self.stream(todo, lambda rows: got.update(
            ((r["sample"], r["system"]), r) for r in rows))
        return [got[(t.sample, t.system.name)] for t in todo]

    def stream(self, todo, stored, count: int | None = None) -> None:
        """Run ``todo`` (Tasks: a list, or an iterable of ``count`` of them, drawn as chunks
        are submitted), calling ``stored(rows)`` with each batch of finished runs. On Dask
        at most 4 chunks (:func:`chunks`) per worker thread are in flight at a time, so the
        client holds a bounded number of Tasks whatever the number of runs; the runs of a
        chunk whose future failed (KilledWorker: it took workers down with it) are failed
        rows."""
        count = len(todo) if count is None else count
        if self.serial:  # this process is the worker: it keeps what a chunk frees, as one
            process.keep_freed()  # (a cluster's client gains nothing by it: bench.study)
            try:
                for chunk in chunks(todo, SERIAL_CHUNK_RUNS):
                    stored(run_chunk(chunk, watch=True))
            finally:
                drop_all()  # this process's FMU instances, freed
            return
        as_completed = require("distributed").as_completed

        client = self.client
        threads = sum(client.nthreads().values()) or 1
        token = uuid.uuid4().hex[:8]
        # at least 4 chunks per worker thread: every worker busy, and rows stored as the
        # campaign goes (a stop or a killed worker loses few runs)
        queued = chunks(todo, max(1, min(CHUNK_RUNS, count // (4 * threads))))
        owner = {}

        def submit(chunk):
            t = chunk[0]
            f = client.submit(run_chunk, chunk, pure=False,
                              key=f"quadtrack-{t.system.name}-{t.sample}-{len(chunk)}-{token}")
            owner[f.key] = chunk
            return f

        # the process's signals also set this request's flag: a KeyboardInterrupt the client
        # swallowed (distributed catches it in places) still stops the stream at the next
        # batch, which is then not stored (a resume runs it again)
        stop = StopRequest()
        ac = as_completed([submit(c) for c in itertools.islice(queued, 4 * threads)])
        for batch in ac.batches():
            if stop.flag.value:
                raise Interrupted(stop.flag.value, 0.0, None)
            rows = []
            for f in batch:
                chunk = owner.pop(f.key)
                t = chunk[0]
                if f.status == "finished":
                    rows += f.result()
                elif f.status == "error" and isinstance(f.exception(), Interrupted):
                    raise CampaignError(f"the run of sample {t.sample} on "
                                        f"{t.system.name} was stopped by a signal in its "
                                        "worker; the runs stored so far are kept, and the "
                                        "same command resumes")
                elif f.status == "cancelled":
                    raise CampaignError(f"the run of sample {t.sample} on {t.system.name} "
                                        "was cancelled (scheduler lost?)")
                else:
                    rows += [_failed_row(c, f.exception()) for c in chunk]
                f.release()
                nxt = next(queued, None)
                if nxt is not None:
                    ac.add(submit(nxt))
            stored(rows)


@process.held
def _scratch() -> str:
    """A new folder for the local cluster's scratch files (held: a signal cannot fall
    between its creation and its owner)."""
    return tempfile.mkdtemp(prefix="quadtrack-dask-")


__all__ = ["CampaignError", "CampaignFolderError", "CampaignOutcome", "ENGINES", "Runner",
           "SpecError", "check_engine", "check_folder", "chunks", "dashboard_link", "engines",
           "growing", "held_samples", "iter_tasks", "pending", "run_campaign", "task", "tasks"]
