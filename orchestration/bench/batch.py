"""``make bench``, the batched runner (issue 29): world-steps per second per core of PC&STSM
ground (every block a native twin, the paper's disturbances; 8 s at 1 ms, recorded every
10 ms as a campaign records) on three routes, side by side in one run:

* ``floor``: fmus/native/floor.c, the model files linked directly, one world, the loop alone;
* ``kernel``: our master over the twins' FMUs, stepped by its compiled kernel, as a campaign
  worker runs a sample (``Cosimulation.reinitialize`` then ``run``), per run;
* ``batch-1``, ``batch-2``: :func:`~quadtrack.orchestration.cosim.batch.run_batch` of
  ``--worlds`` samples of robustness.toml's box on 1 and 2 threads (the call as a whole:
  checking the values, stepping, the Results); per core is the rate over the threads; the
  worlds in lane groups of W (batch.LANES, printed) as run_batch steps them;
* ``batch-1-alone``: the same on 1 thread with the worlds one after the other, no lanes
  (``run_batch(lanes=False)``): what the lanes gain.

Each timed run is a fresh subprocess (``OPENBLAS_NUM_THREADS=1``), the routes interleaved
round by round so that a slow phase of the shared machine hits them all; medians of
``--repeats``, by wall time and by CPU time (the process's; the floor's as the difference of
an 8 s and a 0.8 s run): on a loaded machine the CPU figures are the ones to compare, since a
5 ms floor run is rarely preempted and a batch call of a second often is. Figures, not
assertions. The last lines project the stepping of a 100 000-sample paired study (200 000
runs of 8 s) on this machine's cores at the batch's wall and CPU rates (stepping only: the
requirements and the store are not in it).

``--drive``: instead, the CPU (user) time of one ``qt_batch_run`` call of ``--worlds`` worlds
of 8 s on one thread without the interpreter (``batch_drive.c``, as bench.instructions
drives it), in lane groups and one world at a time, for PC&STSM and 2-SMC: the least of
``--repeats`` runs, interleaved (a figure less swung by the load than the rates).

``python -m quadtrack.orchestration.bench.batch [--repeats N] [--worlds N] [--fmu-dir DIR]
[--drive]``
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from quadtrack.paths import BUILD_DIR, ROOT

STOP, STEP, INTERVAL = 8.0, 1e-3, 0.01
ROUTES = ("floor", "kernel", "batch-1-alone", "batch-1", "batch-2")
KERNEL_RUNS = 10
#: the batched runner's call without the interpreter (bench.instructions counts it, --drive
#: times it)
DRIVER = Path(__file__).with_name("batch_drive.c")


def _system(fmu_dir: Path, controller: str = "pcstsm"):
    """The bench's system: ``controller``'s all-native ground system (pcstsm | smc2), with the
    paper's disturbances."""
    from quadtrack.orchestration.catalog import native_system_file, variation_files
    from quadtrack.orchestration.cosim import System

    return System.load(native_system_file(controller), variation_files("disturbed"),
                       fmu_dir=fmu_dir)


def _samples(n: int) -> list[dict]:
    from quadtrack.orchestration.campaigns.sampling import samples
    from quadtrack.orchestration.campaigns.spec import load_spec
    from quadtrack.orchestration.catalog.specs import spec_path

    pool = samples(load_spec(spec_path("robustness")))
    return [pool[i % len(pool)] for i in range(n)]


def one(route: str, fmu_dir: Path, worlds: int) -> dict:
    """One timed measurement of ``route`` in this process: world-steps and seconds."""
    n = round(STOP / STEP)
    system = _system(fmu_dir)
    if route == "kernel":
        from quadtrack.orchestration.cosim import Cosimulation

        picked = _samples(KERNEL_RUNS)
        with Cosimulation(system, STEP) as co:
            co.reinitialize(picked[0])
            co.run(STOP, INTERVAL)  # warm: the libraries loaded, the kernel's tables made
            t0, c0 = time.perf_counter(), time.process_time()
            for s in picked:
                co.reinitialize(s)
                res = co.run(STOP, INTERVAL)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        assert res.meta["stepper"] == "kernel", res.meta
        return {"world_steps": n * len(picked), "wall": wall, "cpu": cpu, "threads": 1}
    from quadtrack.orchestration.cosim import batch

    threads = int(route.split("-")[1])
    lanes = not route.endswith("-alone")
    picked = _samples(worlds)
    batch.run_batch(system, picked[:2], STOP, STEP, INTERVAL, threads=1)  # warm (built)
    t0, c0 = time.perf_counter(), time.process_time()
    got = batch.run_batch(system, picked, STOP, STEP, INTERVAL, threads=threads, lanes=lanes)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    assert got.engine == "batch", got.note
    return {"world_steps": n * (len(picked) - len(got.handed)), "wall": wall, "cpu": cpu,
            "threads": threads, "handed": len(got.handed)}


