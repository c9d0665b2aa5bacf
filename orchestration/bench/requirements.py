"""``make bench`` (requirements): what checking STL requirements adds to a campaign run.

One 8 s PC&STSM ground run (robustness.toml's settings) through a reused Cosimulation, timed
``--runs`` times; then the requirements of robustness.toml evaluated on its record
``--evaluations`` times (rtamt, discrete time, 801 samples). Medians, and the evaluation's share
of a run. Figures, not assertions: the machine is shared, so compare the numbers of one run.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

from quadtrack.paths import SPECS_DIR


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--evaluations", type=int, default=30)
    args = ap.parse_args(argv)
    from ..campaigns import requirements
    from ..campaigns.spec import load_spec
    from ..cosim import Cosimulation

    spec = load_spec(SPECS_DIR / "robustness.toml")
    ref = spec.system("pcstsm")
    co = Cosimulation(ref.load(), spec.step, spec.mode)
    try:
        runs = []
        for _ in range(args.runs):
            t0 = time.perf_counter()
            co.reinitialize({})
            res = co.run(spec.stop_time, spec.output_interval)
            runs.append(time.perf_counter() - t0)
    finally:
        co.close()
    evals, per_req = [], {r.name: [] for r in spec.requirements}
    for _ in range(args.evaluations):
        t0 = time.perf_counter()
        requirements.evaluate(spec.requirements, res, spec.rho_d, spec.band,
                              spec.output_interval)
        evals.append(time.perf_counter() - t0)
        for r in spec.requirements:
            t1 = time.perf_counter()
            requirements.evaluate([r], res, spec.rho_d, spec.band, spec.output_interval)
            per_req[r.name].append(time.perf_counter() - t1)
    run_s, eval_s = statistics.median(runs), statistics.median(evals)
    print(f"one {spec.stop_time:g} s PC&STSM run ({len(res)} samples), median of {args.runs}: "
          f"{1e3 * run_s:.0f} ms   (load {os.getloadavg()[0]:.1f})")
    print(f"  its {len(spec.requirements)} requirements, median of {args.evaluations}: "
          f"{1e3 * eval_s:.1f} ms = {100 * eval_s / run_s:.1f} % of the run")
    for name, t in per_req.items():
        print(f"    {name}: {1e3 * statistics.median(t):.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
