"""``quadtrack``: the command line of the project (conventions follow fmpy's CLI).

    quadtrack build                  build every FMU (block FMUs, native twins, assembled FMUs)
    quadtrack simulate SYSTEM        run a system (short name or .ssd) with our master, write a CSV
    quadtrack simulate MODEL.fmu     run one FMU on its own (same master, same options)
    quadtrack systems                the shipped systems (short names) and parameter sets
    quadtrack reproduce              every paper scenario; tables, figures and report into out/
    quadtrack linearize              python-control checks of the inner and outer loops
    quadtrack variables              the variables of every FMU (Markdown)
    quadtrack demo                   the ground scenario in-process, errors printed over time
    quadtrack campaign SPEC.toml     a Monte-Carlo campaign on Dask workers, into --out DIR
    quadtrack campaign-report DIR    DIR/report.md again from the stored runs

This module parses the arguments and dispatches to the subcommand's body
(:mod:`quadtrack.orchestration.commands`), inside the one error boundary of :func:`main`: a
:class:`~quadtrack.contract.errors.UsageError` prints ``error: ...`` and exits 2, a
:class:`~quadtrack.contract.errors.RunError` prints ``error: ...`` and exits 1; a traceback only
with ``--traceback``.
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys
from pathlib import Path

from quadtrack.contract.errors import QuadtrackError, RunError, UsageError
from quadtrack.paths import BUILD_DIR

from .linearize.cli import add_arguments as linearize_arguments

EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 1, 2, 130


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


def _whole(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = 0
    if v < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number >= 1")
    return v


def _count(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = -1
    if v < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number >= 0")
    return v


class _Help(argparse.RawDescriptionHelpFormatter):
    """Every option's help ends with its default, unless the help already names it or there
    is none to show (a flag, or None: the help then says what happens without the option)."""

    def _get_help_string(self, action):
        text = action.help or ""
        d = action.default
        shown = not (d is None or d is argparse.SUPPRESS or d == [] or action.nargs == 0)
        if shown and action.option_strings and "default" not in text:
            text += " (default: %(default)s)"
        return text


class _Words(argparse.Action):
    """A list option (``nargs``), remembered as the last one given: a positional argument
    written after it is taken back from its words (:func:`_positional_after_list`)."""

    def __call__(self, parser, namespace, values, option_string=None):
        if self.const == "append":
            setattr(namespace, self.dest, [*(getattr(namespace, self.dest) or []), values])
        else:
            setattr(namespace, self.dest, values)
        namespace._last_list = (self.dest, self.const == "append")


def _positional_after_list(p: argparse.ArgumentParser, args, dest: str, belongs=None) -> None:
    """``quadtrack simulate --parameters heavy pcstsm``: the list option took the positional
    ``dest`` as one of its words; give it back (the last word of the last list option),
    unless ``belongs(option dest, word)`` says the word is the option's own."""
    if getattr(args, dest, None) is not None:
        return
    last = getattr(args, "_last_list", None)
    words = getattr(args, last[0]) if last else None
    group = words[-1] if words and last[1] else words
    if not group or (belongs is not None and belongs(last[0], group[-1])):
        p.error(f"the following arguments are required: {dest}")
    setattr(args, dest, group.pop())
    if last[1] and not group:
        words.pop()


