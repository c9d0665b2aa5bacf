"""``quadtrack verify`` (``make verify``): the paper's claims checked by runs, a claims table
into --out (campaigns/verify.py)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from quadtrack import process
from quadtrack.contract.errors import UsageError

from ..build import ensure_fmus
from ..cosim import Interrupted, Limits, folder_problem
from .campaign import _interrupted, _warn


def cmd_verify(args) -> int:
    """The folder and the counts checked first; a signal ends it with every run stored (the
    same command resumes)."""
    from ..campaigns import verify

    limits = Limits.parse(args.limit)
    workers = limits.workers(args.workers, "--workers", _warn)
    for value, name, least in ((args.samples, "--samples", 1), (args.budget, "--budget", 1),
                               (args.runs, "--runs", 1), (args.points, "--points", 2)):
        if value < least:
            raise UsageError(f"{name} {value}: at least {least}")
    limits.check("samples", max(args.samples, args.budget * args.runs, args.points ** 2),
                 "--samples")
    problem = folder_problem(args.out, "--out")
    if problem:
        raise UsageError(problem)
    ensure_fmus()
    t0 = time.perf_counter()
    try:
        rows = verify.verify(args.out, samples=args.samples, budget=args.budget,
                             points=args.points, runs=args.runs, workers=workers,
                             recheck_files=args.recheck_files,
                             progress=lambda text: print(text, file=sys.stderr, flush=True))
    except BaseException as exc:
        if not (isinstance(exc, Interrupted) or process.interruption(exc)):
            raise
        return _interrupted("the runs so far are", Path(args.out))
    if process.pending():
        return _interrupted("the runs so far are", Path(args.out))
    for r in rows:
        print(f"{r.verdict:>24}: {r.claim}")
    print(f"claims table: {Path(args.out) / 'claims.md'} (data: claims.json); "
          f"{time.perf_counter() - t0:.0f} s")
    return 0 if all(r.verdict != "fails" for r in rows) else 1
