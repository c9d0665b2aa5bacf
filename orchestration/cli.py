"""``quadtrack``: the command line of the project (conventions follow fmpy's CLI).

    quadtrack build                  build every FMU (block FMUs, native twins, assembled FMUs)
    quadtrack simulate SYSTEM        run a system (short name, .ssd or .ssp) with our master
    quadtrack simulate MODEL.fmu     run one FMU on its own (same master, same options)
    quadtrack export-ssp SYSTEM X.ssp  the system, its FMUs and parameter sets as one SSP package
    quadtrack systems                the shipped systems (short names) and parameter sets
    quadtrack reproduce              every paper scenario; tables, figures and report into out/
    quadtrack linearize              python-control checks of the inner and outer loops
    quadtrack variables              the variables of every FMU (Markdown)
    quadtrack demo                   the ground scenario in-process, errors printed over time
    quadtrack campaign SPEC.toml     a Monte-Carlo campaign on Dask workers, into --out DIR
    quadtrack campaign-report DIR    DIR/report.md again from the stored runs
    quadtrack falsify SPEC.toml      falsify a requirement in the spec's box (ARCH-COMP protocol)
    quadtrack envelope SPEC.toml     the spec's envelope maps: requirements on a 2-D grid
    quadtrack verify                 the paper's claims checked; a claims table into --out

This module parses the arguments and dispatches to the subcommand's body
(:mod:`quadtrack.orchestration.commands`), inside the one error boundary of :func:`main`: a
:class:`~quadtrack.contract.errors.UsageError` prints ``error: ...`` and exits 2, a
:class:`~quadtrack.contract.errors.RunError` prints ``error: ...`` and exits 1; a traceback only
with ``--traceback``.
"""

from __future__ import annotations

# Only the standard library's sys and quadtrack.process at module level: the console script
# imports this module before it calls entry(), which installs the signal handlers first
# thing; everything heavier is imported inside the error boundary of main().
import sys

from quadtrack import process

EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED, EXIT_BROKEN_PIPE = 1, 2, 130, 141


def _positive(text: str) -> float:
    import argparse
    import math

    from quadtrack.orchestration.cosim.validate import parse_number

    try:
        v = parse_number(text)  # float() would also take digit separators (4_9)
    except ValueError:
        v = math.nan
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number")
    return v


def _finite(text: str) -> float:
    import argparse
    import math

    from quadtrack.orchestration.cosim.validate import parse_number

    try:
        v = parse_number(text)  # float() would also take digit separators (4_9)
    except ValueError:
        v = math.nan
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return v


def _whole(text: str) -> int:
    import argparse

    try:
        v = int(text)
    except ValueError:
        v = 0
    if v < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number >= 1")
    return v


def _count(text: str) -> int:
    import argparse

    try:
        v = int(text)
    except ValueError:
        v = -1
    if v < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number >= 0")
    return v


def _parser_class():
    """argparse's parser, taking negative numbers in scientific notation (``-1e-3``) as values:
    argparse 3.11 knows only ``-1`` and ``-0.5`` as numbers, and takes ``-1e-3`` for an
    option (``--start-values NAME -1e-3`` was refused). None of our options looks like a
    number, so every word that parses as one is a value."""
    import argparse
    import re

    class Parser(argparse.ArgumentParser):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self._negative_number_matcher = re.compile(
                r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)

    return Parser


def _limit_option(p) -> None:
    """``--limit NAME=VALUE``, repeatable: raise (or lower) a documented limit of the run."""
    from quadtrack.orchestration.cosim import LIMITS

    p.add_argument("--limit", action="append", default=[], metavar="NAME=VALUE",
                   help="raise a documented limit (docs/fmus.md): "
                        + ", ".join(f"{n} (default {lim.default:g})"
                                    for n, lim in LIMITS.items()))


