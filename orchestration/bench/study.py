"""The long benchmarks of issue 29, run only when asked (``make bench-study``, or
``python -m quadtrack.orchestration.bench.study``): figures printed, never asserted.

* ``memory``: a campaign of ``--memory-samples`` samples (default 10^6) through the engine on
  a LocalCluster of 2 workers, with a short stop time (``--memory-stop``, default 0.01 s: 10
  steps a run, so that a million runs stay affordable; the memory of the client and the
  workers does not depend on the stop time but on the number of runs, which is the figure
  asked for). One system (PC&STSM ground, the native twins, the batch engine), no
  requirements. Printed: the peak RSS (MiB, ``ru_maxrss``) of the client (this process) and of
  each worker, and the client's RSS before the campaign.
* ``store``: the client's store alone, ``--store-runs`` rows (default 300 000) appended in
  parts of 32 as a campaign stores its chunks (runs.parquet and rho.parquet, their merges
  included): the peak RSS (MiB) it adds to this process, the part of the client's memory
  that grows with the campaign once the cluster's logs are bounded (engine.DASK_LOG_LENGTH).
* ``paired``: robustness.toml's paired study end to end from the command line
  (``quadtrack campaign robustness --samples B --engine batch``, its two systems, 8 s at 1 ms,
  three requirements, the report with Sobol' indices), at least ``--paired-sets`` parameter
  sets (default 100 000: B = 16 384 Saltelli base points, the power of 2 that makes at least
  that many, 114 688 sets); the wall time, the machine's load (uptime) beside it, and the
  split of a run's cost (below) on ``--split-runs`` runs, with what the whole study would
  take on this machine's cores at those costs; and the wall split into the runs (the
  command's own "runs in" figure) and the rest (start, cluster, report), with what the
  200 000 runs the issue names (100 000 sets; Saltelli's design takes a power of 2 of base
  points) take at the runs' rate.
* ``parts`` (not in the default set): writing one store part of 256 runs' ρ(t), the store's
  way (its strings dictionary-encoded only) against every column dictionary-encoded.
* ``idle`` (not in the default set): what an idle LocalCluster's client and workers cost,
  with engine.DASK_INTERVALS and at distributed's own intervals, alternately.
* ``client`` (not in the default set): :func:`client_costs`, the client's CPU per run in a
  real campaign (and the workers'), this checkout against ``--other`` alternately.
* ``split`` (not in the default set): a campaign run's cost as its worker and the client pay
  it (:func:`chunk_costs`: run_chunk's own path in a worker thread, the batched runner's
  call, the requirements on arrays, the figures and rows, the system time and minor page
  faults, the rows' pickling, the client's unpickling and store), medians of ``--repeats``
  fresh processes, with glibc's default malloc beside keep_freed's; ``--other CHECKOUT``
  measures another checkout alternately (before and after a change).
* ``report`` (not in the default set): the peak RSS (MiB, ``ru_maxrss``) and wall time of
  ``quadtrack campaign-report`` on the campaign folder ``--folder`` (a copy: the report is
  written into it), the report a campaign writes at its end in the client process.

``python -m quadtrack.orchestration.bench.study [memory|store|paired|split|client|idle|parts|
report ...] [--paired-sets N] [--other CHECKOUT] [--folder DIR] ...``
"""

from __future__ import annotations

import argparse
import math
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from quadtrack.paths import ROOT

from .campaigns import _rss_mb, _spec


def _maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB


def _load() -> str:
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def memory(samples: int, stop: float, workers: int = 2) -> dict:
    """The peak RSS of the client and of each worker over a campaign of ``samples`` runs."""
    from quadtrack.orchestration.campaigns.engine import Runner, run_campaign

    with tempfile.TemporaryDirectory(prefix="quadtrack_bench_memory_") as d:
        spec = _spec(Path(d), samples, stop)
        before = _rss_mb()
        t0 = time.perf_counter()
        with Runner(workers) as runner:
            out = run_campaign(spec, Path(d) / "out", client=runner.client)
            peaks = runner.client.run(_maxrss_mb)
        wall = time.perf_counter() - t0
    return {"samples": samples, "stop_time_s": stop, "runs": out.ok + out.failed,
            "failed": out.failed, "engine": out.engines, "wall_s": wall,
            "client_rss_before_mb": before, "client_peak_mb": _maxrss_mb(),
            "worker_peak_mb": sorted(peaks.values()), "load": _load()}


