"""Swap a block of a shipped system for your own FMU, and compare the two.

    python examples/swap_block.py [--fmu MY.fmu] [--component STSMAttitudeController] [--out DIR]

Without --fmu it builds one first: the PD attitude controller of examples/pd_attitude/, a
block written against quadtrack's vocabulary and packaged by quadtrack's own FMU build. Any
FMI 2.0 Co-Simulation FMU with the replaced block's inputs and outputs (docs/interfaces.md)
works the same way. quadtrack.swap writes a copy of the system file with that one
component's FMU replaced; both systems then run with the paper's disturbances.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import quadtrack
from quadtrack.orchestration.analysis import metrics

HERE = Path(__file__).resolve().parent


def build_pd_fmu(out: Path) -> Path:
    """Build PDAttitudeController.fmu into ``out`` with quadtrack's FMU build (a plug-in
    block: the build imports pd_attitude.plugin, which registers it)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(HERE), *filter(None, [os.environ.get("PYTHONPATH")])])}
    subprocess.run([sys.executable, "-m", "quadtrack.fmus.build", "--plugin",
                    "pd_attitude.plugin", "-d", str(out), "PDAttitudeController"],
                   check=True, env=env, stdout=subprocess.DEVNULL)
    return out / "PDAttitudeController.fmu"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu", type=Path, help="your FMU (default: build the example PD one)")
    ap.add_argument("--system", default="pcstsm", help="a shipped system (quadtrack systems)")
    ap.add_argument("--component", default="STSMAttitudeController",
                    help="the component whose FMU is replaced")
    ap.add_argument("--stop-time", type=float, default=8.0, help="s")
    ap.add_argument("--out", type=Path, default=Path("out/examples"), help="output folder")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    fmu = args.fmu or build_pd_fmu(args.out / "fmus")
    mine = quadtrack.swap(args.system, args.component, fmu, args.out / "swapped.ssd")
    print(f"wrote {mine}: {args.system} with {args.component} running {fmu.name}")

    for name, system in ((args.system, args.system), ("swapped", mine)):
        res = quadtrack.simulate(system, stop_time=args.stop_time, output_interval=0.01,
                                 parameters=["disturbed"])
        res.write_csv(args.out / f"swap_block_{name}.csv")
        settle = metrics.distance_convergence_time(res)
        peak = float(metrics.attitude_error_inf(res)[res.time >= 2.0].max())
        print(f"{name:>8}: ρ settles in 2 cm at {settle:.2f} s; largest attitude error after "
              f"2 s: {peak:.4f} rad")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
