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
from ..catalog import default_out, spec_path


def _uses_project_fmus(spec: Path) -> bool:
    """True if a system of the spec takes its FMUs from the FMU folder (no fmu_dir of its
    own)."""
    try:
        systems = tomllib.loads(spec.read_text()).get("system", [])
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False  # load_spec reports it
    return any(isinstance(s, dict) and not s.get("fmu_dir") for s in systems)


def dry_run_lines(spec, out: Path) -> list[str]:
    """What ``quadtrack campaign`` would run: systems, factors, runs, and where."""
    lines = [f"{spec.name}: {len(spec.systems)} system(s) × {spec.samples} {spec.method} "
             f"samples (seed {spec.seed}) = {spec.samples * len(spec.systems)} runs of "
             f"{spec.stop_time:g} s at {spec.step:g} s steps ({spec.mode})"]
    lines += [f"  system {s.name} ({s.label}): {s.ssd}"
              + (f" + {', '.join(Path(p).name for p in s.ssv)}" if s.ssv else "")
              for s in spec.systems]
    for f in spec.factors:
        if f.law == "scale":
            law = f"×{f.a:g} … ×{f.b:g} of {', '.join(f'{n:g}' for n in f.nominal)}"
        elif f.law == "normal":
            law = f"normal {f.a:g} ± {f.b:g} in [{f.low:g}, {f.high:g}]"
        else:
            law = f"uniform {f.a:g} … {f.b:g}"
        lines.append(f"  varies {', '.join(f.targets)}: {law}")
    lines.append(f"results would go to {out} (dry run: nothing ran)")
    return lines


def cmd_campaign(args) -> int:
    if args.workers is not None and args.workers < 0:
        raise UsageError(f"--workers {args.workers}: expected 0 (serial) or more")
    path = spec_path(args.spec)
    if _uses_project_fmus(path):
        ensure_fmus()
    spec = load_spec(path, samples=args.samples, stop_time=args.stop_time)
    out = Path(args.out) if args.out else default_out(spec.name, args.samples, args.stop_time)
    if args.dry_run:
        print("\n".join(dry_run_lines(spec, out)))
        return 0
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

    def dashboard(link):
        print(f"Dask dashboard: {link}", file=sys.stderr, flush=True)

    try:
        done = run_campaign(spec, out, workers=args.workers, scheduler=args.scheduler,
                            save_traces=args.save_traces, progress=progress,
                            on_dashboard=dashboard)
    except KeyboardInterrupt:
        print(f"\ninterrupted: the finished runs are in {out}; the same command resumes",
              file=sys.stderr)
        return 130
    finally:
        if bar is not None:
            bar.close()
    report = write_campaign_report(out)
    print(f"{spec.name}: {done.ok + done.failed} runs in {done.wall_s:.1f} s ({done.ok} ok, "
          f"{done.failed} failed), {done.skipped} already stored; total {done.total}")
    for line in done.failures[:10]:
        print(f"failed: {line.splitlines()[0]}")
    print(f"results: {out / 'runs.parquet'}\nreport: {report}")
    return 0


def cmd_campaign_report(args) -> int:
    try:
        print(f"report: {write_campaign_report(args.dir)}")
    except FileNotFoundError as exc:
        raise UsageError(str(exc)) from exc
    return 0
