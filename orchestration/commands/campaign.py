"""``quadtrack campaign`` (a Monte-Carlo campaign on Dask workers), ``quadtrack
campaign-report`` (its report again from the stored runs) and ``quadtrack falsify`` (the worst
case of a requirement in a spec's box, on the same engine)."""

from __future__ import annotations

import sys
import tomllib
from dataclasses import replace
from pathlib import Path

from quadtrack import process
from quadtrack.contract.errors import UsageError

from ..analysis.html_report import report_line
from ..build import ensure_fmus
from ..campaigns.engine import check_folder, files_changed, growing, run_campaign
from ..campaigns.recheck import RECHECK_RUNS, named_files
from ..campaigns.report import write_campaign_report
from ..campaigns.spec import load_spec
from ..catalog import default_out, spec_path
from ..cosim import Interrupted, Limits, folder_problem
from ..cosim.validate import whole


def _uses_project_fmus(spec: Path) -> bool:
    """True if a system of the spec takes its FMUs from the FMU folder (no fmu_dir of its
    own)."""
    try:
        systems = tomllib.loads(spec.read_text(encoding="utf-8-sig")).get("system", [])
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False  # load_spec reports it
    return isinstance(systems, list) and any(isinstance(s, dict) and not s.get("fmu_dir")
                                             for s in systems)


def _warn(text: str) -> None:
    print(f"warning: {text}", file=sys.stderr)


def say_rechecked(done) -> None:
    """The line of a campaign run (:class:`~..campaigns.engine.CampaignOutcome` ``done``)
    whose folder's changed files were rechecked, if they were."""
    if done.rechecked is not None:
        r = done.rechecked
        print(f"rechecked {r['total_runs']} stored runs with the changed file(s) "
              f"{named_files(list(r['files']))}: every value the same; their "
              "digests recorded (campaign.json rechecks)")


def dry_run_lines(spec, out: Path, recheck_files: bool = False) -> list[str]:
    """What ``quadtrack campaign`` would run: systems, factors, runs, and where (and, with
    ``recheck_files``, the recheck of the files that changed)."""
    if spec.method == "saltelli":  # Saltelli's design: N base points, N·(D + 2) sets
        design = (f"Saltelli's design: {spec.samples} base points × ({len(spec.factors)} + 2), "
                  f"seed {spec.seed}")
    else:
        design = f"{spec.method} design, seed {spec.seed}"
    lines = [f"{spec.name}: {len(spec.systems)} system(s) × {spec.points} parameter sets "
             f"({design}) = "
             f"{spec.points * len(spec.systems)} runs of {spec.stop_time:g} s at "
             f"{spec.step:g} s steps ({spec.mode})"]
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
    held = growing(spec, out)
    if held is not None:  # the folder holds the first samples: only the others would run
        had = replace(spec, samples=held).points * len(spec.systems)
        lines.append(f"  grows {out} from {held} to {spec.samples} samples: the "
                     f"{spec.points * len(spec.systems) - had} runs beyond its {had}")
    changed = files_changed(spec, out) if recheck_files else []
    if changed:
        lines.append(f"  rechecks up to {RECHECK_RUNS} stored runs of each system with the "
                     f"{len(changed)} changed file(s) first: {named_files(changed)}")
    lines.append(f"results would go to {out} (dry run: nothing ran)")
    return lines


def _interrupted(what: str, out: Path) -> int:
    """A campaign or a search stopped by a signal (any error it raised once the signal came,
    :func:`quadtrack.process.interruption`): where its results are, and 128 + the signal."""
    process.acted()
    signum = process.received() or 2
    print(f"\ninterrupted ({process.signal_name(signum)}): {what} in {out}; the same command "
          "resumes", file=sys.stderr)
    return process.exit_status(signum)


def cmd_campaign(args) -> int:
    """The spec, the limits, the folder and the workers checked before any run; a signal
    ends it with every finished run stored (the same command resumes)."""
    limits = Limits.parse(args.limit)
    workers = limits.workers(args.workers, "--workers", _warn)
    if args.out:
        problem = folder_problem(args.out, "--out")
        if problem:
            raise UsageError(problem)
    path = spec_path(args.spec)
    if _uses_project_fmus(path):
        ensure_fmus()
    spec = load_spec(path, limits, samples=args.samples, stop_time=args.stop_time)
    out = Path(args.out) if args.out else default_out(spec.name, args.samples, args.stop_time)
    problem = folder_problem(out, "--out")
    if problem:
        raise UsageError(problem)
    check_folder(spec, out, args.recheck_files)
    if args.dry_run:
        print("\n".join(dry_run_lines(spec, out, args.recheck_files)))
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
        done = run_campaign(spec, out, workers=workers, scheduler=args.scheduler,
                            save_traces=args.save_traces, progress=progress,
                            connect_timeout=args.connect_timeout, on_dashboard=dashboard,
                            engine=args.engine, recheck_files=args.recheck_files)
    except BaseException as exc:
        if not (isinstance(exc, Interrupted) or process.interruption(exc)):
            raise
        return _interrupted("the finished runs are", out)
    finally:
        if bar is not None:
            bar.close()
    if process.pending():  # a signal that a layer below swallowed (Dask's client catches
        # KeyboardInterrupt in places) still stops the command here, its runs stored
        return _interrupted("the finished runs are", out)
    say_rechecked(done)
    report = write_campaign_report(out)
    print(f"{spec.name}: {done.ok + done.failed} runs in {done.wall_s:.1f} s ({done.ok} ok, "
          f"{done.failed} failed), {done.skipped} already stored; total {done.total}")
    print("engine: " + ", ".join(f"{name} {how}" for name, how in done.engines.items()))
    for line in done.failures[:10]:
        print(f"failed: {line.splitlines()[0]}")
    print(f"results: {out / 'runs.parquet'}\n{report_line(report)}")
    return 0