def _recheck_option(p, stored: str, each: str, folder: str = "an --out DIR") -> None:
    """``--recheck-files``: a results folder made with other files is rechecked (a sample of
    its ``stored`` runs or evaluations, ``each`` system or method, run again) instead of
    refused (campaigns/recheck.py)."""
    p.add_argument("--recheck-files", action="store_true",
                   help=f"on {folder} whose {stored} were made with other files (an FMU "
                        f"rebuilt, an .ssv edited), re-run a sample of its stored {stored} "
                        f"{each} with the current ones (docs/campaigns.md) and go on only if "
                        "every stored value is the same bit for bit (the new digests are "
                        "recorded); else refused, the folder untouched")


def _simulate_parser(sub) -> None:
    """``quadtrack simulate``: the options of ``fmpy simulate`` and the master's own."""
    from pathlib import Path

    from quadtrack.orchestration.cosim import MAX_RETRIES, MODES

    from .cli_args import Help, Words

    p = sub.add_parser("simulate", help="simulate an SSP system (or one FMU) with our master",
                       description="Run a system through our master and write its results as "
                       "CSV (time first). Options follow `fmpy simulate`; SYSTEM may also be "
                       "written after the list options.", formatter_class=Help)
    p.add_argument("system", nargs="?",
                   help="a shipped system's short name (quadtrack systems lists them), a system "
                        "structure file (.ssd), an SSP package (.ssp), or one FMU (.fmu) run "
                        "on its own")
    p.add_argument("--parameters", nargs="+", action=Words, metavar="SSV",
                   help="parameter sets applied in order (systems only): shipped short names "
                        "(heavy, sensor-poor, ...; quadtrack systems lists them) or .ssv files "
                        "(default: the sets the system file binds)")
    p.add_argument("--start-time", type=_finite, default=0.0, help="start time, s")
    p.add_argument("--stop-time", type=_positive, default=20.0, help="stop time, s")
    p.add_argument("--step", type=_positive, default=1e-3,
                   help="fixed communication step, s; it must divide the run")
    p.add_argument("--output-interval", type=_positive, default=None,
                   help="recording interval, s, a multiple of the step (default: every step)")
    p.add_argument("--start-values", nargs="+", action=Words, const="append",
                   metavar="NAME VALUE",
                   help="parameter or input start values, NAME VALUE pairs (Component.name in "
                        "a system); repeatable (default: the system files' and the FMUs' "
                        "values)")
    p.add_argument("--output-variables", nargs="+", action=Words, metavar="NAME",
                   help="record only these outputs (plus time): contract names or "
                        "Component.variable (default: every output)")
    p.add_argument("--qualified-names", action="store_true",
                   help="name every column Component.variable (QuadrotorPlant.x), the same "
                        "in every system (without it: the contract name, qualified only "
                        "where two components output the same name)")
    p.add_argument("--input-file", type=Path, metavar="CSV",
                   help="drive unconnected inputs from a CSV with a time column, fmpy's rules "
                        "(default: inputs keep their start values)")
    p.add_argument("--mode", choices=MODES, default="gauss-seidel",
                   help="co-simulation scheme: gauss-seidel (each controller reads outputs "
                        "computed at the same instant) or jacobi (every FMU reads the last "
                        "step's outputs)")
    p.add_argument("--output-file", type=Path, default=Path("result.csv"), metavar="CSV",
                   help="result file, written atomically (a device, FIFO or socket is written "
                        "through in place); a run that stops early writes <stem>.partial.csv "
                        "instead")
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
                   "(0: stop at the first Discard; a multi-rate system does not retry)")
    p.add_argument("--rate", action="append", default=[], metavar="COMPONENT=HZ",
                   help="step COMPONENT at its own rate, Hz, a whole multiple of --step "
                        "(its inputs sampled at its steps, its outputs held between them; "
                        "a clocked FMI 3.0 controller gets it as its clock's interval "
                        "T_tick and is ticked in Event Mode); repeatable, over the system "
                        "file's rates (default: every component at the system file's rate, "
                        "its clock's interval, or every --step)")
    _limit_option(p)
    p.set_defaults(func="simulate:cmd_simulate")


