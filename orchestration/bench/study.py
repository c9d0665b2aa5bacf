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
  that many, 114 688 sets); the wall time, the machine's load
  (uptime) beside it, and the split of a run's cost measured on ``--split-runs`` runs in this
  process: stepping (the batched runner, one thread), figures, requirements (rtamt, as on
  main) and the store (one part per chunk), with what the whole study would take on this
  machine's cores at those costs; and the wall split into the runs (the command's own "runs
  in" figure) and the rest (start, cluster, report), with what the 200 000 runs the issue
  names (100 000 sets; Saltelli's design takes a power of 2 of base points) take at the
  runs' rate.

``python -m quadtrack.orchestration.bench.study [memory|store|paired ...] [--paired-sets N] ...``
"""

from __future__ import annotations

import argparse
import itertools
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


def split(spec, runs: int) -> dict:
    """CPU seconds per run of each part of a campaign run (this thread's CPU time, which
    the other jobs of a loaded machine do not enter), on the first ``runs`` runs of ``spec``
    (chunks of the engine's size, one thread): stepping, figures, requirements, store."""
    from quadtrack.orchestration.analysis import metrics
    from quadtrack.orchestration.campaigns import requirements, store
    from quadtrack.orchestration.campaigns.engine import CHUNK_RUNS, chunks, iter_tasks
    from quadtrack.orchestration.campaigns.worker import _row, _system
    from quadtrack.orchestration.cosim import batch

    cost = dict.fromkeys(("stepping", "figures", "requirements", "store"), 0.0)
    done = 0
    for ref in spec.systems:  # warm: each System loaded, its plan made, the library loaded
        warm = next(t for t in iter_tasks(spec) if t.system.name == ref.name)
        batch.run_batch(_system(warm), [dict(warm.values)], 10 * warm.step, warm.step,
                        None, warm.mode, threads=1)
    with tempfile.TemporaryDirectory(prefix="quadtrack_bench_split_") as d:
        runs_store = store.PartStore(Path(d) / store.RUNS, store.runs_schema(
            spec.columns, [r.column for r in spec.requirements]))
        for chunk in chunks(itertools.islice(iter_tasks(spec), runs), CHUNK_RUNS):
            first = chunk[0]
            t0 = time.thread_time()
            got = batch.run_batch(_system(first), [dict(t.values) for t in chunk],
                                  first.stop_time, first.step, first.output_interval,
                                  first.mode, threads=1)
            t1 = time.thread_time()
            rows = []
            for t, res in zip(chunk, got.outcomes, strict=True):
                a = time.thread_time()
                metrics.figures(res, t.rho_d, t.band)
                b = time.thread_time()
                requirements.evaluate(t.requirements, res, t.rho_d, t.band,
                                      t.output_interval, [])
                c = time.thread_time()
                cost["figures"] += b - a
                cost["requirements"] += c - b
                row = _row(t, res, None, time.perf_counter())  # wall_s: not used here
                row.pop("_rho", None), row.pop("_rho_dt", None)
                rows.append(row)
            t2 = time.thread_time()
            runs_store.append(rows)
            cost["store"] += time.thread_time() - t2
            cost["stepping"] += t1 - t0
            done += len(chunk)
    # _row evaluates the figures and requirements again: only the timed calls are counted
    return {k: v / done for k, v in cost.items()} | {"runs": done}


def paired(sets: int, split_runs: int, workers: int) -> dict:
    """The paired study from the command line, its wall time and load, and the split."""
    from quadtrack.orchestration.campaigns.spec import load_spec
    from quadtrack.orchestration.catalog.specs import spec_path

    base, made = _base_points(sets)
    cost = split(load_spec(spec_path("robustness")), split_runs)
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


#: the campaign command's summary line: "NAME: N runs in S s (...)"
_RUNS_IN = re.compile(r" runs in ([0-9.]+) s")

#: the runs of the study the issue names: 100 000 parameter sets x 2 systems
ISSUE_RUNS = 200_000


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m quadtrack.orchestration.bench.study",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("what", nargs="*", choices=("memory", "store", "paired"), default=[])
    ap.add_argument("--memory-samples", type=int, default=1_000_000)
    ap.add_argument("--memory-stop", type=float, default=0.01)
    ap.add_argument("--store-runs", type=int, default=300_000)
    ap.add_argument("--paired-sets", type=int, default=100_000)
    ap.add_argument("--split-runs", type=int, default=64)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    what = args.what or ["memory", "store", "paired"]
    if "memory" in what:
        m = memory(args.memory_samples, args.memory_stop, args.workers)
        print(f"memory: {m['runs']:,} runs of {m['stop_time_s']:g} s ({m['failed']} failed, "
              f"engine {m['engine']}) on {args.workers} workers in {m['wall_s']:.0f} s; "
              f"peak RSS: client {m['client_peak_mb']:.0f} MiB (before the campaign "
              f"{m['client_rss_before_mb']:.0f}), workers "
              f"{', '.join(f'{x:.0f}' for x in m['worker_peak_mb'])} MiB ({m['load']})")
    if "store" in what:
        m = store_peak(args.store_runs)
        print(f"store: {m['runs']:,} rows in parts of 32 in {m['wall_s']:.0f} s; peak RSS "
              f"{m['peak_mb']:.0f} MiB, {m['peak_mb'] - m['before_mb']:+.0f} MiB over the "
              f"process before it ({m['load']})")
    if "paired" in what:
        r = paired(args.paired_sets, args.split_runs, args.workers)
        s = r["split"]
        per_run = s["stepping"] + s["figures"] + s["requirements"] + s["store"]
        print(f"paired study of robustness.toml from the command line: {r['sets']:,} "
              f"parameter sets x 2 systems = {r['runs']:,} runs of 8 s at 1 ms, "
              f"{args.workers} workers: {r['wall_s'] / 60:.1f} min "
              f"(before: {r['load_before']}; after: {r['load_after']}); the largest process's "
              f"peak RSS {r['peak_mb']:.0f} MiB; {r['summary']}")
        print(f"  a run's CPU cost, one thread, on {s['runs']} runs: stepping "
              f"{1e3 * s['stepping']:.2f} ms, figures {1e3 * s['figures']:.2f} ms, "
              f"requirements {1e3 * s['requirements']:.2f} ms, store {1e3 * s['store']:.2f} "
              f"ms; requirements {100 * s['requirements'] / per_run:.0f} % of it, "
              f"{s['requirements'] / s['stepping']:.1f}x the stepping")
        rest = r["wall_s"] - r["runs_s"]  # start, cluster, report: not per run
        print(f"  of the wall: the runs {r['runs_s']:.0f} s, the rest (start, cluster, "
              f"report) {rest:.0f} s; at the runs' rate {ISSUE_RUNS:,} runs (100 000 sets, "
              f"the Saltelli design takes {r['sets']:,}) would take "
              f"{(r['runs_s'] * ISSUE_RUNS / r['runs'] + rest) / 60:.1f} min")
        n = 2 * _base_points(100_000)[1]
        print(f"  the 100 000-set study ({n:,} runs) at that cost on {args.workers} free "
              f"cores: {n * per_run / args.workers / 60:.1f} min (stepping alone "
              f"{n * s['stepping'] / args.workers / 60:.1f} min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
