"""The falsification table of docs/campaigns.md: the ARCH-COMP protocol (what ``quadtrack
falsify`` runs, with its report in each folder) on every requirement and system of the shipped
specs, one Markdown row each as it finishes, then the wall time.

    python -m quadtrack.orchestration.bench.falsify_table --runs 10 --budget 100 \
        --out out/falsify-table [--only tight] [--optimizer cma] [--workers 2] [--one-by-one]

Each (spec, system, requirement) goes to OUT/<spec>-<system>-<requirement>/; running again on
OUT resumes every one of them.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def _fmt(v: float) -> str:
    return "–" if v != v else f"{v:.3g}"


def _sims(st) -> str:
    """Mean / median simulations to the first violation over the falsified runs."""
    return f"{_fmt(st.mean_simulations)} / {_fmt(st.median_simulations)}"


def _when() -> str:
    """The date (UTC) and the load average, which every figure quoted from this is given
    with."""
    import datetime
    import os

    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    return f"{datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, load average {load}"


def _one_by_one(searches, dispatch) -> list:
    """search.side_by_side's stand-in for ``--one-by-one``: the searches one after the other,
    each batch its own dispatch."""
    return [run(lambda points, i=i: dispatch({i: points})[i])
            for i, run in enumerate(searches)]


def main(argv=None) -> int:
    from ..campaigns.falsify import arch_protocol
    from ..campaigns.falsify_report import write_report
    from ..campaigns.spec import load_spec
    from ..catalog import shipped_specs

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--budget", type=int, default=100)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--only", nargs="*", default=None, help="shipped spec short names")
    ap.add_argument("--optimizer", default="de")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--one-by-one", action="store_true",
                    help="each run alone, one engine call per batch (as before a method's runs "
                         "went side by side): the same evaluations, for the wall time")
    args = ap.parse_args(argv)
    if args.one_by_one:
        from ..campaigns import search

        search.side_by_side = _one_by_one
    print(f"runs {args.runs}, budget {args.budget}, optimizer {args.optimizer}; "
          f"{_when()}", flush=True)
    print("| spec | system | requirement | optimizer FR | mean / median sims | random FR | "
          "mean / median sims | Fisher p | Mann-Whitney p | counterexamples validated | "
          "wall (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    t_all = time.perf_counter()
    for name, path in shipped_specs().items():
        if args.only is not None and name not in args.only:
            continue
        spec = load_spec(path)
        for system in spec.systems:
            for req in spec.requirements:
                out = args.out / f"{name}-{system.name}-{req.name}"
                t0 = time.perf_counter()
                got = arch_protocol(spec, req.name, out, runs=args.runs, budget=args.budget,
                                    system=system.name, optimizer=args.optimizer,
                                    workers=args.workers)
                write_report(out)
                opt, rnd, c = got.stats[args.optimizer], got.stats["random"], got.comparison
                ok = sum(v.agrees for v in got.validations)
                print(f"| {name} | {system.label} | `{req.name}` | {opt.k}/{len(opt.runs)} | "
                      f"{_sims(opt)} | {rnd.k}/{len(rnd.runs)} | "
                      f"{_sims(rnd)} | {_fmt(c.fisher_p)} | "
                      f"{_fmt(c.mannwhitney_p)} | {ok}/{len(got.validations)} | "
                      f"{time.perf_counter() - t0:.0f} |", flush=True)
    print(f"wall time {time.perf_counter() - t_all:.0f} s; {_when()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