def _export_parser(sub) -> None:
    """``quadtrack export-ssp``: a system and everything it needs as one ``.ssp`` file."""
    from pathlib import Path

    p = sub.add_parser("export-ssp", help="write a system as a self-contained SSP package",
                       description="The system's FMUs, its parameter values (as component "
                                   "parameter sets) and a DefaultExperiment in one SSP 1.0 "
                                   "package; `quadtrack simulate OUT.ssp` runs it.")
    p.add_argument("system", help="a shipped system's short name, an .ssd, an .ssp or an .fmu")
    p.add_argument("out", type=Path, help="the package to write (.ssp)")
    p.add_argument("--parameters", nargs="*", metavar="SSV",
                   help="parameter sets applied in order before the export (short names or "
                        ".ssv files; default: none)")
    p.add_argument("--start-values", nargs="+", action="append", metavar="NAME VALUE",
                   help="Component.name VALUE pairs applied on top; repeatable (default: "
                        "none)")
    p.add_argument("--start-time", type=_finite, default=0.0,
                   help="the DefaultExperiment's start time, s (default 0)")
    p.add_argument("--stop-time", type=_positive, default=20.0,
                   help="the DefaultExperiment's stop time, s (default 20)")
    _limit_option(p)
    p.add_argument("--rate", action="append", default=[], metavar="COMPONENT=HZ",
                   help="write COMPONENT's own rate, Hz, as its rate annotation (quadtrack "
                        "simulate runs it at that rate); repeatable, over the system's rates "
                        "(default: the system file's)")
    p.set_defaults(func="export:cmd_export_ssp")


def _swap_parsers(sub) -> None:
    """``quadtrack check`` and ``quadtrack swap``: a foreign FMU in place of one of ours."""
    from pathlib import Path

    from .cli_args import Help

    maps = dict(action="append", default=None, metavar="THEIRS=OURS",
                help="the FMU's name of one of the block's signals (e.g. tau_roll=U2); "
                     "repeatable (default: none, every name as it is)")
    p = sub.add_parser("check", help="does an FMU fit one of our blocks (names, causalities, "
                       "types, units)", formatter_class=Help,
                       description="Compare an FMU's inputs and outputs with the contract "
                       "of a block (docs/interfaces.md) and print a table: what matches, "
                       "what is mapped, what is missing and which of the FMU's variables "
                       "could take it. Exit 0 when it fits, 2 otherwise (docs/swap.md).")
    p.add_argument("fmu", type=Path, help="the FMU to check (.fmu)")
    p.add_argument("--as", dest="block", required=True, metavar="BLOCK",
                   help="the block it should replace, e.g. STSMAttitudeController "
                        "(quadtrack variables lists them)")
    p.add_argument("--map", **maps)
    p.set_defaults(func="swap:cmd_check")

    p = sub.add_parser("swap", help="a system with one block's FMU replaced by yours",
                       formatter_class=Help,
                       description="Write a system file in which COMPONENT runs FMU instead "
                       "of its own, the connections renamed to the FMU's names with --map. "
                       "The FMU is checked against the block first and the new system is "
                       "loaded once: nothing is written when either fails (docs/swap.md).")
    p.add_argument("system", help="a shipped system's short name or a system file (.ssd)")
    p.add_argument("component", help="the component to replace, e.g. STSMAttitudeController")
    p.add_argument("fmu", type=Path, help="your FMU (.fmu)")
    p.add_argument("--map", **maps)
    p.add_argument("--out", type=Path, required=True, metavar="SSD",
                   help="the system file to write (.ssd); it runs from any folder")
    p.add_argument("--as", dest="block", default=None, metavar="BLOCK",
                   help="the block whose contract the FMU is checked against (default: the "
                        "component's own block)")
    p.add_argument("--accept-units", action="store_true",
                   help="swap even where the FMU declares another unit than the block's "
                        "(no conversion is made)")
    p.set_defaults(func="swap:cmd_swap")


