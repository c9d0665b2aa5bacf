"""``make bench``, every route side by side (issues 13 and 20): PC&STSM ground with the
paper's disturbances, 20 s at 1 ms, the Python FMUs against the native twins, in one run:

* the in-process blocks (the model classes called directly, no FMI);
* our master (orchestration/cosim/master.py, Gauss-Seidel, every output recorded each step),
  stepped by its compiled kernel (cosim/kernel.c) and by its Python loop (``QUADTRACK_KERNEL=0``);
  ``run`` is ``simulate()`` (instantiation and initialization included), ``steps`` is
  ``Cosimulation.run`` alone;
* ``quadtrack simulate pcstsm-native-all.ssd`` and ``fmpy simulate QuadrotorTrackingNative.fmu``,
  whole commands (interpreter start, imports, CSV file), at fmpy's default recording interval
  (:func:`fmpy_interval`: 32 ms here);
* fmpy's container FMU (``QuadrotorTracking.fmu``, ``QuadrotorTrackingNative.fmu``) with
  ``fmpy.simulate_fmu`` recording every step, and the native one's ``fmi2DoStep`` alone at
  that interval (fmpy's compiled container loop);
* libcosim (libcosimpy, its fixed-step algorithm: Jacobi, every output observed);
* the floor: one C loop of the same equations (fmus/native/floor.c, the model files linked
  directly, no FMI).

Each timed run is a fresh subprocess (``OPENBLAS_NUM_THREADS=1``: numpy's idle BLAS threads
would otherwise spin on the shared cores; bytecode caches on, as in a user's shell);
``total`` adds loading (and, for the commands, the interpreter's start). Medians of
``--repeats``, the routes interleaved round by round so that a slow phase of the shared
machine hits them all. Figures, not assertions: compare the ratios within one run.

``python -m quadtrack.orchestration.bench.twins [--repeats N] [--fmu-dir DIR] [--routes ...]``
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

from quadtrack.paths import BUILD_DIR, ROOT, SYSTEMS_DIR

FMU_DIR = BUILD_DIR
STOP, STEP = 20.0, 1e-3
NATIVE_FMU = "QuadrotorTrackingNative.fmu"
ROUTES = {
    # route: (FMU set, through what)
    "inprocess": ("Python models", "in-process blocks, no FMI"),
    "master-python": ("Python", "our master, kernel"),
    "master-python-loop": ("Python", "our master, Python loop"),
    "master-native": ("native", "our master, kernel"),
    "master-native-loop": ("native", "our master, Python loop"),
    "quadtrack-simulate-native": ("native", "`quadtrack simulate pcstsm-native-all.ssd`, "
                                            "fmpy's default interval"),
    "fmpy-simulate-native": ("native", f"`fmpy simulate {NATIVE_FMU}`, its default interval"),
    "container-python": ("Python", "fmpy container, simulate_fmu, every step recorded"),
    "container-native": ("native", "fmpy container, simulate_fmu, every step recorded"),
    "container-steps-native": ("native", "the same container's doStep alone, fmpy's default "
                                         "interval"),
    "libcosim-python": ("Python", "libcosim (Jacobi), every output observed"),
    "libcosim-native": ("native", "libcosim (Jacobi), every output observed"),
    "floor": ("C loop", "fmus/native/floor.c, the model files linked directly"),
}
KERNEL_ENV = "QUADTRACK_KERNEL"


def fmpy_interval(fmu: Path) -> float:
    """The output interval ``fmpy simulate`` uses for ``fmu`` over the run (fmpy 0.3.32's
    rule for Co-Simulation: the default experiment's step, doubled while the run would have
    more than 1000 intervals)."""
    from fmpy import read_model_description

    interval = float(read_model_description(str(fmu)).defaultExperiment.stepSize)
    while STOP / interval > 1000:
        interval *= 2
    return interval


def _system(native: bool, fmu_dir: Path):
    from quadtrack.orchestration.catalog import native_system_file, system_file, variation_files
    from quadtrack.orchestration.cosim import System

    ssd = native_system_file("pcstsm") if native else system_file("pcstsm", "ground")
    return System.load(ssd, variation_files("disturbed"), fmu_dir=fmu_dir)


def _master(native: bool, fmu_dir: Path, t0: float) -> dict:
    """``simulate()`` as its steps: load, instantiate and initialize, ``Cosimulation.run``."""
    from quadtrack.orchestration.cosim import Cosimulation

    system = _system(native, fmu_dir)
    t1 = time.perf_counter()
    with Cosimulation(system, STEP) as co:
        t2 = time.perf_counter()
        res = co.run(STOP)
        t3 = time.perf_counter()
    return {"run": t3 - t1, "steps": t3 - t2, "total": t3 - t0, "rho": _rho(res),
            "stepper": res.meta["stepper"]}


def _one(route: str, fmu_dir: Path) -> dict:
    """Run ``route`` once in this process: {"run": s, "total": s, "rho": final distance, ...}."""
    t0 = time.perf_counter()
    native = "native" in route
    if route.startswith("master"):
        return _master(native, fmu_dir, t0)
    if route == "inprocess":
        from quadtrack.orchestration.catalog import run_scenario, scenario

        sc = scenario("ground", "disturbed")
        t1 = time.perf_counter()
        res = run_scenario(sc, "inprocess", step=STEP, stop_time=STOP)
    elif route in ("container-python", "container-native"):
        import fmpy

        name = NATIVE_FMU if native else "QuadrotorTracking.fmu"
        fmu = fmpy.extract(str(fmu_dir / name))
        t1 = time.perf_counter()
        res = fmpy.simulate_fmu(fmu, stop_time=STOP, output_interval=STEP,
                                start_values={"PaperDisturbance.scale": 1.0})
    elif route == "fmpy-simulate-native":
        import fmpy

        fmu = fmpy.extract(str(fmu_dir / NATIVE_FMU))
        t1 = time.perf_counter()
        res = fmpy.simulate_fmu(fmu, stop_time=STOP, start_values={"PaperDisturbance.scale": 1.0})
    elif route == "quadtrack-simulate-native":
        from quadtrack.orchestration.cosim import simulate

        system = _system(True, fmu_dir)
        t1 = time.perf_counter()
        res = simulate(system, STOP, STEP, fmpy_interval(fmu_dir / NATIVE_FMU))
    elif route == "container-steps-native":
        from quadtrack.orchestration.fmi import FmuInstance

        # logging off: the container then passes on only its components' problems, and
        # fmpy simulate's default instantiates it that way too
        inst = FmuInstance("bench", fmu_dir / NATIVE_FMU, logging_on=False)
        inst.initialize(0.0, {"PaperDisturbance.scale": 1.0})
        h = fmpy_interval(fmu_dir / NATIVE_FMU)
        n = int(round(STOP / h))
        t1 = time.perf_counter()
        for k in range(n):
            inst.do_step(k * h, h)
        t2 = time.perf_counter()
        rho = inst.get_values(["rho"])[0]
        inst.free()
        return {"run": t2 - t1, "steps": t2 - t1, "total": t2 - t0, "rho": rho}
    elif route.startswith("libcosim"):
        from quadtrack.orchestration.thirdparty import run_libcosim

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


def _command(route: str, fmu_dir: Path, env: dict) -> float:
    """Wall time (s) of the route's command as a user types it, interpreter and all."""
    bin_dir = Path(sys.executable).parent
    with tempfile.TemporaryDirectory(prefix="quadtrack_bench_") as t:
        if route == "fmpy-simulate-native":
            cmd = [str(bin_dir / "fmpy"), "simulate", str(fmu_dir / NATIVE_FMU), "--stop-time",
                   repr(STOP), "--start-values", "PaperDisturbance.scale", "1"]
        else:
            from quadtrack.orchestration.catalog import native_system_file

            # the shipped system file, its FMUs taken from fmu_dir
            ssd = Path(t) / "pcstsm-native-all.ssd"
            ssd.write_text(native_system_file("pcstsm").read_text().replace(
                "../../fmus/build/", f"{fmu_dir.resolve()}/").replace(
                'source="ground.ssv"', f'source="{SYSTEMS_DIR / "ground.ssv"}"'))
            cmd = [str(bin_dir / "quadtrack"), "simulate", str(ssd), "--parameters",
                   str(SYSTEMS_DIR / "disturbed.ssv"), "--stop-time", repr(STOP),
                   "--output-interval", repr(fmpy_interval(fmu_dir / NATIVE_FMU)), "--quiet"]
        t0 = time.perf_counter()
        subprocess.run([*cmd, "--output-file", str(Path(t) / "out.csv")], check=True, env=env,
                       capture_output=True, cwd=t)
        return time.perf_counter() - t0