def _simulate_parser(sub) -> None:
    """``quadtrack simulate``: the options of ``fmpy simulate`` and the master's own."""
    from quadtrack.orchestration.cosim import MAX_RETRIES, MODES

    p = sub.add_parser("simulate", help="simulate an SSP system (or one FMU) with our master",
                       description="Run a system through our master and write its results as "
                       "CSV (time first). Options follow `fmpy simulate`; SYSTEM may also be "
                       "written after the list options.", formatter_class=_Help)
    p.add_argument("system", nargs="?",
                   help="a shipped system's short name (quadtrack systems lists them), a system "
                        "structure file (.ssd), or one FMU (.fmu) run on its own")
    p.add_argument("--parameters", nargs="+", action=_Words, metavar="SSV",
                   help="parameter sets applied in order (systems only): shipped short names "
                        "(heavy, sensor-poor, ...; quadtrack systems lists them) or .ssv files "
                        "(default: the sets the system file binds)")
    p.add_argument("--start-time", type=_finite, default=0.0, help="start time, s")
    p.add_argument("--stop-time", type=_positive, default=20.0, help="stop time, s")
    p.add_argument("--step", type=_positive, default=1e-3,
                   help="fixed communication step, s; it must divide the run")
    p.add_argument("--output-interval", type=_positive, default=None,
                   help="recording interval, s, a multiple of the step (default: every step)")
    p.add_argument("--start-values", nargs="+", action=_Words, const="append",
                   metavar="NAME VALUE",
                   help="parameter or input start values, NAME VALUE pairs (Component.name in "
                        "a system); repeatable (default: the system files' and the FMUs' "
                        "values)")
    p.add_argument("--output-variables", nargs="+", action=_Words, metavar="NAME",
                   help="record only these outputs (plus time): contract names or "
                        "Component.variable (default: every output)")
    p.add_argument("--qualified-names", action="store_true",
                   help="name every column Component.variable (QuadrotorPlant.x), the same "
                        "in every system (without it: the contract name, qualified only "
                        "where two components output the same name)")
    p.add_argument("--input-file", type=Path, metavar="CSV",
                   help="drive unconnected inputs from a CSV, time first, fmpy's rules "
                        "(default: inputs keep their start values)")
    p.add_argument("--mode", choices=MODES, default="gauss-seidel",
                   help="co-simulation scheme: gauss-seidel (each controller reads outputs "
                        "computed at the same instant) or jacobi (every FMU reads the last "
                        "step's outputs)")
    p.add_argument("--output-file", type=Path, default=Path("result.csv"), metavar="CSV",
                   help="result file, written atomically; a run that stops early writes "
                        "<stem>.partial.csv instead")
    p.add_argument("--plot-file", type=Path, default=None, metavar="FILE",
                   help="also plot the recorded signals into FILE (.png, .svg or .pdf; "
                        "more than six panels: FILE-2.png, ..., or pages of one PDF; "
                        "default: no plot)")
    p.add_argument("--validate", action="store_true",
                   help="validate every FMU with fmpy first; stop on any problem")
    p.add_argument("--show-plot", action="store_true",
                   help="plot the recorded signals in a window (needs a display)")
    p.add_argument("--debug-logging", action="store_true",
                   help="instantiate the FMUs with debug logging on and print every FMU log "
                        "message to stderr as it comes (without it: only messages worse than "
                        "Warning)")
    p.add_argument("--fmi-logging", action="store_true",
                   help="print every FMI call the master makes to stderr")
    p.add_argument("--quiet", action="store_true",
                   help="no progress bar (it is shown only when stderr is a terminal)")
    p.add_argument("--max-retries", type=_count, default=MAX_RETRIES, metavar="N",
                   help="retry a step an FMU discards with h/2, h/4, ... up to N times "
                   "(0: stop at the first Discard)")
    p.set_defaults(func="simulate:cmd_simulate")