def _campaign_parsers(sub) -> None:
    """``quadtrack campaign`` and ``quadtrack campaign-report``."""
    from pathlib import Path

    from .cli_args import Help

    p = sub.add_parser("campaign", help="a Monte-Carlo campaign of a TOML spec on Dask workers",
                       description="Run every system of a campaign spec on the same sampled "
                       "parameter sets; store one row per run in OUT/runs.parquet and write "
                       "OUT/report.md. Running the same command again resumes.",
                       formatter_class=Help)
    p.add_argument("spec",
                   help="a shipped spec's short name (robustness, aerial, sensed; quadtrack "
                        "systems lists them) or a spec file (.toml, see docs/campaigns.md)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="results folder: a new or empty one, or a campaign of the same spec "
                        "(running again on it resumes; default: out/campaigns/NAME, NAME the "
                        "spec's name with the overrides)")
    p.add_argument("--samples", type=_whole, default=None, metavar="N",
                   help="N parameter sets, fewer for a quick try; for a saltelli spec N base "
                        "points, which make N·(D + 2) parameter sets, D the varied factors "
                        "(--dry-run prints the runs; default: the spec's count). On an --out "
                        "DIR of the same spec at fewer samples (saltelli, sobol, random) only "
                        "the samples it lacks run: a study grows in steps")
    p.add_argument("--stop-time", type=_positive, default=None, metavar="T",
                   help="stop every run at T s, sooner for a quick try (default: the spec's "
                        "stop time)")
    p.add_argument("--dry-run", action="store_true",
                   help="check the spec against the FMUs and print what would run; run "
                        "nothing")
    _recheck_option(p, "runs", "of each system")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes of the local cluster (default: one per core, capped "
                        "at the cores; 0: serially in this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="use a running Dask scheduler, e.g. tcp://127.0.0.1:8786 (default: "
                        "a local cluster)")
    p.add_argument("--connect-timeout", type=_positive, default=30.0, metavar="S",
                   help="give up on --scheduler after S seconds without an answer")
    p.add_argument("--save-traces", action="store_true",
                   help="also store every run's record (DIR/traces/)")
    p.add_argument("--engine", choices=("batch", "fmu"), default="batch",
                   help="batch: the batched runner of the native models for every system "
                        "whose blocks all have twins (each run equal to the master's), the "
                        "FMU path for the others; fmu: every run through the master (default: "
                        "batch)")
    _limit_option(p)
    p.set_defaults(func="campaign:cmd_campaign")

    p = sub.add_parser("campaign-report", help="write DIR/report.md again from DIR's runs",
                       formatter_class=Help)
    p.add_argument("dir", type=Path,
                   help="a campaign's --out folder, or a shipped spec's short name for the "
                        "folder `quadtrack campaign NAME` wrote (out/campaigns/...)")
    p.set_defaults(func="campaign:cmd_campaign_report")

    p = sub.add_parser("envelope", help="a spec's envelope maps: each requirement's robustness "
                       "on a grid over two factors", formatter_class=Help,
                       description="For each [[envelope]] map of the spec (or those of --map): "
                       "the two factors on a grid of points x points levels, the other "
                       "parameters at the system files' values, batched; OUT/report.md with a "
                       "heat map per requirement and system (zero contour, diverged runs "
                       "marked). Running the same command again resumes.")
    p.add_argument("spec", help="a shipped spec's short name (aerial, robustness) or a spec "
                                "file (.toml) with [[envelope]] tables")
    p.add_argument("--map", action="append", default=None, metavar="NAME",
                   help="the map to run (repeatable; default: every map of the spec)")
    p.add_argument("--points", type=_whole, default=None, metavar="N",
                   help="levels per axis (default: the map's points, 100)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="results folder of one map (default: out/envelopes/SPEC-MAP)")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes (default: one per core; 0: serially in this process)")
    p.add_argument("--engine", choices=("batch", "fmu"), default="batch",
                   help="batch: the batched runner where the system can; fmu: the master")
    _recheck_option(p, "runs", "of each system", "a map's folder")
    _limit_option(p)
    p.set_defaults(func="envelope:cmd_envelope")

    p = sub.add_parser("verify", help="the paper's claims checked by runs; a claims table",
                       formatter_class=Help,
                       description="Check the paper's claims (1.8 s against 3.8 s on the "
                       "ground; convergence within 2 s under ±30 % m and I with the "
                       "disturbances; aerial attitude overshoot 0–0.09 rad; never closer than "
                       "rho_min) by random samples of the shipped specs' boxes, the "
                       "falsifier by the ARCH-COMP protocol on each and the aerial envelope "
                       "map; write OUT/claims.md and OUT/claims.json. Exit 1 when a claim "
                       "fails. Running it again resumes.")
    p.add_argument("--out", type=Path, default=Path("out") / "verify", metavar="DIR",
                   help="results folder (default: out/verify)")
    p.add_argument("--samples", type=_whole, default=200, metavar="N",
                   help="random parameter sets per box")
    p.add_argument("--budget", type=_whole, default=30, metavar="N",
                   help="the falsifier's simulations per run (and as many random ones)")
    p.add_argument("--runs", type=_whole, default=10, metavar="R",
                   help="the falsifier's seeded runs per method and claim (the ARCH-COMP "
                        "protocol: falsification rates of the optimizer and of random "
                        "sampling)")
    p.add_argument("--points", type=_whole, default=32, metavar="N",
                   help="levels per axis of the aerial envelope map")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes (default: one per core; 0: serially in this process)")
    _recheck_option(p, "runs", "in each of its folders (samples, map, falsifier)")
    _limit_option(p)
    p.set_defaults(func="verify:cmd_verify")

    p = sub.add_parser("falsify", help="falsify a requirement in a spec's box (the ARCH-COMP "
                                       "protocol: seeded runs of an optimizer against random "
                                       "sampling)")
    p.add_argument("spec",
                   help="a shipped spec's short name (claim, robustness, ...; quadtrack systems "
                        "lists them) or a spec file (.toml) with [[requirement]] tables")
    p.add_argument("--requirement", required=True, metavar="NAME",
                   help="the requirement (its name in the spec) whose robustness is minimized")
    p.add_argument("--budget", type=int, required=True, metavar="N",
                   help="simulations of each run (of the optimizer, and of random sampling)")
    p.add_argument("--runs", type=int, default=10, metavar="R",
                   help="independently seeded runs of each method, seeds SEED ... SEED+R-1 "
                        "(the ARCH-COMP protocol's 10 by default)")
    p.add_argument("--until", choices=("violation", "budget"), default="violation",
                   help="violation: a run ends at its first violation (the protocol); "
                        "budget: it spends its whole budget on the worst one (default: "
                        "violation)")
    p.add_argument("--optimizer", choices=("de", "cma"), default="de",
                   help="de: scipy's differential evolution; cma: CMA-ES with restarts of "
                        "growing population (the cma package) (default: de)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="results folder; running again on it resumes")
    p.add_argument("--system", default=None, metavar="NAME",
                   help="the spec's system to falsify (needed when it has several; default: its "
                        "only system)")
    p.add_argument("--seed", type=int, default=None, help="default: the spec's sampling seed")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None,
                       help="worker processes of the local cluster (default: cores; 0: serial)")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="use a running Dask scheduler, e.g. tcp://127.0.0.1:8786 (default: a "
                            "local cluster)")
    _limit_option(p)
    p.add_argument("--engine", choices=("batch", "fmu"), default="batch",
                   help="batch: the batched runner of the native models where the system's "
                        "blocks all have twins (each run equal to the master's); fmu: every "
                        "run through the master (default: batch)")
    _recheck_option(p, "evaluations", "of each method")
    p.set_defaults(func="campaign:cmd_falsify")


