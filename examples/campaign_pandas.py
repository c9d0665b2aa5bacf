"""A small Monte-Carlo campaign, analysed in pandas.

    python examples/campaign_pandas.py [--spec robustness] [--samples 8] [--stop-time 4] [--out DIR]

Runs a shipped campaign spec with fewer and shorter runs (quadtrack.campaign; the same as
`quadtrack campaign robustness --samples 8 --stop-time 4`), then reads its runs as a
DataFrame (quadtrack.campaign_runs): success and settle times per controller, the two
controllers paired on identical samples, and settle time against the plant's mass. The
campaign's own report is DIR/campaign/report.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

import quadtrack


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="robustness", help="a shipped spec or a .toml file")
    ap.add_argument("--samples", type=int, default=8)
    ap.add_argument("--stop-time", type=float, default=4.0, help="s")
    ap.add_argument("--workers", type=int, default=0,
                    help="Dask worker processes (0: serially in this process)")
    ap.add_argument("--out", type=Path, default=Path("out/examples"), help="output folder")
    args = ap.parse_args(argv)

    folder = quadtrack.campaign(args.spec, args.out / "campaign", samples=args.samples,
                                stop_time=args.stop_time, workers=args.workers)
    df = quadtrack.campaign_runs(folder)  # one row per (sample, system)

    per_system = df.groupby("system").agg(
        runs=("sample", "size"),
        ok=("status", lambda s: int((s == "ok").sum())),
        settled=("settle_time_s", "count"),  # NaN: not settled
        median_settle_s=("settle_time_s", "median"),
        worst_overshoot_m=("overshoot_m", "max"))
    print(per_system.to_string())

    paired = df.pivot(index="sample", columns="system", values="settle_time_s")
    print("\nsettle time (s) per sample, both controllers on the same parameters:")
    print(paired.round(3).to_string())

    mass = pd.cut(df["QuadrotorPlant.m"], bins=[0.0, 0.45, 0.55, 1.0],
                  labels=["m < 0.45 kg", "0.45-0.55 kg", "m > 0.55 kg"])
    print("\nsettled runs by plant mass:")
    print(df.groupby([mass, "system"], observed=True)["settle_time_s"].count()
          .unstack().to_string())
    print(f"\nreport: {folder / 'report.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
