"""``quadtrack campaign`` (a Monte-Carlo campaign on Dask workers) and ``quadtrack
campaign-report`` (its report again from the stored runs)."""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

from quadtrack.contract.errors import UsageError

from ..build import ensure_fmus
from ..campaigns.engine import run_campaign
from ..campaigns.report import write_campaign_report
from ..campaigns.spec import load_spec


def _uses_project_fmus(spec: Path) -> bool:
    """True if a system of the spec takes its FMUs from the FMU folder (no fmu_dir of its
    own)."""
    try:
        systems = tomllib.loads(spec.read_text()).get("system", [])
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False  # load_spec reports it
    return any(isinstance(s, dict) and not s.get("fmu_dir") for s in systems)


def cmd_campaign(args) -> int:
    if args.workers is not None and args.workers < 0:
        raise UsageError(f"--workers {args.workers}: expected 0 (serial) or more")
    if _uses_project_fmus(args.spec):
        ensure_fmus()
    spec = load_spec(args.spec)
    bar = None

    def progress(done, failed, total):
        nonlocal bar
        if not sys.stderr.isatty():  # a progress bar on a terminal only, never in logs
            return
        if bar is None:
            from tqdm import tqdm

            # runs already stored (a resume) are the initial count, not part of the rate
            bar = tqdm(total=total, initial=done, unit="run", file=sys.stderr,
                       dynamic_ncols=True)
        bar.update(done - bar.n)
        bar.set_postfix(failed=failed, refresh=False)

    try:
        out = run_campaign(spec, args.out, workers=args.workers, scheduler=args.scheduler,
                           save_traces=args.save_traces, progress=progress)
    except KeyboardInterrupt:
        print(f"\ninterrupted: the finished runs are in {args.out}; the same command resumes",
              file=sys.stderr)
        return 130
    finally:
        if bar is not None:
            bar.close()
    report = write_campaign_report(args.out)
    print(f"{spec.name}: {out.ok + out.failed} runs in {out.wall_s:.1f} s ({out.ok} ok, "
          f"{out.failed} failed), {out.skipped} already stored; total {out.total}")
    for line in out.failures[:10]:
        print(f"failed: {line.splitlines()[0]}")
    print(f"results: {Path(args.out) / 'runs.parquet'}\nreport: {report}")
    return 0


def cmd_campaign_report(args) -> int:
    try:
        print(f"report: {write_campaign_report(args.dir)}")
    except FileNotFoundError as exc:
        raise UsageError(str(exc)) from exc
    return 0
