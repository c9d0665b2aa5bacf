"""Native vs Python plant: ``python -m quadtrack.orchestration.bench.native [--repeats N]``.

Prints, from ``fmus/build/`` (built first if missing or stale):

* the cost of one plant step through fmpy's low-level API with preallocated ctypes arrays, for
  ``QuadrotorPlant.fmu`` (pythonfmu) and ``QuadrotorPlantC.fmu`` (C): ``fmi2DoStep`` alone and
  a whole co-simulation step (set 10 inputs, doStep, get 12 outputs), µs, median of N;
* the wall time of the PC&STSM ground scenario with disturbances, 20 s at 1 ms, through our
  master (Gauss-Seidel) with ``pcstsm.ssd`` and with ``pcstsm-native.ssd``, median of N, each
  run in a fresh subprocess, the two interleaved.

Figures, not assertions: compare the ratios within one run on a shared machine.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

from quadtrack.paths import BUILD_DIR, ROOT

NATIVE = ROOT / "fmus" / "native"
STOP, STEP = 20.0, 1e-3
SYSTEMS = {"python": "pcstsm.ssd", "native": "pcstsm-native.ssd"}


def _time_plant(f, book, signal, steps):
    """(empty-call µs, doStep-only µs, set+doStep+get µs) per step of fresh instances of
    FmuFile ``f``; the empty call is an fmi2GetReal of no variables (the price of one call)."""
    from quadtrack.orchestration.fmi import FmuInstance

    md = f.md
    ivr, ovr, ibuf, obuf = f.io_arrays()
    ni, no = len(ivr), len(ovr)
    result = []
    for what in ("empty", "doStep", "step"):
        inst = FmuInstance(f"bench_{md.coSimulation.modelIdentifier}", f, book)
        inst.initialize(0.0)
        c, (get, set_, step) = inst.c, inst.raw
        ibuf[:] = signal[0]
        set_(c, ivr, ni, ibuf)
        status = 0
        t0 = time.perf_counter()
        if what == "empty":
            for _ in range(steps):
                status |= get(c, ovr, 0, obuf)
        elif what == "step":
            for k in range(steps):
                ibuf[:] = signal[k]
                status |= set_(c, ivr, ni, ibuf)
                status |= step(c, k * STEP, STEP, 1)
                status |= get(c, ovr, no, obuf)
        else:
            for k in range(steps):
                status |= step(c, k * STEP, STEP, 1)
        result.append((time.perf_counter() - t0) / steps * 1e6)
        inst.free()
        if status > 1:
            raise RuntimeError(f"{md.coSimulation.modelIdentifier}: a call failed ({status})")
    return tuple(result)


def step_costs(fmus: dict[str, Path], repeats: int = 5, steps: int = 2000) -> dict:
    """``{label: {"empty": µs, "doStep": µs, "step": µs}}`` per plant FMU, medians of
    ``repeats`` (see :func:`_time_plant`)."""
    from quadtrack.fmus.reference import input_signal
    from quadtrack.orchestration.fmi import FmuFile, LogBook

    book = LogBook()
    signal = [input_signal("QuadrotorPlant", k * STEP) for k in range(steps)]
    files = {label: FmuFile(path) for label, path in fmus.items()}
    samples = {label: [] for label in fmus}
    for _ in range(repeats):  # interleaved
        for label, f in files.items():
            samples[label].append(_time_plant(f, book, signal, steps))
    return {label: {k: statistics.median(s[i] for s in x)
                    for i, k in enumerate(("empty", "doStep", "step"))}
            for label, x in samples.items()}


def _one(which: str, fmu_dir: Path | None) -> dict:
    from quadtrack.orchestration.catalog import variation_files
    from quadtrack.orchestration.cosim import System, simulate
    from quadtrack.paths import SYSTEMS_DIR

    system = System.load(SYSTEMS_DIR / SYSTEMS[which], variation_files("disturbed"),
                         fmu_dir=fmu_dir)
    t0 = time.perf_counter()
    r = simulate(system, STOP, step=STEP)
    wall = time.perf_counter() - t0
    return {"wall": wall, "rows": len(r), "final_rho": float(r["rho"][-1])}


def _measure(which: str, fmu_dir: Path) -> dict:
    out = subprocess.run([sys.executable, "-m", "quadtrack.orchestration.bench.native", "--one",
                          which,
                          "--fmu-dir", str(fmu_dir)], cwd=ROOT, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def ensure_native(build_dir: Path = BUILD_DIR) -> Path:
    """``QuadrotorPlantC.fmu``, rebuilt (in a subprocess) if missing or older than its sources."""
    fmu = build_dir / "QuadrotorPlantC.fmu"
    sources = [NATIVE / "fmi2_glue.c", NATIVE / "plant.c", NATIVE / "qt_model.h",
               NATIVE / "lagrange.h", NATIVE / "build.py", ROOT / "plant" / "quadrotor.py",
               ROOT / "contract" / "variables.py", ROOT / "contract" / "signals.py"]
    if not fmu.exists() or fmu.stat().st_mtime < max(p.stat().st_mtime for p in sources):
        subprocess.run([sys.executable, "-m", "quadtrack.fmus.native.build", "-d", str(build_dir)],
                       cwd=ROOT, check=True, capture_output=True)
    return fmu


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m quadtrack.orchestration.bench.native")
    ap.add_argument("--one", choices=sorted(SYSTEMS), help=argparse.SUPPRESS)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--fmu-dir", type=Path, default=None,
                    help="build and take every FMU from this folder (default: fmus/build/, "
                         "rebuilt if stale)")
    args = ap.parse_args(argv)
    if args.one:
        print(json.dumps(_one(args.one, args.fmu_dir)))
        return 0
    fmu_dir = args.fmu_dir or BUILD_DIR
    if args.fmu_dir is None:
        from quadtrack.orchestration.build import ensure_fmus

        ensure_fmus()
    elif not (fmu_dir / "QuadrotorPlant.fmu").exists():
        subprocess.run([sys.executable, "-m", "quadtrack.fmus.build", "-d", str(fmu_dir)], cwd=ROOT,
                       check=True, capture_output=True)
    native = ensure_native(fmu_dir)
    costs = step_costs({"QuadrotorPlant (pythonfmu)": fmu_dir / "QuadrotorPlant.fmu",
                        "QuadrotorPlantC (C)": native}, args.repeats)
    print(f"one plant step through fmpy's low-level API, median of {args.repeats} x 2000 steps:")
    print(f"  {'FMU':<28}{'empty call':>12}{'doStep':>12}{'set+doStep+get':>16}   [us]")
    for label, c in costs.items():
        print(f"  {label:<28}{c['empty']:>12.2f}{c['doStep']:>12.2f}{c['step']:>16.2f}")
    (py, nat) = costs.values()
    print(f"  ratio Python/C{'':<14}{py['empty'] / nat['empty']:>12.1f}"
          f"{py['doStep'] / nat['doStep']:>12.1f}{py['step'] / nat['step']:>16.1f}")
    print("  (empty call: fmi2GetReal of no variables, the cost of a call through ctypes and, "
          "for\n  pythonfmu, into the interpreter)")
    runs = {w: [] for w in SYSTEMS}
    for _ in range(args.repeats):
        for w in SYSTEMS:
            runs[w].append(_measure(w, fmu_dir))
    med = {w: statistics.median(x["wall"] for x in runs[w]) for w in SYSTEMS}
    print(f"\nPC&STSM ground scenario with disturbances, {STOP:g} s at {STEP * 1e3:g} ms, our "
          f"master (Gauss-Seidel), median of {args.repeats}:")
    print(f"  {'system':<34}{'wall [s]':>10}{'RTF':>8}{'final rho [m]':>15}")
    for w, name in SYSTEMS.items():
        rho = runs[w][0]["final_rho"]
        print(f"  {name + ' (' + w + ' plant)':<34}{med[w]:>10.3f}{STOP / med[w]:>8.1f}"
              f"{rho:>15.6f}")
    print(f"  native / python wall time: {med['native'] / med['python']:.2f} "
          f"(saves {med['python'] - med['native']:.3f} s of {med['python']:.3f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
