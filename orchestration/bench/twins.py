"""``make bench``, the native twins' table (issue 13): PC&STSM ground with the paper's
disturbances, 20 s at 1 ms, all-Python against all-native FMUs, side by side in one run:

* through our master (orchestration/cosim/master.py, Gauss-Seidel, every output recorded each step);
* through fmpy's container FMU (``QuadrotorTracking.fmu``, ``QuadrotorTrackingNative.fmu``)
  with ``fmpy.simulate_fmu`` recording every step, and for the native one also as
  ``fmpy simulate`` runs it (its default output interval; the container steps 1 ms inside),
  and its ``fmi2DoStep`` alone (the compiled stepping kernel: fmpy's container loop);
* through libcosim (libcosimpy, its fixed-step algorithm: Jacobi, every output observed);
* the floor: one C loop of the same equations (fmus/native/floor.c, the model files linked
  directly, no FMI).

Each timed run is a fresh subprocess (``OPENBLAS_NUM_THREADS=1``: numpy's idle BLAS threads
would otherwise spin on the shared cores); ``run`` is the simulation call alone, ``total`` adds
loading and instantiation (and, for the ``fmpy simulate`` command, the interpreter's start).
Medians of ``--repeats``. Figures, not assertions: timings on a shared machine are noisy, so
compare the ratios within one run.

``python -m quadtrack.orchestration.bench.twins [--repeats N] [--fmu-dir DIR]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from quadtrack.paths import BUILD_DIR, ROOT

FMU_DIR = BUILD_DIR
STOP, STEP = 20.0, 1e-3
ROUTES = {
    # route: (FMU set, through what)
    "master-python": ("Python", "our master"),
    "master-native": ("native", "our master"),
    "container-python": ("Python", "fmpy container, simulate_fmu, every step recorded"),
    "container-native": ("native", "fmpy container, simulate_fmu, every step recorded"),
    "fmpy-simulate-native": ("native", "`fmpy simulate QuadrotorTrackingNative.fmu`"),
    "container-steps-native": ("native", "the same container's doStep alone (40 ms steps)"),
    "libcosim-python": ("Python", "libcosim (Jacobi), every output observed"),
    "libcosim-native": ("native", "libcosim (Jacobi), every output observed"),
    "floor": ("C loop", "fmus/native/floor.c, the model files linked directly"),
}


def _system(native: bool, fmu_dir: Path):
    from quadtrack.orchestration.catalog import native_system_file, system_file, variation_files
    from quadtrack.orchestration.cosim import System

    ssd = native_system_file("pcstsm") if native else system_file("pcstsm", "ground")
    return System.load(ssd, variation_files("disturbed"), fmu_dir=fmu_dir)


def _one(route: str, fmu_dir: Path) -> dict:
    """Run ``route`` once in this process: {"run": s, "total": s, "rho": final distance}."""
    t0 = time.perf_counter()
    native = route.endswith("native")
    if route.startswith("master"):
        from quadtrack.orchestration.cosim import simulate

        system = _system(native, fmu_dir)
        t1 = time.perf_counter()
        res = simulate(system, STOP, step=STEP)
    elif route in ("container-python", "container-native"):
        import fmpy

        name = "QuadrotorTrackingNative" if native else "QuadrotorTracking"
        fmu = fmpy.extract(str(fmu_dir / f"{name}.fmu"))
        t1 = time.perf_counter()
        res = fmpy.simulate_fmu(fmu, stop_time=STOP, output_interval=STEP,
                                start_values={"PaperDisturbance.scale": 1.0})
    elif route == "fmpy-simulate-native":
        import fmpy

        fmu = fmpy.extract(str(fmu_dir / "QuadrotorTrackingNative.fmu"))
        t1 = time.perf_counter()
        res = fmpy.simulate_fmu(fmu, stop_time=STOP, start_values={"PaperDisturbance.scale": 1.0})
    elif route == "container-steps-native":
        from quadtrack.orchestration.fmi import FmuInstance

        # logging off: the container then passes on only its components' problems, and
        # fmpy simulate's default instantiates it that way too
        inst = FmuInstance("bench", fmu_dir / "QuadrotorTrackingNative.fmu", logging_on=False)
        inst.initialize(0.0, {"PaperDisturbance.scale": 1.0})
        h, n = 0.04, int(round(STOP / 0.04))  # fmpy simulate's default output interval here
        t1 = time.perf_counter()
        for k in range(n):
            inst.do_step(k * h, h)
        t2 = time.perf_counter()
        rho = inst.get_values(["rho"])[0]
        inst.free()
        return {"run": t2 - t1, "total": t2 - t0, "rho": rho}
    elif route.startswith("libcosim"):
        from .thirdparty import run_libcosim

        system = _system(native, fmu_dir)
        t1 = time.perf_counter()
        res = run_libcosim(system, STOP, STEP, via="api")
    else:
        raise SystemExit(f"unknown route {route}")
    t2 = time.perf_counter()
    return {"run": t2 - t1, "total": t2 - t0, "rho": _rho(res)}


def _rho(res) -> float:
    names = res.dtype.names if hasattr(res, "dtype") else res.names
    return float(res["rho"][-1]) if "rho" in names else float("nan")


def _floor_args(fmu_dir: Path) -> list[str]:
    """The floor's command-line parameters: every value the system binds."""
    system = _system(True, fmu_dir)
    return [f"{comp}.{name}={float(v)!r}" for comp, c in system.components.items()
            for name, v in c.parameters.items()]


