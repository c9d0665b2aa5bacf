"""``quadtrack``: the command line of the project (conventions follow fmpy's CLI).

    quadtrack build                  build every block FMU and the assembled QuadrotorTracking.fmu
    quadtrack simulate SYSTEM.ssd    run a system with our master, write a CSV
    quadtrack simulate MODEL.fmu     run one FMU on its own (same master, same options)
    quadtrack reproduce              every paper scenario; tables, figures and report into out/
    quadtrack linearize              python-control checks of the inner and outer loops
    quadtrack variables              the variables of every FMU (Markdown)
    quadtrack demo                   the ground scenario in-process, errors printed over time
    quadtrack campaign SPEC.toml     a Monte-Carlo campaign on Dask workers, into --out DIR
    quadtrack campaign-report DIR    DIR/report.md again from the stored runs
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .linearize.cli import add_arguments as linearize_arguments
from .paths import BUILD_DIR, ROOT

FMU_DIR = BUILD_DIR


def _positive(text: str) -> float:
    v = float(text)
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number")
    return v


def _finite(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return v


def _count(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = -1
    if v < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number >= 0")
    return v


def _bar(fraction: float, width: int = 30) -> str:
    n = int(round(fraction * width))
    return "[" + "#" * n + "." * (width - n) + f"] {fraction:4.0%}"


def fmus_stale() -> bool:
    """True if an FMU is missing or older than the code it packs."""
    from quadtrack.fmus.blocks import entries

    sources = [p for d in ("contract", "plant", "controllers", "fmus", "fmus/native", "fmus/shim")
               for p in (ROOT / d).iterdir() if p.suffix in (".py", ".c", ".h")]
    newest = max(p.stat().st_mtime for p in sources)
    names = [f.name for f in entries()]
    if shutil.which("gcc"):  # the native twins (fmus/native/) and their assembled FMU
        from quadtrack.fmus.native.build import TWINS

        names += [t.model_identifier for t in TWINS] + ["QuadrotorTrackingNative"]
    for name in names:
        p = FMU_DIR / f"{name}.fmu"
        if not p.exists() or p.stat().st_mtime < newest:
            return True
    return not (FMU_DIR / "QuadrotorTracking.fmu").exists()


def build(dest: Path = FMU_DIR, quiet: bool = False) -> int:
    """Block FMUs (in a subprocess: see fmus/build.py), the native C twins of every block and
    their assembled FMU (where gcc is found), then the container FMU."""
    proc = subprocess.run([sys.executable, "-m", "quadtrack.fmus.build", "-d", str(dest)], cwd=ROOT,
                          capture_output=quiet, text=True)
    if proc.returncode != 0:
        if quiet:
            print(proc.stdout, proc.stderr, file=sys.stderr)
        return proc.returncode
    if shutil.which("gcc"):
        native = subprocess.run([sys.executable, "-m", "quadtrack.fmus.native.build", "-d",
                                 str(dest)],
                                cwd=ROOT, capture_output=True, text=True)
        if native.returncode != 0:
            print(native.stdout, native.stderr, file=sys.stderr)
            return native.returncode
        from .native import build_native_container

        path = build_native_container(dest)
        if not quiet:
            print(native.stdout.strip())
            print(f"built {path}")
    elif not quiet:
        print("no gcc: skipped the native twins (<Block>C.fmu) and QuadrotorTrackingNative.fmu")
    from .container import build_container
    from .master import System
    from .systems import system_file

    system = System.load(system_file("pcstsm", "ground"), fmu_dir=dest)
    path = build_container(system, dest / "QuadrotorTracking.fmu")
    if not quiet:
        print(f"built {path}")
    return 0


def ensure_fmus() -> None:
    if fmus_stale():
        print("building the FMUs (fmus/build/) ...", flush=True)
        if build(quiet=True) != 0:
            raise SystemExit("error: the FMU build failed")


def cmd_build(args) -> int:
    return build(Path(args.dest))


INPUT_SUFFIXES = (".ssd", ".ssv", ".fmu")

EXIT_FAILED, EXIT_USAGE = 1, 2
EXIT_SIGNAL = {signal.SIGINT: 130, signal.SIGTERM: 143}  # 128 + the signal, as a shell has it


def output_problem(path: Path, inputs=()) -> str | None:
    """Why results cannot be written to ``path``, found before the run, or None: it is a
    folder, an input of the run (one of ``inputs``, or any .ssd/.ssv/.fmu), or its folder
    does not exist or refuses a new file (tried for real: permissions, a read-only file
    system such as /sys, root's rights)."""
    if path.is_dir():
        return f"--output-file {path} is a folder"
    if path.suffix.lower() in INPUT_SUFFIXES:
        return f"--output-file {path} would overwrite an input ({path.suffix} file)"
    for i in inputs:
        try:
            if path.exists() and Path(i).exists() and path.samefile(i):
                return f"--output-file {path} is the input {i}"
        except OSError:
            pass
    folder = path.parent
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist"
        return f"--output-file {path}: {folder} {what}"
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".probe", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        return f"--output-file {path}: cannot create a file in {folder} ({exc.strerror})"
    return None


def write_results(res, path: Path) -> tuple[Path | None, str | None]:
    """Write ``res`` to ``path`` (atomically); if that fails, to a new file in the temp dir.
    Returns (where it went, the error of the first attempt or None)."""
    try:
        return res.write_csv(path), None
    except OSError as exc:
        error = f"cannot write {path}: {exc.strerror or exc}"
    try:
        fd, rescue = tempfile.mkstemp(prefix=f"quadtrack-{path.stem}-", suffix=path.suffix)
        os.close(fd)
        return res.write_csv(rescue), error
    except OSError as exc:
        return None, f"{error}; nor in {tempfile.gettempdir()}: {exc.strerror or exc}"


def _terminate(signum, frame):
    """SIGTERM outside the run: unwind (temporary files are removed on the way, the FMU
    folders at exit)."""
    raise SystemExit(EXIT_SIGNAL[signal.SIGTERM])


def cmd_simulate(args) -> int:
    old = signal.signal(signal.SIGTERM, _terminate)
    try:
        return _simulate(args)
    except KeyboardInterrupt:  # outside the run (loading, writing): nothing half-written
        print("\ninterrupted", file=sys.stderr)
        return EXIT_SIGNAL[signal.SIGINT]
    finally:
        signal.signal(signal.SIGTERM, old)




class UsageError(Exception):
    """Bad options or files, found before anything runs (exit status 2)."""


def start_value_pairs(items) -> dict[str, float]:
    """``--start-values`` as given (lists of strings, one list per flag) -> {name: value}.
    Each flag takes NAME VALUE pairs (fmpy's form); the flag may be repeated."""
    out = {}
    for group in items or []:
        if len(group) % 2:
            raise UsageError(f"--start-values takes NAME VALUE pairs; got {len(group)} words "
                             f"({' '.join(group)})")
        for name, value in zip(group[::2], group[1::2], strict=True):
            try:
                v = float(value)
            except ValueError:
                raise UsageError(f"start value {name}={value!r} is not a number") from None
            if not math.isfinite(v):
                raise UsageError(f"start value {name}={value!r} is not finite")
            out[name] = v
    return out


def load_system(args):
    """The System of ``args.system`` (.ssd, or one .fmu as a one-component system) with the
    parameter sets and start values applied. UsageError on any problem."""
    from .master import System
    from .ssp import SystemFileError

    start = start_value_pairs(args.start_values)
    try:
        if args.system.suffix.lower() == ".fmu":
            if args.parameters:
                raise UsageError("--parameters applies to a system file (.ssd), not an FMU")
            return System.single_fmu(args.system, start)
        return System.load(args.system, args.parameters or [], start)
    except SystemFileError as exc:
        raise UsageError(str(exc)) from exc


def validation_problems(system) -> list[str]:
    """fmpy's validation of every FMU file of ``system``: ``"file: problem"`` lines."""
    from fmpy.validation import validate_fmu

    problems = []
    for path in dict.fromkeys(c.fmu.path for c in system.components.values()):
        try:
            found = validate_fmu(str(path))
        except Exception as exc:  # noqa: BLE001 - fmpy raises several kinds for a broken FMU
            found = [f"{type(exc).__name__}: {exc}"]
        problems += [f"{path.name}: {str(p).strip()}" for p in found]
    return problems


def run_options(args, system) -> dict:
    """The master's options (quadtrack.orchestration.master.Cosimulation) from the simulate
    flags."""
    from .inputs import InputFile, InputFileError
    from .ssp import SystemFileError

    opts = {"echo_level": 0 if args.debug_logging else 2}
    if args.fmi_logging:
        opts["fmi_logger"] = lambda message: print(f"[FMI] {message}", file=sys.stderr)
    if args.output_variables:
        try:
            opts["outputs"] = system.columns_for(args.output_variables)
        except SystemFileError as exc:
            raise UsageError(str(exc)) from exc
    if args.input_file:
        try:
            opts["inputs"] = InputFile.read(args.input_file, system)
        except InputFileError as exc:
            raise UsageError(str(exc)) from exc
    return opts


def _simulate(args) -> int:
    from .master import Interrupted, MasterError, simulate, stop_on_signals
    from .results import partial_path

    if args.system.resolve().is_relative_to(ROOT):
        ensure_fmus()
    out = args.output_file
    try:
        if not args.stop_time > args.start_time:
            raise UsageError(f"--stop-time {args.stop_time:g} must be after --start-time "
                             f"{args.start_time:g}")
        system = load_system(args)
        inputs = [args.system, *(args.parameters or []),
                  *{c.source for c in system.desc.components}]
        if args.input_file:
            inputs.append(args.input_file)
        problem = output_problem(out, inputs) or _grid_problem(system, args)
        if problem:
            raise UsageError(problem)
        if args.validate:
            problems = validation_problems(system)
            if problems:
                raise UsageError(f"{len(problems)} problem(s) found by fmpy's validation:\n  "
                                 + "\n  ".join(problems))
        options = run_options(args, system)
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE

    def progress(f):
        print("\r" + _bar(f), end="", file=sys.stderr, flush=True)

    show = not args.quiet and sys.stderr.isatty()  # no carriage returns into logs and pipes
    t0 = time.perf_counter()
    try:
        with stop_on_signals() as stop:
            res = simulate(system, args.stop_time, step=args.step,
                           output_interval=args.output_interval, mode=args.mode,
                           start_time=args.start_time, progress=progress if show else None,
                           max_retries=args.max_retries, stop=stop, **options)
    except Interrupted as exc:
        print(f"\ninterrupted at t = {exc.time:.9g} s" if show
              else f"interrupted at t = {exc.time:.9g} s", file=sys.stderr)
        _save_partial(exc.results, out, partial_path(out))
        return EXIT_SIGNAL.get(exc.signum, EXIT_FAILED)
    except MasterError as exc:
        print(f"\nerror: {exc}" if show else f"error: {exc}", file=sys.stderr)
        _save_partial(exc.results, out, partial_path(out))
        return EXIT_FAILED
    wall = time.perf_counter() - t0
    if show:
        print(file=sys.stderr)
    where, error = write_results(res, out)
    if error:
        print(f"error: {error}", file=sys.stderr)
        if where is not None:
            print(f"the results are saved in {where}", file=sys.stderr)
        return EXIT_FAILED
    span = args.stop_time - args.start_time
    print(f"{system.name}: {span:g} s in {wall:.2f} s wall "
          f"(real-time factor {span / max(wall, 1e-9):.1f}), {args.mode}, step {args.step:g} s")
    print(f"wrote {where} ({len(res)} rows, {len(res.names)} columns)")
    if all(n in res for q in "xyz" for n in (q, f"target_{q}")):  # --output-variables may drop
        from . import metrics

        print(f"distance convergence time (2 cm): "
              f"{metrics.distance_convergence_time(res):.3f} s, "
              f"|rho - rho_d| at t = {res.time[-1]:g} s: "
              f"{abs(metrics.distance_error(res)[-1]):.4f} m")
    if args.show_plot:
        from .plots import show_signals

        show_signals(res, title=f"{system.name} ({args.system.name})")
    return 0


def _grid_problem(system, args) -> str | None:
    """The time grid and the record size checked before any FMU is loaded, or None."""
    from .master import MasterError, check_record_size, time_grid

    try:
        _, _, rows = time_grid(args.start_time, args.stop_time, args.step,
                               args.output_interval)
        names = args.output_variables or system.output_columns()
        check_record_size(rows, 1 + len(names))
    except MasterError as exc:
        return str(exc)
    return None


def _save_partial(res, out: Path, path: Path) -> None:
    """The rows of a run that stopped early go to ``path`` (``<stem>.partial.csv``), never
    over ``out``; nothing is written when nothing real was recorded."""
    if res is None or not len(res):
        print(f"no results were recorded; {out} is unchanged", file=sys.stderr)
        return
    where, error = write_results(res, path)
    if error:
        print(f"error: {error}", file=sys.stderr)
    if where is not None:
        print(f"partial results up to t = {res.time[-1]:.9g} s: {where} ({out} is unchanged)",
              file=sys.stderr)


def cmd_reproduce(args) -> int:
    from .campaign import Job, WorkerExitError, run_all
    from .report import write_report
    from .scenarios import all_scenarios
    from .tables import to_markdown, write_tables

    if args.route == "master":
        ensure_fmus()
    out = Path(args.out)
    jobs = [Job(sc, route=args.route, step=args.step, output_interval=args.output_interval)
            for sc in all_scenarios(args.stop_time)]
    t0 = time.perf_counter()

    def progress(done, total, outcome):
        status = "ok" if outcome.error is None else "FAILED"
        print(f"\r{_bar(done / total)} {outcome.job.scenario.name:<26} {status}", end="",
              file=sys.stderr, flush=True)

    show = sys.stderr.isatty()  # no carriage returns into logs and pipes
    failed = []
    try:
        outcomes = run_all(jobs, workers=args.workers, progress=progress if show else None)
    except WorkerExitError as exc:  # every run is there; the failure is reported at the end
        outcomes = exc.outcomes
        failed.append(f"process pool: {exc}")
    if show:
        print(file=sys.stderr)
    print(f"{len(jobs)} runs in {time.perf_counter() - t0:.1f} s ({args.route})")
    results = {}
    for o in outcomes:
        if o.error is not None:
            failed.append(f"{o.job.scenario.name}: {o.error}")
        if o.results is not None and len(o.results):
            results[o.job.scenario.name] = o.results
            o.results.write_csv(out / "results" / f"{o.job.scenario.name}.csv")
    extra = []
    if args.linearize:
        try:
            from .linearize import report_section

            extra.append(report_section(out / "linearize"))
        except Exception as exc:  # noqa: BLE001 - the report is still written without it
            failed.append(f"linearization section: {type(exc).__name__}: {exc}")
    if args.sensed:
        try:
            from .sensing import report_section as sensed_section

            extra.append(sensed_section(out, route=args.route, stop_time=args.stop_time,
                                        step=args.step))
        except Exception as exc:  # noqa: BLE001 - the report is still written without it
            failed.append(f"sensed section: {type(exc).__name__}: {exc}")
    write_tables(results, out / "tables")
    report = write_report(results, out, extra_sections=extra)
    from .tables import build_tables

    for table in build_tables(results):
        print()
        print(to_markdown(table))
    print(f"\nreport: {report}")
    for f in failed:
        print(f"error: {f}", file=sys.stderr)
    return 1 if failed else 0


def cmd_linearize(args) -> int:
    from .linearize.cli import run

    return run(args)


def cmd_variables(args) -> int:
    from .docs import variables_markdown

    print(variables_markdown())
    return 0


def cmd_demo(args) -> int:
    from .inprocess import SimulationError, run
    from .metrics import RHO_D, attitude_error_inf, distance
    from .scenarios import scenario

    sc = scenario(args.case, args.variation, "pcstsm", args.stop_time)
    try:
        res = run(sc, step=args.step)
    except SimulationError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    err = distance(res) - RHO_D
    att = attitude_error_inf(res)
    print(f"{sc.name}: in-process, fixed step {args.step:g} s, {args.stop_time:g} s")
    print(f"{'t [s]':>8} {'rho - rho_d [m]':>16} {'|e_att| [rad]':>14}")
    every = max(1, int(round(args.print_every / args.step)))
    for i in range(0, len(res), every):
        print(f"{res.time[i]:8.3f} {err[i]:16.5f} {att[i]:14.5f}")
    return 0


def _uses_project_fmus(spec: Path) -> bool:
    """True if a system of the spec takes its FMUs from fmus/build (no fmu_dir of its own)."""
    import tomllib

    try:
        systems = tomllib.loads(spec.read_text()).get("system", [])
    except (OSError, tomllib.TOMLDecodeError):
        return False  # load_spec reports it
    return any(isinstance(s, dict) and not s.get("fmu_dir") for s in systems)


def cmd_campaign(args) -> int:
    from .campaigns.engine import CampaignError, run_campaign
    from .campaigns.report import write_report
    from .campaigns.spec import SpecError, load_spec

    if args.workers is not None and args.workers < 0:
        print(f"error: --workers {args.workers}: expected 0 (serial) or more", file=sys.stderr)
        return 2
    if _uses_project_fmus(args.spec):
        ensure_fmus()
    try:
        spec = load_spec(args.spec)
    except SpecError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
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
    except CampaignError as exc:
        print(f"\nerror: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"\ninterrupted: the finished runs are in {args.out}; the same command resumes",
              file=sys.stderr)
        return 130
    finally:
        if bar is not None:
            bar.close()
    report = write_report(args.out)
    print(f"{spec.name}: {out.ok + out.failed} runs in {out.wall_s:.1f} s ({out.ok} ok, "
          f"{out.failed} failed), {out.skipped} already stored; total {out.total}")
    for line in out.failures[:10]:
        print(f"failed: {line.splitlines()[0]}")
    print(f"results: {Path(args.out) / 'runs.parquet'}\nreport: {report}")
    return 0


def cmd_campaign_report(args) -> int:
    from .campaigns.report import write_report

    try:
        print(f"report: {write_report(args.dir)}")
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


def _simulate_parser(sub) -> None:
    """``quadtrack simulate``: the options of ``fmpy simulate`` and the master's own."""
    from .master import MAX_RETRIES
    from .schedule import MODES

    p = sub.add_parser("simulate", help="simulate an SSP system (or one FMU) with our master",
                       description="Options follow `fmpy simulate` (README.md lists them).")
    p.add_argument("system", type=Path,
                   help="system structure file (.ssd), or one FMU (.fmu) run on its own")
    p.add_argument("--parameters", nargs="*", type=Path, metavar="SSV",
                   help="parameter set files (.ssv) applied in order (systems only)")
    p.add_argument("--start-time", type=_finite, default=0.0, help="s (default 0)")
    p.add_argument("--stop-time", type=_positive, default=20.0, help="s (default 20)")
    p.add_argument("--step", type=_positive, default=1e-3, help="communication step, s")
    p.add_argument("--output-interval", type=_positive, default=None,
                   help="recording interval, s (default: every step)")
    p.add_argument("--start-values", nargs="+", action="append", metavar="NAME VALUE",
                   help="NAME VALUE pairs (Component.name for a system); repeatable")
    p.add_argument("--output-variables", nargs="+", metavar="NAME",
                   help="record only these outputs (plus time): contract names or "
                        "Component.variable")
    p.add_argument("--input-file", type=Path, metavar="CSV",
                   help="drive unconnected inputs from a CSV (time first, fmpy's rules)")
    p.add_argument("--mode", choices=MODES, default="gauss-seidel")
    p.add_argument("--output-file", type=Path, default=Path("result.csv"))
    p.add_argument("--validate", action="store_true",
                   help="validate every FMU with fmpy first; stop on any problem")
    p.add_argument("--show-plot", action="store_true", help="plot the recorded signals")
    p.add_argument("--debug-logging", action="store_true",
                   help="print every FMU log message to stderr as it comes (default: only "
                        "messages worse than Warning)")
    p.add_argument("--fmi-logging", action="store_true",
                   help="print every FMI call the master makes to stderr")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--max-retries", type=_count, default=MAX_RETRIES, metavar="N",
                   help="retry a step an FMU discards with h/2, h/4, ... up to N times "
                   f"(default {MAX_RETRIES}; 0: stop at the first Discard)")
    p.set_defaults(func=cmd_simulate)


