"""``make bench``: wall time, real-time factor and peak memory of the PC&STSM ground scenario
(20 s at 1 ms) on three routes, median of 5, all measured in this one run:

(a) the in-process blocks, (b) our master over the FMUs, (c) the container FMU through fmpy;
plus the cost of one co-simulation step of each block FMU through fmpy's low-level API.

Each timed run is a fresh subprocess, so its peak RSS is that route's alone. Figures, not
assertions: timings on shared machines are noisy, so compare the ratios within one run.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time

from quadtrack.paths import BUILD_DIR, ROOT

STOP, STEP = 20.0, 1e-3


def _one(route: str) -> dict:
    t0 = time.perf_counter()
    if route == "inprocess":
        from quadtrack.orchestration.catalog import run_scenario, scenario

        run_scenario(scenario("ground", "disturbed"), "inprocess", step=STEP, stop_time=STOP)
    elif route == "master":
        from quadtrack.orchestration.catalog import system_file, variation_files
        from quadtrack.orchestration.cosim import System, simulate

        simulate(System.load(system_file("pcstsm", "ground"), variation_files("disturbed")),
                 STOP, step=STEP)
    elif route == "container":
        import fmpy

        fmpy.simulate_fmu(str(BUILD_DIR / "QuadrotorTracking.fmu"),
                          stop_time=STOP, output_interval=STEP,
                          start_values={"PaperDisturbance.scale": 1.0})
    else:
        raise SystemExit(f"unknown route {route}")
    wall = time.perf_counter() - t0
    return {"wall": wall, "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def _measure(route: str) -> dict:
    out = subprocess.run([sys.executable, "-m", "quadtrack.orchestration.bench.routes", "--one",
                          route],
                         cwd=ROOT,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def fmu_step_costs(repeats: int = 5, steps: int = 2000) -> dict[str, float]:
    """µs per (set inputs, doStep, get outputs) of each block FMU, median of ``repeats``."""
    from quadtrack.fmus.blocks import entries
    from quadtrack.fmus.reference import input_signal
    from quadtrack.orchestration.fmi import FmuFile, FmuInstance, LogBook

    book = LogBook()
    costs = {}
    for spec in entries():
        f = FmuFile(BUILD_DIR / f"{spec.name}.fmu")
        ivr, ovr, ibuf, obuf = f.io_arrays()
        ni, no = len(ivr), len(ovr)
        signal = [input_signal(spec.name, k * STEP) for k in range(steps)]
        samples = []
        for _ in range(repeats):
            inst = FmuInstance(spec.name, f, book)
            inst.initialize(0.0)
            c, (get, set_, step) = inst.c, inst.raw
            t0 = time.perf_counter()
            for k in range(steps):
                if ni:
                    ibuf[:] = signal[k]
                    set_(c, ivr, ni, ibuf)
                step(c, k * STEP, STEP, 1)
                get(c, ovr, no, obuf)
            samples.append((time.perf_counter() - t0) / steps * 1e6)
            inst.free()
        costs[spec.name] = statistics.median(samples)
    return costs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m quadtrack.orchestration.bench.routes")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    if args.one:
        print(json.dumps(_one(args.one)))
        return 0
    from quadtrack.orchestration.build import ensure_fmus

    ensure_fmus()
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "quadtrack.fmus.build", "-d",
                    "/tmp/quadtrack_bench_build"],
                   cwd=ROOT, check=True, capture_output=True)
    build_s = time.perf_counter() - t0
    routes = ("inprocess", "master", "container")
    runs = {r: [] for r in routes}
    for _ in range(args.repeats):  # interleaved, so slow phases of the machine hit all routes
        for r in routes:
            runs[r].append(_measure(r))
    med = {r: statistics.median(x["wall"] for x in runs[r]) for r in routes}
    mem = {r: max(x["maxrss_mb"] for x in runs[r]) for r in routes}
    print(f"PC&STSM ground scenario with disturbances, {STOP:g} s at {STEP * 1e3:g} ms steps, "
          f"median of {args.repeats}")
    print(f"{'route':<34}{'wall [s]':>10}{'RTF':>8}{'vs (a)':>8}{'peak RSS [MB]':>15}")
    labels = {"inprocess": "(a) in-process blocks", "master": "(b) our master over the FMUs",
              "container": "(c) container FMU through fmpy"}
    for r in routes:
        print(f"{labels[r]:<34}{med[r]:>10.3f}{STOP / med[r]:>8.1f}"
              f"{med[r] / med['inprocess']:>8.2f}{mem[r]:>15.0f}")
    print(f"targets: (b)/(a) <= 2 -> {med['master'] / med['inprocess']:.2f}; "
          f"RTF >= 20 -> {STOP / med['master']:.1f}; peak < 300 MB -> {mem['master']:.0f} MB")
    from quadtrack.fmus.blocks import entries

    print(f"\nFMU build ({len(entries())} block FMUs, one process): {build_s:.2f} s")
    print("one co-simulation step per FMU through fmpy (set inputs, doStep, get outputs), "
          "median of 5:")
    for name, us in fmu_step_costs(args.repeats).items():
        print(f"  {name:<26}{us:8.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