def store_peak(runs: int, chunk: int = 32) -> dict:
    """The peak RSS (MiB) that storing ``runs`` rows of the memory campaign's spec in parts
    of ``chunk`` adds to this process (runs.parquet and rho.parquet, merges included)."""
    from quadtrack.orchestration.campaigns import store
    from quadtrack.orchestration.campaigns.worker import METRICS

    with tempfile.TemporaryDirectory(prefix="quadtrack_bench_store_") as d:
        spec = _spec(Path(d), runs, 0.01)
        runs_store = store.PartStore(Path(d) / store.RUNS, store.runs_schema(spec.columns))
        rho = store.PartStore(Path(d) / store.RHO, store.RHO_SCHEMA)
        before, t0 = _maxrss_mb(), time.perf_counter()
        for lo in range(0, runs, chunk):
            rows = [{"sample": i, "system": "pcstsm", "status": "ok", "error": None,
                     **{c: 0.5 + i for c in spec.columns}, **{m: 0.1 * i for m in METRICS},
                     "wall_s": 0.01} for i in range(lo, min(lo + chunk, runs))]
            rho.append([{"sample": r["sample"], "system": "pcstsm", "dt_s": 0.05,
                         "rho_m": [1.0]} for r in rows])
            runs_store.append(rows)
        runs_store.compact()
        rho.compact()
    return {"runs": runs, "before_mb": before, "peak_mb": _maxrss_mb(),
            "wall_s": time.perf_counter() - t0, "load": _load()}


def part_writes(runs: int = 256, samples: int = 161, repeats: int = 7) -> dict:
    """Writing one store part of ``runs`` runs' ρ(t) (``samples`` values each, random: nearly
    all distinct, as a run's are) to memory, as the store writes it (its strings
    dictionary-encoded only: store._dictionary) and with every column dictionary-encoded
    (pyarrow's default): the fastest of ``repeats`` CPU times (ms) and the bytes."""
    import io

    import numpy as np
    import pyarrow as pa
    import pyarrow.parquet as pq

    from quadtrack.orchestration.campaigns import store

    rng = np.random.default_rng(0)
    offsets = pa.array(np.arange(0, (runs + 1) * samples, samples, dtype=np.int32))
    table = pa.table({"sample": pa.array(np.arange(runs)), "system": ["pcstsm"] * runs,
                      "dt_s": np.full(runs, 0.05),
                      "rho_m": pa.ListArray.from_arrays(offsets,
                                                        pa.array(rng.random(runs * samples)))},
                     schema=store.RHO_SCHEMA)
    out = {}
    for name, dictionary in (("store", store._dictionary(table)), ("all", True)):
        best, size = math.inf, 0
        for _ in range(repeats):
            buf = io.BytesIO()
            t0 = time.thread_time()
            pq.write_table(table, buf, use_dictionary=dictionary)
            best = min(best, time.thread_time() - t0)
            size = len(buf.getvalue())
        out[name] = {"ms": 1e3 * best, "bytes": size}
    return out


def _base_points(sets: int) -> tuple[int, int]:
    """The base points of robustness.toml's Saltelli design that make at least ``sets``
    parameter sets (a power of 2, which the design takes: 100 000 asked make 16 384 base
    points, 114 688 sets), and the sets they make."""
    from quadtrack.orchestration.campaigns.sensitivity import rows_per_base
    from quadtrack.orchestration.campaigns.spec import load_spec
    from quadtrack.orchestration.catalog.specs import spec_path

    rows = rows_per_base(len(load_spec(spec_path("robustness")).factors))
    base = 1 << max(0, math.ceil(math.log2(max(1.0, sets / rows))))
    return base, base * rows