def _campaign_parsers(sub) -> None:
    """``quadtrack campaign`` and ``quadtrack campaign-report``."""
    p = sub.add_parser("campaign", help="a Monte-Carlo campaign of a TOML spec on Dask workers")
    p.add_argument("spec", type=Path, help="campaign spec (.toml, see docs/campaigns.md)")
    p.add_argument("--out", type=Path, required=True,
                   help="results folder; running again on it resumes")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes of the local cluster (default: cores; 0: serial)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="use a running Dask scheduler, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--save-traces", action="store_true",
                   help="also store every run's record (DIR/traces/)")
    p.set_defaults(func=cmd_campaign)

    p = sub.add_parser("campaign-report", help="write DIR/report.md again from DIR's runs")
    p.add_argument("dir", type=Path, help="a campaign's --out folder")
    p.set_defaults(func=cmd_campaign_report)


def parser() -> argparse.ArgumentParser:
    from .scenarios import VARIATIONS

    ap = argparse.ArgumentParser(prog="quadtrack", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build", help="build the FMUs into fmus/build/")
    p.add_argument("--dest", default=str(FMU_DIR), help="output folder (default fmus/build)")
    p.set_defaults(func=cmd_build)
    _simulate_parser(sub)

    p = sub.add_parser("reproduce", help="every paper scenario: tables, figures, report")
    p.add_argument("--out", default="out", help="output folder (default out/)")
    p.add_argument("--stop-time", type=_positive, default=20.0)
    p.add_argument("--step", type=_positive, default=1e-3)
    p.add_argument("--output-interval", type=_positive, default=1e-2)
    p.add_argument("--route", choices=("master", "inprocess"), default="master",
                   help="master: our master over the FMUs (default); inprocess: the models")
    p.add_argument("--workers", type=int, default=None, help="parallel runs (default: cores)")
    p.add_argument("--no-linearize", dest="linearize", action="store_false",
                   help="leave the linearization section out of the report")
    p.add_argument("--no-sensed", dest="sensed", action="store_false",
                   help="leave the sensed-target section (sensor grades) out of the report")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("linearize", help="python-control checks of the loops")
    linearize_arguments(p)  # linearize's own options, --quick and --no-fmu included
    p.set_defaults(func=cmd_linearize)

    p = sub.add_parser("variables", help="print the variables of every FMU")
    p.set_defaults(func=cmd_variables)

    p = sub.add_parser("demo", help="the ground scenario in-process; errors over time")
    p.add_argument("--case", choices=("ground", "aerial"), default="ground")
    p.add_argument("--variation", choices=tuple(VARIATIONS), default="disturbed")
    p.add_argument("--stop-time", type=_positive, default=10.0)
    p.add_argument("--step", type=_positive, default=1e-3)
    p.add_argument("--print-every", type=_positive, default=0.25)
    p.set_defaults(func=cmd_demo)

    _campaign_parsers(sub)
    return ap


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