def campaign_folder(given) -> Path:
    """The folder of ``campaign-report DIR``: DIR itself, or for a shipped spec's short name
    that is not a folder here, where ``quadtrack campaign NAME`` puts its runs (the spec's
    own count and stop time; a quick try with --samples or --stop-time has its own folder)."""
    from ..catalog import shipped_specs

    path = Path(given)
    specs = shipped_specs()
    if path.exists() or str(given) not in specs:
        return path
    raw = tomllib.loads(specs[str(given)].read_text(encoding="utf-8"))
    folder = default_out(str(raw.get("name", given)))
    if not folder.exists():
        raise UsageError(f"{given}: no campaign of that spec in {folder} yet (run `quadtrack "
                         f"campaign {given}` first; a quick try with --samples or --stop-time "
                         "is in its own folder: give that)")
    return folder


def cmd_campaign_report(args) -> int:
    """DIR/report.md again: DIR must hold a campaign's runs, every part readable, and take
    new files; all checked before anything is written."""
    from ..campaigns import store

    args.dir = campaign_folder(args.dir)
    try:
        store.read_runs(args.dir)
    except FileNotFoundError as exc:
        raise UsageError(str(exc)) from exc
    problem = folder_problem(args.dir, "campaign-report")
    if problem:
        raise UsageError(problem)
    print(report_line(write_campaign_report(args.dir)))
    return 0


def cmd_falsify(args) -> int:
    """``quadtrack falsify``: the ARCH-COMP protocol on one requirement in a spec's box."""
    from ..campaigns.falsify import WORST, csv_path, falsify
    from ..campaigns.falsify_report import write_report

    limits = Limits.parse(args.limit)
    workers = limits.workers(args.workers, "--workers", _warn)
    whole(args.budget, "--budget", 1)
    whole(args.runs, "--runs", 1)
    if args.seed is not None:
        whole(args.seed, "--seed", 0)
    limits.check("samples", args.budget, "--budget")
    limits.check("samples", args.budget * args.runs, "--runs x --budget")
    problem = folder_problem(args.out, "--out")  # unwritable: exit 2 before anything loads
    if problem:
        raise UsageError(problem)
    path = spec_path(args.spec)
    if _uses_project_fmus(path):
        ensure_fmus()
    spec = load_spec(path)
    shown = [0]

    def progress(done, total):
        if sys.stderr.isatty() and done > shown[0]:  # a terminal only, never into logs
            shown[0] = done
            print(f"\r{done}/{total} evaluations at most", end="", file=sys.stderr, flush=True)

    try:
        out = falsify(spec, args.requirement, args.out, budget=args.budget,
                      system=args.system, seed=args.seed, runs=args.runs, until=args.until,
                      optimizer=args.optimizer, workers=workers, scheduler=args.scheduler,
                      progress=progress, limits=limits, engine=args.engine,
                      recheck_files=args.recheck_files)
    except BaseException as exc:
        if not process.interruption(exc):
            raise
        return _interrupted("the evaluations so far are", args.out)
    if shown[0]:
        print(file=sys.stderr)
    report = write_report(args.out)
    print(f"{spec.name}: {out.requirement} on {out.system}, {args.runs} run(s) of each method, "
          f"budget {out.budget}; {out.simulated} runs simulated in {out.wall_s:.1f} s (the "
          "validation included), the rest already stored")
    for name, st in out.stats.items():
        sims = (f"simulations to the first violation: mean {st.mean_simulations:.4g}, "
                f"median {st.median_simulations:.4g}" if st.k else "no violation found")
        print(f"  {name}: FR {st.k}/{len(st.runs)}; {sims}; lowest robustness "
              f"{min(st.best):.6g}")
    c = out.comparison
    print(f"  Fisher's exact test on FR: p = {c.fisher_p:.3g}; Mann-Whitney U on simulations "
          f"to violation: p = {c.mannwhitney_p:.3g}")
    bad = [v for v in out.validations if not v.agrees]
    print(f"counterexamples simulated again through the Python FMUs: {len(out.validations)}, "
          + ("every one with the same robustness" if not bad else
             f"{len(bad)} DIFFERENT: " + ", ".join(f"{v.method} run {v.run}: {v.batch:.6g} "
                                                    f"against {v.replay:.6g}" for v in bad)))
    best = out.search.values[out.search.best]
    print(f"worst replayed: robustness {out.replayed:.6g}"
          + ("" if out.replayed == best else f" (DIFFERENT from {best:.6g})"))
    folder = Path(args.out)
    print(f"validation CSV: {', '.join(str(csv_path(folder, m)) for m in out.stats)}\n"
          f"worst: {folder / WORST}\n{report_line(report)}")
    return 1 if bad else 0
