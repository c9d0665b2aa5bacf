"""``python -m quadtrack.orchestration.bench.instructions``: the instructions one communication
step costs on each route (issue 20's goals), a figure the load of a shared machine does not
change, unlike the wall times of :mod:`.twins`.

Each route runs in a fresh process under ``valgrind --tool=callgrind`` twice, for a short and a
long run of the PC&STSM ground scenario with the paper's disturbances at 1 ms (the system of
:mod:`.twins`); the difference of the two instruction counts over the difference of their step
counts is the cost of one step, with the interpreter's start, the imports, the loading and the
instantiation cancelled out. Routes: the floor (fmus/native/floor.c), our master over the native
twins and over the Python FMUs, each through its kernel and its Python loop
(``QUADTRACK_KERNEL=0``), and the in-process blocks.

The route ``batch`` counts the batched runner's C call alone (``qt_batch_run``, :data:`WORLDS`
worlds of the same system, the paper's disturbances, recorded every 10 ms, in lane groups),
per world-step; ``batch-alone`` the same call with the worlds one after the other (no lanes):
``batch-smc2`` and ``batch-smc2-alone`` the same for the 2-SMC system;
its tables are written by this process and the call is made by ``batch_drive.c`` (compiled
here), since the interpreter's start under valgrind takes minutes; each also prints the
records' digest, the same for two libraries (or ways) that step the worlds bit for bit alike.

``python -m quadtrack.orchestration.bench.instructions [--fmu-dir DIR] [--routes ...]
[--batch-library SO]``
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from quadtrack.paths import ROOT

from . import twins

#: simulated seconds of the short and the long run
SHORT, LONG = 0.4, 2.4
ROUTES = ("floor", "master-native", "master-native-loop", "inprocess", "master-python",
          "master-python-loop", "batch", "batch-alone", "batch-smc2", "batch-smc2-alone")
#: worlds of the batch routes' call: two lane groups of batch.LANES = 4, so that the count is
#: of full groups (one world would leave three lanes idle)
WORLDS = 8
_COLLECTED = re.compile(r"Collected\s*:\s*(\d+)")


def _child(route: str, stop: float, fmu_dir: Path) -> None:
    """One run of ``route`` for ``stop`` s in this process (under valgrind)."""
    if route == "inprocess":
        from quadtrack.orchestration.catalog import run_scenario, scenario

        run_scenario(scenario("ground", "disturbed"), "inprocess", step=twins.STEP,
                     stop_time=stop)
        return
    from quadtrack.orchestration.cosim import Cosimulation

    with Cosimulation(twins._system("native" in route, fmu_dir), twins.STEP) as co:
        co.run(stop)


def _count(route: str, stop: float, fmu_dir: Path, floor: Path) -> int:
    """The instructions callgrind counts in a whole process running ``route`` for ``stop`` s."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    if route.endswith("-loop"):
        env[twins.KERNEL_ENV] = "0"
    if route == "floor":
        cmd = [str(floor), repr(stop), repr(twins.STEP), "target", "disturbance", "plant",
               "apfpc", "stsm", "--", *twins._floor_args(fmu_dir)]
    else:
        cmd = [sys.executable, "-m", __spec__.name, "--child", route, "--stop", repr(stop),
               "--fmu-dir", str(fmu_dir)]
    proc = subprocess.run(["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null",
                           *cmd], cwd=ROOT, env=env, capture_output=True, text=True)
    found = _COLLECTED.findall(proc.stderr)
    if proc.returncode != 0 or not found:
        raise SystemExit(f"{route}: valgrind failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return int(found[-1])


def batch_per_step(fmu_dir: Path, library: Path | None = None, alone: bool = False,
                   worlds: int = WORLDS, controller: str = "pcstsm") -> tuple[float, str]:
    """Instructions per world-step of the batched runner's call (a 2.4 s run less a 0.4 s
    one, of ``worlds`` worlds of ``controller``'s system; ``alone``: one after the other,
    without lanes), and the digest of 16 worlds of 8 s (the same bits, the same digest)."""
    from quadtrack.orchestration.cosim import batch

    from .batch import batch_driver, write_tables

    lib = str(library or batch.default_path())
    lanes = "1" if alone else "0"  # batch_drive's LANES: 1 one world at a time, 0 groups
    batch.load(library)  # built if missing
    with tempfile.TemporaryDirectory(prefix="quadtrack_batch_drive_") as t:
        drive = batch_driver(Path(t) / "drive")
        counts = []
        for stop in (SHORT, LONG):
            tables = Path(t) / f"tables-{stop}"
            write_tables(tables, stop, fmu_dir, worlds, controller)
            # the call alone: not the driver's reading of the tables and digest of the rows
            proc = subprocess.run(["valgrind", "--tool=callgrind",
                                   "--callgrind-out-file=/dev/null",
                                   "--toggle-collect=qt_batch_run", str(drive), lib,
                                   str(tables), "1", lanes], capture_output=True, text=True)
            found = _COLLECTED.findall(proc.stderr)
            if proc.returncode != 0 or not found:
                raise SystemExit(f"batch: valgrind failed ({proc.returncode}):\n"
                                 f"{proc.stderr[-2000:]}")
            counts.append(int(found[-1]))
        write_tables(Path(t) / "digest", 8.0, fmu_dir, 16, controller)
        digest = subprocess.run([str(drive), lib, str(Path(t) / "digest"), "1", lanes],
                                check=True, capture_output=True, text=True).stdout.strip()
    return (counts[1] - counts[0]) / round((LONG - SHORT) / twins.STEP) / worlds, digest


def per_step(route: str, fmu_dir: Path, floor: Path) -> float:
    """Instructions per communication step of ``route``."""
    steps = round((LONG - SHORT) / twins.STEP)
    return (_count(route, LONG, fmu_dir, floor) - _count(route, SHORT, fmu_dir, floor)) / steps


BATCH_ROUTES = {
    "batch": ("native", f"the batched runner's C call, per world ({WORLDS}, in lane groups)"),
    "batch-alone": ("native", f"the batched runner's C call, per world ({WORLDS}, one by one)"),
    "batch-smc2": ("native", f"the same, 2-SMC's system ({WORLDS}, in lane groups)"),
    "batch-smc2-alone": ("native", f"the same, 2-SMC's system ({WORLDS}, one by one)")}


def table(counts: dict[str, float]) -> str:
    """The markdown table: instructions per step, against the floor and the in-process route."""
    floor, inproc = counts.get("floor"), counts.get("inprocess")
    lines = ["| route | FMUs | instructions per step | × floor | × in-process |",
             "|---|---|---|---|---|"]
    for route, n in counts.items():
        fmus, how = twins.ROUTES.get(route) or BATCH_ROUTES[route]
        native = route in ("floor", *BATCH_ROUTES) or "native" in route
        vs_floor = f"{n / floor:.2f}" if floor and native else ""
        vs_inproc = f"{n / inproc:.2f}" if inproc and not native else ""
        lines.append(f"| {how} | {fmus} | {n / 1e3:.1f}k | {vs_floor} | {vs_inproc} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m quadtrack.orchestration.bench.instructions",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--child", choices=ROUTES, help=argparse.SUPPRESS)
    ap.add_argument("--stop", type=float, help=argparse.SUPPRESS)
    ap.add_argument("--fmu-dir", type=Path, default=twins.FMU_DIR)
    ap.add_argument("--routes", nargs="+", choices=ROUTES, default=list(ROUTES))
    ap.add_argument("--batch-library", type=Path, help="the batched runner's library to "
                    "count (default: this checkout's, built if missing)")
    args = ap.parse_args(argv)
    if args.child:
        _child(args.child, args.stop, args.fmu_dir)
        return 0
    if shutil.which("valgrind") is None:
        print("valgrind is not on PATH: no instruction counts (install valgrind)")
        return 0
    if shutil.which("gcc") is None:
        print("gcc is not on PATH: no floor, native twins or kernel to count")
        return 0
    from quadtrack.fmus.native.build import build_floor

    with tempfile.TemporaryDirectory(prefix="quadtrack_floor_") as t:
        floor = build_floor(Path(t) / "floor")
        counts = {}
        for route in args.routes:
            if route in BATCH_ROUTES:
                counts[route], digest = batch_per_step(
                    args.fmu_dir, args.batch_library, alone=route.endswith("-alone"),
                    controller="smc2" if "smc2" in route else "pcstsm")
                print(f"  {route}: {digest}", file=sys.stderr)
            else:
                counts[route] = per_step(route, args.fmu_dir, floor)
            print(f"  {route}: {counts[route]:,.0f} instructions per step",
                  file=sys.stderr, flush=True)
    print(f"PC&STSM ground, disturbed, at {twins.STEP * 1e3:g} ms: instructions per "
          f"communication step (callgrind, a {LONG:g} s run less a {SHORT:g} s one):\n")
    print(table(counts))
    return 0


if __name__ == "__main__":
    sys.exit(main())