#: what ``quadtrack --help`` says first: for users (the module's docstring is for developers)
OVERVIEW = """quadtrack simulates the quadrotor tracking FMUs with its own co-simulation master,
reproduces the paper's results, runs Monte-Carlo campaigns and checks requirements.

Start with `quadtrack systems` (the shipped systems by short name), then
`quadtrack simulate pcstsm --plot-file run.png`. `quadtrack COMMAND --help` describes one
command; docs/cli.md lists every option. A wrong input prints one line `error: ...` and exits
with status 2, a failed run exits with 1; --traceback adds the Python traceback."""

#: the description of each subcommand's --help that its parser does not write itself
DESCRIPTIONS = {
    "build": "Build every FMU (the Python block FMUs, their native C twins where gcc is "
             "there, and the assembled FMUs) into the FMU folder, unless every one is newer "
             "than the sources it is made from. The other commands build what is missing or "
             "older than its sources on first use.",
    "reproduce": "Run every scenario of the paper (both cases, every variation, both "
                 "controllers), then write its tables, figures and report.md, next to the "
                 "paper's claims, into --out.",
    "linearize": "Linearize the inner (attitude) and outer (position) loops with "
                 "python-control: poles, margins and step responses, from the models and "
                 "from the FMUs, into --out (docs/linearization.md).",
    "systems": "List the shipped systems, parameter sets and campaign specs by short name, "
               "each with one line on what it is; every command takes these names.",
    "variables": "Print the variables of every FMU (name, causality, unit, start, "
                 "description) as Markdown tables, as docs/variables.md has them.",
    "demo": "Run one scenario of the paper in this process (the models, no FMUs) and print "
            "the tracking errors over time: a quick look without building anything.",
    "campaign-report": "Write DIR/report.md and its figures again from the runs a campaign "
                       "stored in DIR (after a change of the report, or on a copy of the "
                       "folder).",
    "falsify": "Falsify a requirement in a campaign spec's parameter box by the ARCH-COMP "
               "protocol: --runs seeded runs of an optimizer and as many of random sampling, "
               "each of --budget simulations, with the falsification rate, the simulations "
               "to the first violation and their tests; every counterexample is simulated "
               "again through the Python FMUs; the worst goes to DIR/worst.ssv, which "
               "`quadtrack simulate` replays. Running again on DIR resumes.",
}


