"""Simulate a shipped system, look at the result in pandas, and plot it.

    python examples/simulate_and_plot.py [--system pcstsm] [--parameters heavy] [--out DIR]

Runs the system through quadtrack's master (the FMUs), prints the last rows and the settle
time of the distance ρ computed with pandas, and writes two plots into DIR: every recorded
signal (quadtrack.plot, units from the FMUs' modelDescriptions) and ρ(t) drawn by hand from
the DataFrame.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: runs without a display

import matplotlib.pyplot as plt  # noqa: E402

import quadtrack  # noqa: E402


def settle_time(df, rho_d: float = 2.0, band: float = 0.02) -> float:
    """The first time (s) after which |ρ − ρd| ≤ band to the end of the record (NaN if the
    last sample is outside the band)."""
    outside = (df["rho"] - rho_d).abs() > band
    if outside.iloc[-1]:
        return float("nan")
    last_out = outside[outside].index
    return float(df["time"].iloc[last_out[-1] + 1]) if len(last_out) else float(df["time"][0])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--system", default="pcstsm", help="a shipped system (quadtrack systems)")
    ap.add_argument("--parameters", nargs="*", default=["heavy"], help="parameter sets")
    ap.add_argument("--stop-time", type=float, default=10.0, help="s")
    ap.add_argument("--out", type=Path, default=Path("out/examples"), help="output folder")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    res = quadtrack.simulate(args.system, stop_time=args.stop_time, output_interval=0.01,
                             parameters=args.parameters)
    df = res.to_pandas()  # time first, then every output by its contract name
    print(df[["time", "x", "y", "z", "rho"]].tail(3).to_string(index=False))
    print(f"ρ within 2 cm of 2 m from t = {settle_time(df):.2f} s")
    res.write_csv(args.out / "simulate_and_plot.csv")

    # every recorded signal, at most six panels per figure
    for path in quadtrack.plot(res, args.out / "simulate_and_plot.png",
                               title=f"{args.system} with {', '.join(args.parameters)}"):
        print(f"wrote {path}")

    # one signal by hand, its unit from the FMUs' modelDescriptions
    fig, ax = plt.subplots(figsize=(7, 3), layout="constrained")
    ax.plot(df["time"], df["rho"], label="ρ")
    ax.axhspan(1.98, 2.02, color="0.85", label="ρd ± 2 cm")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"ρ ({res.meta['units']['rho']})")
    ax.legend()
    fig.savefig(args.out / "simulate_and_plot_rho.png", dpi=100)
    print(f"wrote {args.out / 'simulate_and_plot_rho.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