def _floor(floor: Path, fmu_dir: Path, env: dict) -> dict:
    """The floor's loop: its own wall time, and its CPU time as the difference of an 8 s run
    and a 0.8 s one (the process's start cancelled out)."""
    system = _system(fmu_dir)
    args = [f"{comp}.{name}={float(v)!r}" for comp, c in system.components.items()
            for name, v in c.parameters.items()]

    def run(stop):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        out = subprocess.run([str(floor), repr(stop), repr(STEP), "target", "disturbance",
                              "plant", "apfpc", "stsm", "--", *args], capture_output=True,
                             text=True, check=True, env=env)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        return json.loads(out.stdout), cpu

    short, cpu_short = run(STOP / 10)
    r, cpu = run(STOP)
    return {"world_steps": r["steps"], "wall": r["wall"], "threads": 1,
            "cpu": (cpu - cpu_short) * r["steps"] / (r["steps"] - short["steps"])}


def _measure(route: str, fmu_dir: Path, floor: Path, worlds: int) -> dict:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    if route == "floor":
        return _floor(floor, fmu_dir, env)
    out = subprocess.run([sys.executable, "-m", "quadtrack.orchestration.bench.batch", "--one",
                          route, "--fmu-dir", str(fmu_dir), "--worlds", str(worlds)], cwd=ROOT,
                         capture_output=True, text=True, check=True, env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def table(results: dict[str, list[dict]]) -> list[str]:
    """The markdown table of the medians: world-steps per second per core (wall time), its
    ratio to the floor, the time of one 8 s run per core; then the same rate per CPU second
    (the process's CPU time, which a loaded machine's waits do not enter: a short floor run
    is less often preempted than a long batch call, so the wall ratio favours the floor)."""
    def rate(r):
        return r["world_steps"] / r["wall"] / r["threads"]

    def cpu_rate(r):
        return r["world_steps"] / r["cpu"]

    med = {k: statistics.median(rate(r) for r in v) for k, v in results.items() if v}
    cpu = {k: statistics.median(cpu_rate(r) for r in v) for k, v in results.items() if v}
    floor, cpu_floor = med.get("floor", float("nan")), cpu.get("floor", float("nan"))
    lines = ["| route | world-steps/s per core | × floor | 8 s run per core (ms) "
             "| world-steps per CPU s | × floor (CPU) |", "|---|---|---|---|---|---|"]
    for route, v in med.items():
        lines.append(f"| {route} | {v:,.0f} | {v / floor:.2f} | "
                     f"{1e3 * STOP / STEP / v:.2f} | {cpu[route]:,.0f} | "
                     f"{cpu[route] / cpu_floor:.2f} |")
    return lines


def write_tables(path: Path, stop: float, fmu_dir: Path, worlds: int = 1,
                 controller: str = "pcstsm") -> None:
    """One batch call's tables (batch.c's QbRun) for ``worlds`` samples of robustness.toml's
    box on the bench's system with ``controller`` (pcstsm | smc2), as
    ``batch_drive.c`` reads them."""
    import struct

    import numpy as np

    from quadtrack.orchestration.cosim import batch
    from quadtrack.orchestration.cosim.grid import time_grid

    system = _system(fmu_dir, controller)
    plan = batch.plan(system)
    r0 = np.array([batch._world_values(plan, s) for s in _samples(worlds)])
    n, every, n_rows = time_grid(0.0, stop, STEP, INTERVAL)
    t = plan.tables
    with open(path, "wb") as f:
        f.write(struct.pack("5q", plan.r_off.size - 1, t["ny"], n, every, n_rows))
        f.write(struct.pack("3d", 0.0, STEP, stop))
        for a in [*(t[k] for k in ("model", "nx", "r_off", "in_off", "in_dst", "in_src",
                                   "out_off", "out_r")), np.arange(t["ny"]), r0]:
            a = np.ascontiguousarray(a, dtype=np.float64 if a.dtype.kind == "f" else np.int64)
            f.write(struct.pack("q", a.size) + a.tobytes())


def batch_driver(out: Path) -> Path:
    """``batch_drive.c`` compiled into ``out``."""
    proc = subprocess.run(["gcc", "-O2", "-o", str(out), str(DRIVER), "-ldl"],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"compiling {DRIVER.name} failed:\n{proc.stderr}")
    return out


def drive_cpu(fmu_dir: Path, worlds: int, runs: int,
              against: Path | None = None) -> dict[tuple[str, str], float]:
    """{(controller, "lanes" | "alone"): the least user CPU seconds of ``runs`` interleaved
    ``batch_drive`` calls of ``worlds`` worlds of :data:`STOP` s on one thread}; with
    ``against`` (another build of the library, e.g. of an older commit: the same QbRun ABI),
    its calls too, interleaved, as (controller, "against lanes" | "against alone")."""
    from quadtrack.orchestration.cosim import batch

    lib = str(batch.default_path())
    batch.load()  # built if missing
    best: dict[tuple[str, str], float] = {}
    with tempfile.TemporaryDirectory(prefix="quadtrack_bench_drive_") as t:
        drive = str(batch_driver(Path(t) / "drive"))
        for controller in ("pcstsm", "smc2"):
            write_tables(Path(t) / controller, STOP, fmu_dir, worlds, controller)
        libs = [("", lib)] + ([("against ", str(against))] if against else [])
        for _ in range(runs):
            for (name, so), controller, (how, lanes) in itertools.product(
                    libs, ("pcstsm", "smc2"), (("lanes", "0"), ("alone", "1"))):
                before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime
                subprocess.run([drive, so, str(Path(t) / controller), "1", lanes],
                               check=True, capture_output=True)
                used = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime - before
                key = (controller, name + how)
                best[key] = min(best.get(key, used), used)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m quadtrack.orchestration.bench.batch",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--worlds", type=int, default=64, help="samples per batch call")
    ap.add_argument("--fmu-dir", type=Path, default=BUILD_DIR)
    ap.add_argument("--one", choices=ROUTES[1:], help=argparse.SUPPRESS)
    ap.add_argument("--drive", action="store_true", help="the CPU time of one call without "
                    "the interpreter, lanes and one world at a time (see above)")
    ap.add_argument("--against", type=Path, help="with --drive: another build of the "
                    "library (same ABI) timed in the same interleaving")
    args = ap.parse_args(argv)
    if args.one:
        print(json.dumps(one(args.one, args.fmu_dir, args.worlds)))
        return 0
    if args.repeats < 1 or args.worlds < 1:
        print("--repeats and --worlds must be at least 1", file=sys.stderr)
        return 2
    if args.drive:
        if args.against is not None and not args.against.is_file():
            print(f"--against: no such library {args.against}", file=sys.stderr)
            return 2
        best = drive_cpu(args.fmu_dir, args.worlds, args.repeats, args.against)
        print(f"one qt_batch_run call of {args.worlds} worlds of {STOP:g} s on one thread "
              f"(batch_drive), user CPU, the least of {args.repeats} interleaved runs:")
        for (controller, how), sec in best.items():
            print(f"  {controller} {how}: {sec * 1e3:.0f} ms ({sec * 1e3 / args.worlds:.2f} ms "
                  "per world)")
        print(f"load average: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
        return 0
    from quadtrack.fmus.native.build import build_floor

    results: dict[str, list[dict]] = {r: [] for r in ROUTES}
    with tempfile.TemporaryDirectory(prefix="quadtrack_bench_batch_") as t:
        floor = build_floor(Path(t) / "floor")
        for _ in range(args.repeats):
            for route in ROUTES:
                results[route].append(_measure(route, args.fmu_dir, floor, args.worlds))
    print(f"PC&STSM ground, native twins, {STOP:g} s at {STEP * 1e3:g} ms, recorded every "
          f"{INTERVAL * 1e3:g} ms; {args.worlds} worlds per batch; medians of {args.repeats}")
    print("\n".join(table(results)))
    from quadtrack.orchestration.cosim import batch

    print(f"lanes: W = {batch.load().qt_batch_lanes()} worlds per lane group (batch.LANES; "
          "batch-1-alone: one world at a time)")
    print(f"load average: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
    runs = 200_000
    for what, key in (("wall", "wall"), ("CPU", "cpu")):
        per_core = statistics.median(  # batch-1: one thread, so per core either way
            r["world_steps"] / r[key] for r in results["batch-1"])
        print(f"stepping of a 100 000-sample paired study ({runs} runs of {STOP:g} s) at "
              f"batch-1's {what} rate on {cores} cores: "
              f"{runs * STOP / STEP / per_core / cores / 60:.1f} min")
    return 0


if __name__ == "__main__":
    sys.exit(main())