def _measure(route: str, fmu_dir: Path, floor: Path | None) -> dict:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    # as in a user's shell: bytecode caches written and used (fmpy and numpy have theirs from
    # pip; without this, a process compiles every quadtrack module it imports, 0.2 s)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    if route.endswith("-loop"):
        env[KERNEL_ENV] = "0"
    if route == "floor":
        out = subprocess.run([str(floor), repr(STOP), repr(STEP), "target", "disturbance",
                              "plant", "apfpc", "stsm", "--", *_floor_args(fmu_dir)],
                             capture_output=True, text=True, check=True, env=env)
        r = json.loads(out.stdout)
        return {"run": r["wall"], "steps": r["wall"], "total": float("nan"),
                "rho": r["last"]["rho"]}
    command = None
    if route in ("fmpy-simulate-native", "quadtrack-simulate-native"):
        command = _command(route, fmu_dir, env)
    out = subprocess.run([sys.executable, "-m", "quadtrack.orchestration.bench.twins", "--one",
                          route, "--fmu-dir", str(fmu_dir)], cwd=ROOT, capture_output=True,
                         text=True, check=True, env=env)
    r = json.loads(out.stdout.strip().splitlines()[-1])
    if command is not None:
        r["total"] = command
    return r


def _median(runs: list[dict], key: str) -> float:
    values = [r[key] for r in runs if key in r]
    return statistics.median(values) if values else float("nan")