def chunk_costs(runs: int, skip: int = 0, memory: str = "ours") -> dict:
    """A campaign worker's cost per run, as it runs: ``runs`` runs of robustness.toml from
    its run ``skip`` on, after two chunks not counted (both systems, 8 s at 1 ms, three
    requirements), in chunks of the engine's size through ``worker.run_chunk``, in a thread
    of its own as a Dask worker runs its tasks; that thread's CPU time and minor page faults
    are read around each chunk and around the calls inside it (wrapped in place, so another
    checkout's worker is measured the same way: :func:`costs_in`); then the rows are
    sent to the client and stored there (pickled, unpickled, ``engine._Recorder.record``).

    ``memory``: ``ours`` (quadtrack.process.keep_freed first, as the worker's setup calls
    it), ``none`` (glibc's default), or ``TRIM,MMAP,ARENAS`` (those mallopt settings, for a
    checkout without keep_freed). Per run, CPU (user and system) of the thread, ms: ``c_ms`` in
    batch.run_batch (the C call and its Python), ``requirements_ms`` in
    requirements.evaluate_many and the derived signals (worker._derived, where the checkout
    has it), ``rows_ms`` the rest of run_chunk (the figures, the rows), ``pickle_ms`` the
    rows' pickling (the worker's), ``client_ms`` their unpickling and storing (the
    client's); of the whole chunks, ``sys_ms`` the system CPU and ``faults`` the minor page
    faults (getrusage's system time is sampled at the clock's ticks: only the chunks' sum
    is read);
    ``peak_mib`` the process's peak RSS. Self-contained (its imports inside): it is sent as
    source to another checkout's Python."""
    import itertools
    import pickle
    import resource
    import tempfile
    import time
    from concurrent.futures import ThreadPoolExecutor
    from pathlib import Path

    from quadtrack.orchestration.campaigns import engine, requirements, worker
    from quadtrack.orchestration.campaigns.spec import load_spec
    from quadtrack.orchestration.catalog.specs import spec_path
    from quadtrack.orchestration.cosim import batch

    if memory == "ours":
        from quadtrack import process

        process.keep_freed()
    elif memory != "none":
        import ctypes

        trim, mmap, arenas = (int(x) for x in memory.split(","))
        libc = ctypes.CDLL(None)
        libc.mallopt(-1, trim)  # M_TRIM_THRESHOLD
        libc.mallopt(-3, mmap)  # M_MMAP_THRESHOLD
        libc.mallopt(-8, arenas)  # M_ARENA_MAX
    spec = load_spec(spec_path("robustness"))
    # two chunks more, one of each system, run first and not counted: the first chunk of a
    # process faults its memory in (with keep_freed the next ones fault none)
    warm = 2 * engine.CHUNK_RUNS
    todo = list(engine.chunks(list(itertools.islice(engine.iter_tasks(spec), skip,
                                                    skip + warm + runs)), engine.CHUNK_RUNS))

    def ru():
        r = resource.getrusage(resource.RUSAGE_THREAD)
        return r.ru_utime, r.ru_stime, r.ru_minflt

    spent = {"c": 0.0, "requirements": 0.0}

    def wrapped(module, name, part):
        inner = getattr(module, name)

        def timed(*a, **k):
            t0 = time.thread_time()
            try:
                return inner(*a, **k)
            finally:
                spent[part] += time.thread_time() - t0
        setattr(module, name, timed)

    def work():
        for c in todo[:2]:  # warm: each system's library, plan, monitors and memory
            worker.run_chunk(c, watch=False)
        wrapped(batch, "run_batch", "c")
        wrapped(requirements, "evaluate_many", "requirements")
        if hasattr(worker, "_derived"):
            wrapped(worker, "_derived", "requirements")
        total = [0.0, 0.0, 0.0]
        sent, made = 0.0, []
        for c in todo[2:]:
            a = (time.thread_time(), *ru()[1:])
            rows = worker.run_chunk(c, watch=False)
            b = (time.thread_time(), *ru()[1:])
            made.append(pickle.dumps(rows, protocol=pickle.HIGHEST_PROTOCOL))
            sent += time.thread_time() - b[0]
            total = [t + (y - x) for t, x, y in zip(total, a, b, strict=True)]
        return total, sent, made

    with ThreadPoolExecutor(1) as pool:  # a Dask worker runs its tasks in a thread
        (cpu, system, faults), sent, made = pool.submit(work).result()
    done = sum(len(c) for c in todo[2:])
    with tempfile.TemporaryDirectory(prefix="quadtrack_bench_split_") as d:
        rec = engine._Recorder(spec, Path(d))
        t0 = time.thread_time()
        for blob in made:
            rec.record(pickle.loads(blob))
        client = time.thread_time() - t0
    ms = 1e3 / done
    return {"runs": done, "c_ms": spent["c"] * ms, "requirements_ms": spent["requirements"] * ms,
            "rows_ms": (cpu - spent["c"] - spent["requirements"]) * ms, "sys_ms": system * ms,
            "faults": faults / done, "pickle_ms": sent * ms, "client_ms": client * ms,
            "peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def costs_in(python, cwd, function, *args) -> dict:
    """``function(*args)`` (:func:`chunk_costs`, :func:`client_costs`: self-contained) in a
    fresh process of ``python``: this checkout's, or another checkout's with ``cwd`` its
    root (the function's source is sent to it, so it measures that checkout's code)."""
    import inspect
    import json

    call = f"{function.__name__}({', '.join(repr(a) for a in args)})"
    code = (inspect.getsource(function) + "\nimport json\n"
            f"if __name__ == '__main__':\n    print(json.dumps({call}))\n")
    with tempfile.TemporaryDirectory(prefix="quadtrack_bench_costs_") as d:
        script = Path(d) / "costs.py"  # a file: a cluster's workers start from its name
        script.write_text(code)
        out = subprocess.run([str(python), str(script)], cwd=cwd, capture_output=True,
                             text=True)
    if out.returncode != 0:
        raise SystemExit(f"{call} in {cwd} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


#: chunk_costs' figures, per run, in the order printed
COSTS = ("c_ms", "requirements_ms", "rows_ms", "sys_ms", "faults", "pickle_ms", "client_ms",
         "peak_mib")


def split(runs: int, rounds: int = 1, other: Path | None = None, *,
          default_malloc: bool = True) -> dict:
    """Medians over ``rounds`` of :func:`chunk_costs` on ``runs`` runs, each round in fresh
    processes: this checkout as a campaign's worker runs it (keep_freed), this checkout
    with glibc's default, and with ``other`` (another checkout with its .venv) that checkout
    as it is and with this checkout's mallopt settings; the variants alternate within a
    round so that a loaded machine's slow phases hit them all; ``default_malloc`` False: no
    glibc-default variant of this checkout."""
    import statistics

    from quadtrack import process

    variants = {"this checkout": (sys.executable, ROOT, "ours")}
    if default_malloc:
        variants["this checkout, glibc's default malloc"] = (sys.executable, ROOT, "none")
    if other is not None:
        py = Path(other) / ".venv" / "bin" / "python"
        variants[f"{other}"] = (py, Path(other), "none")
        variants[f"{other} with keep_freed's mallopt"] = (
            py, Path(other), f"{process.KEEP_FREED},{process.MMAP_ABOVE},1")
    got: dict[str, list[dict]] = {v: [] for v in variants}
    for _ in range(rounds):
        for name, (python, cwd, memory) in variants.items():
            got[name].append(costs_in(python, cwd, chunk_costs, runs, 0, memory))
    return {name: {k: statistics.median(r[k] for r in rows) for k in COSTS} | {"runs": runs}
            for name, rows in got.items()}


def print_split(costs: dict, rounds: int) -> None:
    """One line per variant of :func:`split`."""
    for name, c in costs.items():
        worker_ms = c["c_ms"] + c["requirements_ms"] + c["rows_ms"] + c["pickle_ms"]
        print(f"  {name}: a run's CPU, {c['runs']} runs, medians of {rounds} round(s): "
              f"worker {worker_ms:.2f} ms (run_batch {c['c_ms']:.2f}, requirements "
              f"{c['requirements_ms']:.2f}, figures and rows {c['rows_ms']:.2f}, pickling "
              f"{c['pickle_ms']:.2f}; of it system {c['sys_ms']:.2f} with "
              f"{c['faults']:.1f} minor faults); the client's unpickling and store "
              f"{c['client_ms']:.2f} ms; worker peak RSS {c['peak_mib']:.0f} MiB")


def client_costs(samples: int, workers: int = 2, memory: str = "none") -> dict:
    """The client's CPU per run in a real campaign: robustness.toml at ``samples`` base
    points (``samples`` x 7 parameter sets x 2 systems, 8 s at 1 ms, three requirements) on
    a LocalCluster of ``workers`` started first (its start not counted), through
    ``engine.run_campaign``. The client's process also runs the scheduler (a LocalCluster's
    lives in its event loop thread): its CPU (``process_time``, every thread) is split into
    the main thread's (the rows received, the store: ``thread_time``) and the others' (the
    scheduler, the comms); the workers' CPU, system CPU and minor faults (``client.run``,
    every thread) beside it. Per run (ms, faults), and the client's and the largest
    worker's peak RSS (MiB); the workers' figures include each one's first chunk (its
    libraries, systems and memory made). ``memory``: ``keep``, the client keeps freed memory
    as a worker does (quadtrack.process.keep_freed; a campaign's client does not), or
    ``none``. Self-contained, as :func:`chunk_costs` (:func:`costs_in` runs it in another
    checkout)."""
    import os
    import resource
    import tempfile
    import time
    from pathlib import Path

    from quadtrack.orchestration.campaigns.engine import Runner, run_campaign
    from quadtrack.orchestration.campaigns.spec import load_spec
    from quadtrack.orchestration.catalog.specs import spec_path

    if memory == "keep":
        from quadtrack import process

        process.keep_freed()

    def usage():  # a worker's CPU, system CPU (s) and minor faults, all its threads
        r = resource.getrusage(resource.RUSAGE_SELF)
        return time.process_time(), r.ru_stime, r.ru_minflt, r.ru_maxrss / 1024

    spec = load_spec(spec_path("robustness"), samples=samples)
    with tempfile.TemporaryDirectory(prefix="quadtrack_bench_client_") as d:
        with Runner(workers) as runner:
            before = runner.client.run(usage)
            f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
            p0, t0, w0 = time.process_time(), time.thread_time(), time.perf_counter()
            out = run_campaign(spec, Path(d) / "out", client=runner.client)
            p1, t1, w1 = time.process_time(), time.thread_time(), time.perf_counter()
            f1 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
            after = runner.client.run(usage)
    runs = out.ok + out.failed
    ms = 1e3 / runs
    worker = [sum(after[k][i] - before[k][i] for k in after) for i in range(3)]
    return {"runs": runs, "failed": out.failed, "wall_s": w1 - w0,
            "client_ms": (p1 - p0) * ms, "main_ms": (t1 - t0) * ms,
            "others_ms": ((p1 - p0) - (t1 - t0)) * ms, "client_faults": (f1 - f0) / runs,
            "workers_ms": worker[0] * ms,
            "workers_sys_ms": worker[1] * ms, "workers_faults": worker[2] / runs,
            "worker_peak_mib": max(a[3] for a in after.values()),
            "client_peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "load": os.getloadavg()[0]}


def idle_costs(seconds: float = 20.0, intervals: bool = True, workers: int = 2) -> dict:
    """What an idle LocalCluster of ``workers`` costs, in cores (CPU seconds per second of
    wall): the client's process (the scheduler, the nannies, the comms) and each worker's,
    over ``seconds`` after its start; ``intervals`` False: at distributed's own periodic
    intervals (engine.DASK_INTERVALS left out). Self-contained, as :func:`chunk_costs`."""
    import os
    import time

    from quadtrack.orchestration.campaigns import engine

    if not intervals:
        for key in engine.DASK_INTERVALS:
            engine.DASK_CONFIG.pop(key, None)
    with engine.Runner(workers) as runner:
        time.sleep(3.0)  # the workers' start done
        before = runner.client.run(time.process_time)
        p0, w0 = time.process_time(), time.perf_counter()
        time.sleep(seconds)
        p1, w1 = time.process_time(), time.perf_counter()
        after = runner.client.run(time.process_time)
    wall = w1 - w0
    return {"client": (p1 - p0) / wall,
            "workers": sorted((after[k] - before[k]) / wall for k in after),
            "load": os.getloadavg()[0]}


def clients(samples: int, workers: int, rounds: int, other: Path | None) -> None:
    """:func:`client_costs` of this checkout (and with its client keeping freed memory as a
    worker does) and of ``other``, alternately, ``rounds`` each: medians printed."""
    import statistics

    variants = {"this checkout": (sys.executable, ROOT, "none"),
                "this checkout, the client keeping freed memory": (sys.executable, ROOT,
                                                                   "keep")}
    if other is not None:
        variants[str(other)] = (Path(other) / ".venv" / "bin" / "python", Path(other), "none")
    got: dict[str, list[dict]] = {v: [] for v in variants}
    for _ in range(rounds):
        for name, (python, cwd, memory) in variants.items():
            got[name].append(costs_in(python, cwd, client_costs, samples, workers, memory))
    print(f"the client of a campaign of robustness.toml at {samples} base points on "
          f"{workers} workers (cluster start not counted), medians of {rounds} round(s) per "
          f"run ({_load()} after):")
    for name, rows in got.items():
        m = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
        print(f"  {name}: {m['runs']:.0f} runs in {m['wall_s']:.1f} s; client CPU "
              f"{m['client_ms']:.2f} ms (main thread {m['main_ms']:.2f}, the scheduler and "
              f"the rest {m['others_ms']:.2f}; {m['client_faults']:.1f} minor faults); "
              f"workers' CPU {m['workers_ms']:.2f} ms, of it "
              f"system {m['workers_sys_ms']:.2f}, {m['workers_faults']:.1f} minor faults; "
              f"peak RSS client {m['client_peak_mib']:.0f} MiB, worker "
              f"{m['worker_peak_mib']:.0f} MiB")


def idle(workers: int, rounds: int) -> None:
    """:func:`idle_costs` with engine.DASK_INTERVALS and without, alternately, ``rounds``
    each, each in a fresh process: the cores an idle cluster costs, printed per round."""
    print(f"an idle LocalCluster of {workers} workers, 20 s after its start, cores used "
          "(CPU s per s of wall):")
    for _ in range(rounds):
        for on in (False, True):
            r = costs_in(sys.executable, ROOT, idle_costs, 20.0, on, workers)
            print(f"  {'engine.DASK_INTERVALS' if on else 'distributed defaults  '}: client "
                  f"{r['client']:.4f}, workers {', '.join(f'{x:.4f}' for x in r['workers'])} "
                  f"(load average {r['load']:.2f})")


def paired(sets: int, split_runs: int, workers: int) -> dict:
    """The paired study from the command line, its wall time and load, and the split."""
    base, made = _base_points(sets)
    cost = split(split_runs, default_malloc=False)["this checkout"]
    with tempfile.TemporaryDirectory(prefix="quadtrack_bench_paired_") as d:
        load_before = _load()
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-m", "quadtrack.orchestration.cli", "campaign",
                            "robustness",
                            "--samples", str(base), "--engine", "batch",
                            "--workers", str(workers), "--out", str(Path(d) / "out")],
                           cwd=ROOT, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            raise SystemExit(f"the study failed ({p.returncode}):\n{p.stderr[-2000:]}")
    # Linux: the largest RSS of any waited-for descendant (the CLI, or one of its workers)
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    summary = next((line for line in p.stdout.splitlines() if " runs in " in line), "")
    got = _RUNS_IN.search(summary)
    return {"sets": made, "runs": 2 * made, "wall_s": wall, "load_before": load_before,
            "load_after": _load(), "split": cost, "workers": workers, "peak_mb": peak,
            "summary": summary, "runs_s": float(got.group(1)) if got else math.nan}


def report_peak(folder: Path) -> dict:
    """The peak RSS (MiB) and wall time (s) of ``quadtrack campaign-report folder`` in a
    fresh process (it writes report.md, sensitivity.parquet and the figures into
    ``folder``)."""
    load_before = _load()
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "quadtrack.orchestration.cli",
                        "campaign-report", str(folder)], cwd=ROOT, capture_output=True,
                       text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"campaign-report failed ({p.returncode}):\n{p.stderr[-2000:]}")
    # Linux: the largest RSS of any waited-for child, here the one report process
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    return {"folder": str(folder), "peak_mb": peak, "wall_s": wall,
            "load_before": load_before, "load_after": _load()}