def _measure(route: str, fmu_dir: Path, floor: Path | None) -> dict:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    if route == "floor":
        out = subprocess.run([str(floor), repr(STOP), repr(STEP), "target", "disturbance",
                              "plant", "apfpc", "stsm", "--", *_floor_args(fmu_dir)],
                             capture_output=True, text=True, check=True, env=env)
        r = json.loads(out.stdout)
        return {"run": r["wall"], "total": float("nan"), "rho": r["last"]["rho"]}
    if route == "fmpy-simulate-native":  # the command as a user types it, interpreter and all
        with tempfile.TemporaryDirectory(prefix="quadtrack_bench_") as t:
            t0 = time.perf_counter()
            subprocess.run([str(Path(sys.executable).parent / "fmpy"), "simulate",
                            str(fmu_dir / "QuadrotorTrackingNative.fmu"), "--stop-time",
                            repr(STOP), "--start-values", "PaperDisturbance.scale", "1",
                            "--output-file", str(Path(t) / "out.csv")], check=True, env=env,
                           capture_output=True, cwd=t)
            command = time.perf_counter() - t0
    out = subprocess.run([sys.executable, "-m", "quadtrack.orchestration.bench.twins", "--one",
                          route,
                          "--fmu-dir", str(fmu_dir)], cwd=ROOT, capture_output=True, text=True,
                         check=True, env=env)
    r = json.loads(out.stdout.strip().splitlines()[-1])
    if route == "fmpy-simulate-native":
        r["total"] = command
    return r


def table(results: dict[str, list[dict]]) -> str:
    """The markdown table of the medians (run, total, real-time factor, final ρ)."""
    floor = statistics.median(r["run"] for r in results["floor"]) if "floor" in results else None
    lines = ["| route | FMUs | run (s) | RTF | × floor | total (s) | ρ(20 s) (m) |",
             "|---|---|---|---|---|---|---|"]
    for route, runs in results.items():
        fmus, how = ROUTES[route]
        run = statistics.median(r["run"] for r in runs)
        total = statistics.median(r["total"] for r in runs)
        lines.append(f"| {how} | {fmus} | {run:.3f} | {STOP / run:.0f} | "
                     f"{run / floor:.1f} | " + ("–" if total != total else f"{total:.2f}")
                     + f" | {runs[0]['rho']:.6f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m quadtrack.orchestration.bench.twins",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--one", help=argparse.SUPPRESS)
    ap.add_argument("--fmu-dir", type=Path, default=FMU_DIR)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--routes", nargs="+", choices=list(ROUTES), default=list(ROUTES))
    args = ap.parse_args(argv)
    if args.one:
        print(json.dumps(_one(args.one, args.fmu_dir)))
        return 0
    from quadtrack.fmus.native.build import build_floor

    with tempfile.TemporaryDirectory(prefix="quadtrack_floor_") as t:
        floor = build_floor(Path(t) / "floor")
        results = {}
        for route in args.routes:
            results[route] = [_measure(route, args.fmu_dir, floor) for _ in range(args.repeats)]
            print(f"  {route}: " + ", ".join(f"{r['run']:.3f} s" for r in results[route]),
                  file=sys.stderr, flush=True)
    print(f"PC&STSM ground, disturbed, {STOP:g} s at {STEP * 1e3:g} ms, median of "
          f"{args.repeats} (RTF = simulated / run time):\n")
    print(table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
