"""``quadtrack envelope``: a spec's envelope maps (envelope.py), each a campaign of its own on
the batched engine, with its report (the heat maps, zero contours and diverged cells)."""

from __future__ import annotations

from pathlib import Path

from quadtrack import process
from quadtrack.contract.errors import UsageError

from ..build import ensure_fmus
from ..campaigns import envelope
from ..campaigns.engine import check_folder, run_campaign
from ..campaigns.report import write_campaign_report
from ..campaigns.spec import load_spec
from ..catalog import spec_path
from ..cosim import Interrupted, Limits, folder_problem
from .campaign import _interrupted, _uses_project_fmus, _warn, say_rechecked


def cmd_envelope(args) -> int:
    """Every map asked for (``--map``, default all of the spec's) checked, folder included,
    before the first runs; a signal ends it with the finished runs stored (the same command
    resumes)."""
    limits = Limits.parse(args.limit)
    workers = limits.workers(args.workers, "--workers", _warn)
    path = spec_path(args.spec)
    if _uses_project_fmus(path):
        ensure_fmus()
    spec = load_spec(path, limits)
    names = args.map or [m["name"] for m in spec.envelopes]
    if not names:
        envelope.entry(spec, None)  # SpecError: the spec has no map
    if args.out and len(names) > 1:
        raise UsageError(f"--out takes one map; give --map NAME (the spec has "
                         f"{', '.join(names)})")
    if args.points is not None:
        limits.check("samples", args.points * args.points, "--points")
    plans = []
    for name in names:
        m = envelope.map_spec(spec, name, args.points)
        out = Path(args.out) if args.out else envelope.default_out(spec, name, args.points)
        problem = folder_problem(out, "--out")
        if problem:
            raise UsageError(problem)
        check_folder(m, out, args.recheck_files)
        plans.append((m, out))
    for m, out in plans:
        try:
            done = run_campaign(m, out, workers=workers, engine=args.engine,
                                recheck_files=args.recheck_files)
        except BaseException as exc:
            if not (isinstance(exc, Interrupted) or process.interruption(exc)):
                raise
            return _interrupted("the finished runs are", out)
        if process.pending():
            return _interrupted("the finished runs are", out)
        say_rechecked(done)
        report = write_campaign_report(out)
        print(f"{m.name}: {done.ok + done.failed} runs in {done.wall_s:.1f} s ({done.ok} ok, "
              f"{done.failed} failed), {done.skipped} already stored; total {done.total}")
        print(f"figure: {out / 'figures' / 'envelope.png'}\nreport: {report}")
    return 0