def _cell(x: float, fmt: str) -> str:
    return "–" if x != x else format(x, fmt)


def table(results: dict[str, list[dict]]) -> str:
    """The markdown table of the medians: run, real-time factor and ratio to the floor, the
    stepping alone where it is measured apart, total, final ρ, and what stepped the master."""
    floor = _median(results["floor"], "run") if "floor" in results else float("nan")
    lines = ["| route | FMUs | run (s) | RTF | × floor | steps alone (s) | × floor | total (s) "
             "| ρ(20 s) (m) |", "|---|---|---|---|---|---|---|---|---|"]
    for route, runs in results.items():
        fmus, how = ROUTES[route]
        stepper = {r.get("stepper") for r in runs} - {None}
        if stepper and stepper != {"kernel" if "loop" not in route else "python"}:
            how += f" (**ran the {'/'.join(sorted(stepper))} loop**)"
        run, steps = _median(runs, "run"), _median(runs, "steps")
        lines.append(f"| {how} | {fmus} | {run:.3f} | {STOP / run:.0f} | {run / floor:.1f} | "
                     f"{_cell(steps, '.3f')} | {_cell(steps / floor, '.1f')} | "
                     f"{_cell(_median(runs, 'total'), '.2f')} | {runs[0]['rho']:.6f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m quadtrack.orchestration.bench.twins",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--one", help=argparse.SUPPRESS)
    ap.add_argument("--fmu-dir", type=Path, default=FMU_DIR)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--routes", nargs="+", choices=list(ROUTES), default=list(ROUTES))
    args = ap.parse_args(argv)
    if args.one:
        print(json.dumps(_one(args.one, args.fmu_dir)))
        return 0
    from quadtrack.fmus.native.build import build_floor

    with tempfile.TemporaryDirectory(prefix="quadtrack_floor_") as t:
        floor = build_floor(Path(t) / "floor")
        results = {route: [] for route in args.routes}
        for i in range(args.repeats):  # round by round: a slow phase hits every route
            for route in args.routes:
                results[route].append(_measure(route, args.fmu_dir, floor))
            print(f"  round {i + 1}/{args.repeats}: " + ", ".join(
                f"{route} {runs[-1]['run']:.3f} s" for route, runs in results.items()),
                file=sys.stderr, flush=True)
    print(f"PC&STSM ground, disturbed, {STOP:g} s at {STEP * 1e3:g} ms, median of "
          f"{args.repeats} (RTF = simulated / run time; fmpy's default interval: "
          f"{fmpy_interval(args.fmu_dir / NATIVE_FMU) * 1e3:g} ms):\n")
    print(table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
