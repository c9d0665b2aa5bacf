"""``quadtrack linearize`` and the report hook.

Imports python-control and the analysis only when it runs, so that ``quadtrack``'s parser can
take :func:`add_arguments` cheaply (one definition of the options for both entry points)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from quadtrack.contract.errors import QuadtrackError
from quadtrack.paths import ROOT

from .paths import DEFAULT_FMU_DIR, DEFAULT_OUTDIR


def report_section(outdir, fmu_dir=DEFAULT_FMU_DIR, link_prefix: str | None = None,
                   rep=None) -> tuple[str, str]:
    """(title, Markdown) of the linearization section for the report.

    Runs :func:`analyze` (unless ``rep`` is given; FMUs from ``fmu_dir`` when they are there)
    and writes its PNGs into ``outdir``. The Markdown links them as ``link_prefix + file``;
    the default ``"<outdir name>/"`` fits a report in the parent of ``outdir`` (``quadtrack
    reproduce`` writes ``out/report.md`` and passes ``out/linearize``); pass ``""`` for a
    document inside ``outdir``. The section's own headings are ``###``.
    """
    from .analysis import analyze
    from .render import TITLE, markdown, write_figures

    rep = rep or analyze(fmu_dir)
    write_figures(rep, outdir)
    prefix = f"{Path(outdir).name}/" if link_prefix is None else link_prefix
    return TITLE, markdown(rep, prefix)


def _shown(path: Path) -> Path:
    """``path`` relative to the checkout when it is inside it (help texts)."""
    return path.relative_to(ROOT) if path.is_relative_to(ROOT) else path


def add_arguments(ap: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The options of ``quadtrack linearize`` (and ``python -m
    quadtrack.orchestration.linearize``)."""
    ap.add_argument("-o", "--out", "--outdir", dest="outdir", type=Path, default=DEFAULT_OUTDIR,
                    help=f"output directory (default {_shown(DEFAULT_OUTDIR)})")
    ap.add_argument("--fmu-dir", type=Path, default=DEFAULT_FMU_DIR,
                    help="directory with QuadrotorPlant.fmu and STSMAttitudeController.fmu")
    ap.add_argument("--no-fmu", action="store_true", help="use the Python models only")
    ap.add_argument("--step", type=float, default=1e-3, help="co-simulation step, s")
    ap.add_argument("--fine-step", type=float, default=1e-4,
                    help="step of the runs compared with the continuous linearization, s")
    ap.add_argument("--quick", action="store_true",
                    help="step runs on the pitch axis only, no fine-step runs")
    return ap


def run(args) -> int:
    """Print the tables, write the PNGs and ``linearize.md`` for parsed ``args``. The steps,
    the limits (``--limit``, steps of the longest step run), the output folder and the FMU
    folder (unless ``--no-fmu``: its FMUs must be there; no silent fallback to the Python
    models) are checked before anything runs."""
    from quadtrack.contract.errors import UsageError

    from ..cosim import Limits, check_run, folder_problem, write_text
    from .analysis import REQUIRED_FMUS, STEP_RUNS, analyze
    from .render import FIGURES

    if not (args.step > 0 and args.fine_step > 0):
        print("error: steps must be positive", file=sys.stderr)
        return 2
    limits = Limits.parse(getattr(args, "limit", ()))
    for h in (args.step, args.fine_step):  # the longest step run
        check_run(f"--step {h:g}", 0.0, max(STEP_RUNS.values()), h, None, 40, 0, limits,
                  interval_hint="")
    problem = folder_problem(args.outdir, "--out")
    if problem:
        raise UsageError(problem)
    fmu_dir = None if args.no_fmu else args.fmu_dir
    if fmu_dir is not None:
        missing = [n for n in REQUIRED_FMUS if not (Path(fmu_dir) / n).is_file()]
        if missing:
            where = ("does not exist" if not Path(fmu_dir).exists() else
                     f"has no {', '.join(missing)}")
            raise UsageError(f"--fmu-dir {fmu_dir} {where} (build them with `quadtrack build`, "
                             "or --no-fmu for the Python models)")
    axes, fine = ((1,), ()) if args.quick else ((0, 1, 2), (1,))
    try:
        rep = analyze(fmu_dir, h=args.step, h_fine=args.fine_step, axes=axes, fine_axes=fine,
                      require_fmus=fmu_dir is not None)
    except QuadtrackError:
        raise  # the CLI's error boundary says it
    except Exception as exc:  # noqa: BLE001 - python-control and the solvers raise their own
        print(f"error: {exc}", file=sys.stderr)
        return 1
    title, md = report_section(args.outdir, fmu_dir, link_prefix="", rep=rep)
    path = write_text(Path(args.outdir) / "linearize.md", f"## {title}\n\n{md}")
    print(f"## {title}\n")
    print("\n\n".join(p for p in md.split("\n\n") if not p.startswith("![")))
    print(f"\nwrote {path} and {len(FIGURES)} PNGs to {args.outdir}")
    return 0




def main(argv=None) -> int:
    """``quadtrack linearize``: print the tables, write the PNGs and ``linearize.md``."""
    ap = argparse.ArgumentParser(prog="quadtrack linearize",
                                 description="Linearized inner- and outer-loop checks with "
                                 "python-control.")
    return run(add_arguments(ap).parse_args(argv))