def parser():
    """The ``quadtrack`` argument parser (every subcommand)."""
    from quadtrack.orchestration.catalog import CASES, VARIATIONS
    from quadtrack.orchestration.cosim import ROUTES
    from quadtrack.paths import BUILD_DIR

    from .cli_args import Help
    from .linearize.cli import add_arguments as linearize_arguments

    ap = _parser_class()(prog="quadtrack", description=OVERVIEW, formatter_class=Help)
    ap.add_argument("--version", action="version", version=f"quadtrack {_version()}")
    ap.add_argument("--traceback", action="store_true",
                    help="on an error, show the Python traceback too")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND",
                            title="commands")

    p = sub.add_parser("build", help="build every FMU into the FMU folder", formatter_class=Help)
    p.add_argument("--dest", default=str(BUILD_DIR), help="output folder")
    p.add_argument("--force", action="store_true",
                   help="build every FMU again, also those built from their present sources "
                   "(without it only what changed is built)")
    p.set_defaults(func="tools:cmd_build")
    _simulate_parser(sub)
    _export_parser(sub)

    p = sub.add_parser("reproduce", help="every paper scenario: tables, figures, report",
                       formatter_class=Help)
    p.add_argument("--out", default="out", help="output folder")
    p.add_argument("--stop-time", type=_positive, default=20.0, help="stop time of every run, s")
    p.add_argument("--step", type=_positive, default=1e-3, help="communication step, s")
    p.add_argument("--output-interval", type=_positive, default=1e-2,
                   help="recording interval, s (the tables' and figures' resolution)")
    p.add_argument("--route", choices=ROUTES, default="master",
                   help="master: our master over the FMUs; inprocess: the models")
    p.add_argument("--workers", type=int, default=None,
                   help="parallel runs (default: one per core, capped at the cores)")
    p.add_argument("--no-linearize", dest="linearize", action="store_false",
                   help="leave the linearization section out of the report")
    p.add_argument("--no-sensed", dest="sensed", action="store_false",
                   help="leave the sensed-target section (sensor grades) out of the report")
    p.add_argument("--no-rates", dest="rated", action="store_false",
                   help="leave the rate section (the controllers at 1000/500/250/100 Hz "
                        "attitude loops) out of the report")
    p.add_argument("--no-rotors", dest="rotored", action="store_false",
                   help="leave the rotor section (Tables 1-4 with real rotors, how often "
                        "each controller saturates) out of the report")
    _limit_option(p)
    p.set_defaults(func="reproduce:cmd_reproduce")

    p = sub.add_parser("linearize", help="python-control checks of the loops",
                       formatter_class=Help)
    linearize_arguments(p)  # linearize's own options, --quick and --no-fmu included
    _limit_option(p)
    p.set_defaults(func="tools:cmd_linearize")

    p = sub.add_parser("systems", help="list the shipped systems, parameter sets and campaign "
                       "specs", formatter_class=Help)
    p.set_defaults(func="tools:cmd_systems")

    p = sub.add_parser("variables", help="print the variables of every FMU",
                       formatter_class=Help)
    p.set_defaults(func="tools:cmd_variables")

    p = sub.add_parser("demo", help="the ground scenario in-process; errors over time",
                       formatter_class=Help)
    p.add_argument("--case", choices=CASES, default="ground", help="the paper's case")
    p.add_argument("--variation", choices=tuple(VARIATIONS), default="disturbed",
                   help="nominal, disturbed (the paper's d1, d2), heavy or light (plant m, I "
                        "×1.3 or ×0.7, with d1, d2)")
    p.add_argument("--stop-time", type=_positive, default=10.0, help="stop time, s")
    p.add_argument("--step", type=_positive, default=1e-3, help="communication step, s")
    p.add_argument("--print-every", type=_positive, default=0.25,
                   help="print the errors every this many s")
    _limit_option(p)
    p.set_defaults(func="reproduce:cmd_demo")

    _campaign_parsers(sub)
    _swap_parsers(sub)
    import textwrap

    for name, p in sub.choices.items():
        text = p.description or DESCRIPTIONS[name]
        # the raw formatter keeps line breaks: every description is filled here once
        p.description = textwrap.fill(" ".join(text.split()), 79)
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
    import importlib

    module, _, function = name.partition(":")
    return getattr(importlib.import_module(f"quadtrack.orchestration.commands.{module}"),
                   function)


