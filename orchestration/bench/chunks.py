"""What a campaign's worker spends on a run beside the batched runner's C call (issue 29),
this checkout against another one: figures printed, never asserted.

Each round starts a fresh process per variant that runs the first ``--runs`` runs of
robustness.toml (both systems, 8 s at 1 ms, its three requirements) in chunks of the
engine's size through ``worker.run_chunk``, in a thread of its own as a Dask worker runs its
tasks, and reads that thread's CPU times and minor page faults (``getrusage``, RUSAGE_THREAD)
around each chunk and around each call of ``batch.run_batch`` inside it (wrapped in place,
which works in both checkouts). Printed per variant: medians over the rounds, per run, of
the user CPU inside run_batch (the C call, with its own Python), the user CPU of the rest
(figures, requirements, the rows), the system CPU and the minor faults of the whole chunk,
and the process's peak RSS.

The variants: this checkout as a campaign's worker runs it (``quadtrack.process.keep_freed``
first, as worker.dask_setup calls it), this checkout without that call, and, with
``--other CHECKOUT`` (a git worktree of an older commit with its own .venv), that checkout
as it is and with the same two mallopt settings. The variants alternate within a round, so
that a loaded machine's slow phases hit them all.

    git worktree add --detach /tmp/before REV   # its .venv and FMUs too (bench.compare says how)
    python -m quadtrack.orchestration.bench.chunks --other /tmp/before --rounds 5

This file is run as a script by the other checkout's Python (``--one``), so it imports only
what both have: the engine's chunks, the worker's run_chunk, the batched runner.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

_KEYS = ("c_user_ms", "rest_user_ms", "sys_ms", "faults", "peak_mib")


def _keep_freed(mode: str) -> None:
    """``ours``: quadtrack.process.keep_freed; ``TRIM,MMAP``: those two mallopt settings
    through ctypes (a checkout without keep_freed); ``none``: glibc's default."""
    if mode == "ours":
        from quadtrack import process

        process.keep_freed()
    elif mode != "none":
        import ctypes

        trim, mmap = (int(x) for x in mode.split(","))
        libc = ctypes.CDLL(None)
        libc.mallopt(-1, trim)  # M_TRIM_THRESHOLD
        libc.mallopt(-3, mmap)  # M_MMAP_THRESHOLD


def one(runs: int, skip: int, memory: str) -> dict:
    """Per run: the user CPU (ms) in run_batch and around it, the system CPU (ms) and minor
    faults of the chunks, in a worker thread; the peak RSS (MiB) of the process."""
    import itertools
    import resource
    from concurrent.futures import ThreadPoolExecutor

    from quadtrack.orchestration.campaigns.engine import CHUNK_RUNS, chunks, iter_tasks
    from quadtrack.orchestration.campaigns.spec import load_spec
    from quadtrack.orchestration.campaigns.worker import run_chunk
    from quadtrack.orchestration.catalog.specs import spec_path
    from quadtrack.orchestration.cosim import batch

    _keep_freed(memory)
    spec = load_spec(spec_path("robustness"))
    todo = list(chunks(list(itertools.islice(iter_tasks(spec), skip, skip + runs)),
                       CHUNK_RUNS))
    inner = [0.0]
    run_batch = batch.run_batch

    def ru():
        r = resource.getrusage(resource.RUSAGE_THREAD)
        return r.ru_utime, r.ru_stime, r.ru_minflt

    def timed(*a, **k):
        u0 = ru()[0]
        try:
            return run_batch(*a, **k)
        finally:
            inner[0] += ru()[0] - u0

    def work():
        for c in todo[:2]:  # warm: each system's library, plan and monitors
            run_chunk(c[:4], watch=False)
        batch.run_batch = timed
        inner[0] = 0.0
        a = ru()
        done = sum(len(run_chunk(c, watch=False)) for c in todo)
        b = ru()
        return done, [y - x for x, y in zip(a, b, strict=True)]

    with ThreadPoolExecutor(1) as pool:  # a Dask worker runs its tasks in a thread
        done, (user, system, faults) = pool.submit(work).result()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"runs": done, "c_user_ms": 1e3 * inner[0] / done,
            "rest_user_ms": 1e3 * (user - inner[0]) / done, "sys_ms": 1e3 * system / done,
            "faults": faults / done, "peak_mib": peak}


def _round(python: Path, cwd: Path, runs: int, skip: int, memory: str) -> dict:
    out = subprocess.run(["nice", "-n", "10", str(python), str(Path(__file__).resolve()),
                          "--one", "--runs", str(runs), "--skip", str(skip),
                          "--memory", memory], cwd=cwd, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m quadtrack.orchestration.bench.chunks",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--other", type=Path, help="another checkout (with .venv/ and its FMUs)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--runs", type=int, default=512)
    ap.add_argument("--skip", type=int, default=0, help="start at this run of the design")
    ap.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--memory", default="ours", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one:
        print(json.dumps(one(args.runs, args.skip, args.memory)))
        return 0
    here = Path(__file__).resolve().parents[2]
    variants = {"this checkout, keep_freed": (Path(sys.executable), here, "ours"),
                "this checkout, glibc's default": (Path(sys.executable), here, "none")}
    if args.other is not None:
        from quadtrack import process

        same = f"{process.KEEP_FREED},{process.MMAP_ABOVE}"
        other = (args.other / ".venv" / "bin" / "python", args.other.resolve())
        variants[f"{args.other}, glibc's default"] = (*other, "none")
        variants[f"{args.other}, the same mallopt"] = (*other, same)
    got: dict[str, list[dict]] = {v: [] for v in variants}
    for _ in range(args.rounds):
        for name, (python, cwd, memory) in variants.items():
            got[name].append(_round(python, cwd, args.runs, args.skip, memory))
    import os

    print(f"{args.runs} runs of robustness.toml through run_chunk in a worker thread, "
          f"{args.rounds} alternating rounds, medians per run (load average "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())} at the end):")
    for name, rows in got.items():
        m = {k: statistics.median(r[k] for r in rows) for k in _KEYS}
        print(f"  {name}: run_batch user {m['c_user_ms']:.3f} ms, the rest user "
              f"{m['rest_user_ms']:.3f} ms, system {m['sys_ms']:.3f} ms, "
              f"{m['faults']:.1f} minor faults; peak RSS {m['peak_mib']:.0f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