def _campaign_parsers(sub) -> None:
    """``quadtrack campaign`` and ``quadtrack campaign-report``."""
    p = sub.add_parser("campaign", help="a Monte-Carlo campaign of a TOML spec on Dask workers",
                       description="Run every system of a campaign spec on the same sampled "
                       "parameter sets; store one row per run in OUT/runs.parquet and write "
                       "OUT/report.md. Running the same command again resumes.",
                       formatter_class=_Help)
    p.add_argument("spec",
                   help="a shipped spec's short name (robustness, aerial, sensed; quadtrack "
                        "systems lists them) or a spec file (.toml, see docs/campaigns.md)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="results folder; running again on it resumes (default: "
                        "out/campaigns/NAME, NAME the spec's name with the overrides)")
    p.add_argument("--samples", type=_whole, default=None, metavar="N",
                   help="run N samples, fewer for a quick try (default: the spec's count)")
    p.add_argument("--stop-time", type=_positive, default=None, metavar="T",
                   help="stop every run at T s, sooner for a quick try (default: the spec's "
                        "stop time)")
    p.add_argument("--dry-run", action="store_true",
                   help="check the spec against the FMUs and print what would run; run "
                        "nothing")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes of the local cluster (default: one per core; 0: "
                        "serially in this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="use a running Dask scheduler, e.g. tcp://127.0.0.1:8786 (default: "
                        "a local cluster)")
    p.add_argument("--save-traces", action="store_true",
                   help="also store every run's record (DIR/traces/)")
    p.set_defaults(func="campaign:cmd_campaign")

    p = sub.add_parser("campaign-report", help="write DIR/report.md again from DIR's runs",
                       formatter_class=_Help)
    p.add_argument("dir", type=Path, help="a campaign's --out folder")
    p.set_defaults(func="campaign:cmd_campaign_report")


def parser() -> argparse.ArgumentParser:
    from quadtrack.orchestration.catalog import CASES, VARIATIONS
    from quadtrack.orchestration.cosim import ROUTES

    ap = argparse.ArgumentParser(prog="quadtrack", description=__doc__, formatter_class=_Help)
    ap.add_argument("--version", action="version", version=f"quadtrack {_version()}")
    ap.add_argument("--traceback", action="store_true",
                    help="on an error, show the Python traceback too")
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build", help="build every FMU into the FMU folder", formatter_class=_Help)
    p.add_argument("--dest", default=str(BUILD_DIR), help="output folder")
    p.set_defaults(func="tools:cmd_build")
    _simulate_parser(sub)

    p = sub.add_parser("reproduce", help="every paper scenario: tables, figures, report",
                       formatter_class=_Help)
    p.add_argument("--out", default="out", help="output folder")
    p.add_argument("--stop-time", type=_positive, default=20.0, help="stop time of every run, s")
    p.add_argument("--step", type=_positive, default=1e-3, help="communication step, s")
    p.add_argument("--output-interval", type=_positive, default=1e-2,
                   help="recording interval, s (the tables' and figures' resolution)")
    p.add_argument("--route", choices=ROUTES, default="master",
                   help="master: our master over the FMUs; inprocess: the models")
    p.add_argument("--workers", type=int, default=None,
                   help="parallel runs (default: one per core)")
    p.add_argument("--no-linearize", dest="linearize", action="store_false",
                   help="leave the linearization section out of the report")
    p.add_argument("--no-sensed", dest="sensed", action="store_false",
                   help="leave the sensed-target section (sensor grades) out of the report")
    p.set_defaults(func="reproduce:cmd_reproduce")

    p = sub.add_parser("linearize", help="python-control checks of the loops",
                       formatter_class=_Help)
    linearize_arguments(p)  # linearize's own options, --quick and --no-fmu included
    p.set_defaults(func="tools:cmd_linearize")

    p = sub.add_parser("systems", help="list the shipped systems, parameter sets and campaign "
                       "specs", formatter_class=_Help)
    p.set_defaults(func="tools:cmd_systems")

    p = sub.add_parser("variables", help="print the variables of every FMU",
                       formatter_class=_Help)
    p.set_defaults(func="tools:cmd_variables")

    p = sub.add_parser("demo", help="the ground scenario in-process; errors over time",
                       formatter_class=_Help)
    p.add_argument("--case", choices=CASES, default="ground", help="the paper's case")
    p.add_argument("--variation", choices=tuple(VARIATIONS), default="disturbed",
                   help="nominal, disturbed (the paper's d1, d2), heavy or light (plant m, I "
                        "×1.3 or ×0.7, with d1, d2)")
    p.add_argument("--stop-time", type=_positive, default=10.0, help="stop time, s")
    p.add_argument("--step", type=_positive, default=1e-3, help="communication step, s")
    p.add_argument("--print-every", type=_positive, default=0.25,
                   help="print the errors every this many s")
    p.set_defaults(func="reproduce:cmd_demo")

    _campaign_parsers(sub)
    return ap


def _is_parameter_set(dest: str, word: str) -> bool:
    """True if ``word`` of the option ``dest`` names a parameter set, not a system."""
    if dest != "parameters":
        return False
    from quadtrack.orchestration.catalog import parameter_sets

    return word in parameter_sets() or word.lower().endswith(".ssv")


def _version() -> str:
    from quadtrack import __version__

    return __version__


def _command(name: str):
    """The subcommand body ``"module:function"`` of :mod:`quadtrack.orchestration.commands`
    (imported only when that subcommand runs, so ``--help`` stays quick)."""
    module, _, function = name.partition(":")
    return getattr(importlib.import_module(f"quadtrack.orchestration.commands.{module}"),
                   function)


def main(argv=None) -> int:
    """Run ``quadtrack`` with ``argv`` (default: the command line); the exit status."""
    ap = parser()
    args = ap.parse_args(argv)
    if args.command == "simulate":
        sub = next(a for a in ap._actions if a.dest == "command").choices["simulate"]
        _positional_after_list(sub, args, "system", _is_parameter_set)
    try:
        return _command(args.func)(args)
    except QuadtrackError as exc:
        if args.traceback:
            raise
        print(f"error: {exc}", file=sys.stderr)
        if isinstance(exc, UsageError):
            return EXIT_USAGE
        if isinstance(exc, RunError) and exc.results is not None and len(exc.results):
            print(f"({len(exc.results)} rows were recorded up to t = "
                  f"{exc.results.time[-1]:.9g} s)", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        if args.traceback:
            raise
        print("\ninterrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