def _quiet_streams() -> None:
    """stdout and stderr to /dev/null (the reader of a pipe went away: ``quadtrack ... |
    head``), so that nothing, the interpreter's flush at exit included, writes to it again."""
    import os

    null = os.open(os.devnull, os.O_WRONLY)
    for stream in (sys.stdout, sys.stderr):
        try:
            os.dup2(null, stream.fileno())
        except (OSError, ValueError):
            pass
    os.close(null)


def _say(text: str) -> None:
    """``text`` to stderr, if stderr is still there."""
    try:
        print(text, file=sys.stderr)
    except (BrokenPipeError, OSError, ValueError):
        pass


def _warnings_to_stderr() -> None:
    """The package's log messages (quadtrack.*: the master's retries, ...) on stderr as
    ``warning: ...`` lines, once per process; stderr is looked up at every message (a test's
    captured stderr gets them too)."""
    import logging

    class WarningLines(logging.Handler):
        def emit(self, record) -> None:
            _say(f"warning: {record.getMessage()}")

    log = logging.getLogger("quadtrack")
    if not any(type(h).__name__ == "WarningLines" for h in log.handlers):
        log.addHandler(WarningLines(logging.WARNING))


def _run(argv) -> int:
    """Parse ``argv`` and run the subcommand inside the one error boundary; the exit status
    before any signal is accounted for. The process's handler raises KeyboardInterrupt at
    most once, from :func:`quadtrack.process.arm` on: here, or inside one of the boundary's
    own handlers (while it prints an error), hence the second level."""
    traceback = "--traceback" in (sys.argv[1:] if argv is None else argv)
    try:
        # imported before arming (a signal is only recorded meanwhile): the boundary's except
        # clauses name these classes, which an interrupted import would leave unbound
        from quadtrack.contract.errors import QuadtrackError, RunError, UsageError

        process.arm()  # from here a signal may raise: inside the boundary
        return _boundary(argv, traceback, QuadtrackError, RunError, UsageError)
    except BaseException as exc:
        if traceback or not process.interruption(exc):
            raise
        _say(f"interrupted ({process.signal_name(process.received() or 2)})")
        return process.exit_status(process.received() or 2)