#: the campaign command's summary line: "NAME: N runs in S s (...)"
_RUNS_IN = re.compile(r" runs in ([0-9.]+) s")

#: the runs of the study the issue names: 100 000 parameter sets x 2 systems
ISSUE_RUNS = 200_000


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m quadtrack.orchestration.bench.study",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("what", nargs="*", choices=("memory", "store", "paired", "split",
                                                "client", "idle", "parts", "report"),
                    default=[])
    ap.add_argument("--memory-samples", type=int, default=1_000_000)
    ap.add_argument("--memory-stop", type=float, default=0.01)
    ap.add_argument("--store-runs", type=int, default=300_000)
    ap.add_argument("--paired-sets", type=int, default=100_000)
    ap.add_argument("--split-runs", type=int, default=512)
    ap.add_argument("--repeats", type=int, default=5,
                    help="split, client, idle: fresh processes of each variant")
    ap.add_argument("--other", type=Path, help="split: another checkout (with .venv/ and "
                    "its FMUs: a git worktree of an older commit), measured alternately")
    ap.add_argument("--client-samples", type=int, default=128,
                    help="client: robustness.toml's base points (x 14 runs)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--folder", type=Path, help="report: a campaign folder (a copy: the "
                    "report is written into it)")
    args = ap.parse_args(argv)
    if "report" in args.what and args.folder is None:
        ap.error("report needs --folder")
    what = args.what or ["memory", "store", "paired"]
    if "split" in what:
        costs = split(args.split_runs, args.repeats, args.other)
        print(f"split of a campaign run (robustness.toml, 8 s at 1 ms, three requirements: "
              f"run_chunk in a worker thread; {_load()} after):")
        print_split(costs, args.repeats)
    if "client" in what:
        clients(args.client_samples, args.workers, args.repeats, args.other)
    if "idle" in what:
        idle(args.workers, args.repeats)
    if "memory" in what:
        m = memory(args.memory_samples, args.memory_stop, args.workers)
        print(f"memory: {m['runs']:,} runs of {m['stop_time_s']:g} s ({m['failed']} failed, "
              f"engine {m['engine']}) on {args.workers} workers in {m['wall_s']:.0f} s; "
              f"peak RSS: client {m['client_peak_mb']:.0f} MiB (before the campaign "
              f"{m['client_rss_before_mb']:.0f}), workers "
              f"{', '.join(f'{x:.0f}' for x in m['worker_peak_mb'])} MiB ({m['load']})")
    if "parts" in what:
        m = part_writes()
        print(f"a store part of 256 runs' rho(t), written: the store's way (strings "
              f"dictionary-encoded) {m['store']['ms']:.2f} ms, {m['store']['bytes']:,} bytes; "
              f"every column dictionary-encoded {m['all']['ms']:.2f} ms, "
              f"{m['all']['bytes']:,} bytes ({_load()})")
    if "report" in what:
        m = report_peak(args.folder)
        print(f"campaign-report {m['folder']}: peak RSS {m['peak_mb']:.0f} MiB in "
              f"{m['wall_s']:.0f} s (before: {m['load_before']}; after: {m['load_after']})")
    if "store" in what:
        m = store_peak(args.store_runs)
        print(f"store: {m['runs']:,} rows in parts of 32 in {m['wall_s']:.0f} s; peak RSS "
              f"{m['peak_mb']:.0f} MiB, {m['peak_mb'] - m['before_mb']:+.0f} MiB over the "
              f"process before it ({m['load']})")
    if "paired" in what:
        r = paired(args.paired_sets, args.split_runs, args.workers)
        s = r["split"]
        worker = s["c_ms"] + s["requirements_ms"] + s["rows_ms"] + s["pickle_ms"]
        per_run = (worker + s["client_ms"]) / 1e3  # s of CPU a run, the client's included
        print(f"paired study of robustness.toml from the command line: {r['sets']:,} "
              f"parameter sets x 2 systems = {r['runs']:,} runs of 8 s at 1 ms, "
              f"{args.workers} workers: {r['wall_s'] / 60:.1f} min "
              f"(before: {r['load_before']}; after: {r['load_after']}); the largest process's "
              f"peak RSS {r['peak_mb']:.0f} MiB; {r['summary']}")
        print_split({"this checkout": s}, 1)
        print(f"  requirements {100 * s['requirements_ms'] / worker:.0f} % of a worker's run, "
              f"{s['requirements_ms'] / s['c_ms']:.2f}x the stepping")
        rest = r["wall_s"] - r["runs_s"]  # start, cluster, report: not per run
        print(f"  of the wall: the runs {r['runs_s']:.0f} s, the rest (start, cluster, "
              f"report) {rest:.0f} s; at the runs' rate {ISSUE_RUNS:,} runs (100 000 sets, "
              f"the Saltelli design takes {r['sets']:,}) would take "
              f"{(r['runs_s'] * ISSUE_RUNS / r['runs'] + rest) / 60:.1f} min")
        n = 2 * _base_points(100_000)[1]
        print(f"  the 100 000-set study ({n:,} runs) at that cost on {args.workers} free "
              f"cores: {n * per_run / args.workers / 60:.1f} min (stepping alone "
              f"{n * s['c_ms'] / 1e3 / args.workers / 60:.1f} min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