def _boundary(argv, traceback: bool, QuadtrackError, RunError, UsageError) -> int:
    try:
        ap = parser()
        args = ap.parse_args(argv)
        if args.command == "simulate":  # `--parameters heavy pcstsm`: give the system back
            from .cli_args import positional_after_list

            sub = next(a for a in ap._actions if a.dest == "command").choices["simulate"]
            positional_after_list(sub, args, "system", _is_parameter_set)
        _warnings_to_stderr()
        if getattr(args, "limit", None):  # the archive limits hold for the whole process
            from .cosim.validate import Limits
            from .fmi.archive import bound_archives

            bound_archives(Limits.parse(args.limit).archives())
        return _command(args.func)(args)
    except SystemExit as exc:  # argparse (--help, a bad option) and sys.exit in a command
        if exc.code is None or isinstance(exc.code, int):
            return exc.code or 0
        _say(str(exc.code))
        return EXIT_FAILED
    except BrokenPipeError:  # the reader of stdout went away: the shell's status for SIGPIPE
        _quiet_streams()
        return EXIT_BROKEN_PIPE
    except QuadtrackError as exc:
        if traceback:
            raise
        _say(f"error: {exc}")
        if isinstance(exc, UsageError):
            return EXIT_USAGE
        if isinstance(exc, RunError) and exc.results is not None and len(exc.results):
            _say(f"({len(exc.results)} rows were recorded up to t = "
                 f"{exc.results.time[-1]:.9g} s)")
        return EXIT_FAILED
    except OSError as exc:  # the operating system refused something no check foresaw
        if traceback:
            raise
        where = f": {exc.filename}" if exc.filename else ""
        _say(f"error: {exc.strerror or exc}{where}")
        return EXIT_FAILED


def main(argv=None) -> int:
    """Run ``quadtrack`` with ``argv`` (default: the command line); the exit status: 0, 1 (a
    run failed), 2 (the input was wrong), 128 + the signal when one stopped it (130, 143,
    129), 141 when the reader of stdout went away.

    The signal handlers of :mod:`quadtrack.process` are on for the whole call: put on here
    if :func:`entry` has not done it, and then taken off at the end (a caller in a longer-lived
    process, such as a test, keeps its own handlers)."""
    own = process.install(raising=False)  # armed inside the boundary (_run)
    try:
        status = _run(argv)
        signum = process.received()
        if signum:  # stopped by a signal, whatever the command made of it
            if process.pending():  # no one acted on it (it came as the command ended)
                _say(f"interrupted ({process.signal_name(signum)})")
            status = process.exit_status(signum)
        return status
    finally:
        if own:
            process.uninstall()


def entry(argv=None) -> None:
    """The ``quadtrack`` command (the console script and ``python -m``): the signal handlers
    on first thing, :func:`main`, then only recorded signals until the process has ended, so
    that the exit handlers removing the FMUs' extraction folders run to their end; the
    process then ends with main's status, or 128 + a signal that came at any time
    (:func:`quadtrack.process.guard_exit`)."""
    process.install(raising=False)  # record only until main's boundary arms it
    process.guard_exit()
    status = EXIT_FAILED
    try:
        status = main(argv)
    finally:
        process.exiting(status)
    sys.exit(status)


if __name__ == "__main__":
    entry()
