"""``make bench`` (campaigns): throughput, per-run overhead and worker memory.

* 200 runs of 3 s (PC&STSM ground, the robustness factors): a plain loop of
  ``System.load`` + ``simulate()`` + metrics in one process, the same runs through the
  worker's reused Cosimulation without Dask, then the campaign engine with a
  LocalCluster of 1 and of 2 workers. Runs/s over the whole call (cluster start included) and
  in steady state (first to last stored batch).
* Worker memory: one process runs 1000 runs of 0.5 s through the worker's reused
  Cosimulation; its RSS after 100 and after 1000 runs.
* A paired study (issue 20): robustness.toml's systems and factors (PC&STSM and 2-SMC, 8 s
  runs) with the Python FMUs and with the native twins (``*-native-all.ssd``), each stepped
  by the master's kernel and by its Python loop, through the worker's reused Cosimulation in
  one process: seconds per run and runs/s per worker, and what a 100 000-sample paired study
  costs on this machine; then the same study through the engine on 2 workers (kernel on).

Figures, not assertions: the machine is shared, so compare the numbers of one run.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from quadtrack.paths import ROOT

SPEC = """name = "bench"
stop_time = {stop}
step = 0.001
output_interval = 0.01
[sampling]
samples = {n}
seed = 3
method = "sobol"
[[system]]
controller = "pcstsm"
[tied.mass]
parameters = ["QuadrotorPlant.m", "QuadrotorPlant.Ixx", "QuadrotorPlant.Iyy", "QuadrotorPlant.Izz"]
relative = 0.3
[parameters."PaperDisturbance.scale"]
uniform = [0.0, 2.0]
[parameters."QuadrotorPlant.phi0"]
uniform = [-0.4, 0.4]
"""


def _spec(folder: Path, n: int, stop: float):
    from quadtrack.orchestration.campaigns.spec import load_spec

    path = folder / f"bench-{n}-{stop:g}.toml"
    path.write_text(SPEC.format(n=n, stop=stop))
    return load_spec(path)


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def plain(spec) -> float:
    """Wall time (s) of every run of ``spec`` as System.load + simulate + metrics."""
    from quadtrack.orchestration.analysis.metrics import figures
    from quadtrack.orchestration.campaigns.engine import tasks
    from quadtrack.orchestration.cosim import System, simulate

    t0 = time.perf_counter()
    for task in tasks(spec):
        system = System.load(task.system.ssd, start_values=dict(task.values))
        res = simulate(system, spec.stop_time, spec.step, spec.output_interval)
        figures(res, spec.rho_d, spec.band)
    return time.perf_counter() - t0


def reused(spec) -> float:
    """Wall time (s) of every run of ``spec`` through the worker's reused Cosimulation, in
    this process, without Dask or parquet: the engine's own cost is the difference."""
    from quadtrack.orchestration.campaigns.engine import tasks
    from quadtrack.orchestration.campaigns.worker import drop_all, run_task

    t0 = time.perf_counter()
    for task in tasks(spec):
        run_task(task)
    drop_all()
    return time.perf_counter() - t0


def engine(spec, workers: int, folder: Path) -> dict:
    from quadtrack.orchestration.campaigns.engine import run_campaign

    stamps = []
    t0 = time.perf_counter()
    out = run_campaign(spec, folder / f"out-{workers}", workers=workers,
                       on_rows=lambda rows: stamps.append((time.perf_counter(), len(rows))))
    wall = time.perf_counter() - t0
    steady = (sum(n for _, n in stamps[1:]) / (stamps[-1][0] - stamps[0][0])
              if len(stamps) > 1 else float("nan"))
    return {"workers": workers, "runs": out.ok + out.failed, "failed": out.failed,
            "wall_s": wall, "runs_per_s": (out.ok + out.failed) / wall,
            "steady_runs_per_s": steady}


def memory(n: int = 1000, stop: float = 0.5) -> dict:
    """RSS (MiB) of this process after 100 and after ``n`` reused runs."""
    from quadtrack.orchestration.campaigns.engine import tasks
    from quadtrack.orchestration.campaigns.worker import run_task

    with tempfile.TemporaryDirectory() as d:
        todo = tasks(_spec(Path(d), n, stop))
    rss = {}
    t0 = time.perf_counter()
    for i, task in enumerate(todo, 1):
        row = run_task(task)
        if row["status"] != "ok":
            raise SystemExit(f"run {i} failed: {row['error']}")
        if i in (100, n):
            rss[i] = _rss_mb()
    return {"runs": n, "rss_100_mb": rss[100], f"rss_{n}_mb": rss[n],
            "wall_s": time.perf_counter() - t0}


PAIRED_SAMPLES = 100_000  # the study whose cost is printed


def _paired_spec(folder: Path, n: int, native: bool):
    """robustness.toml as ``n`` Sobol' samples (``n`` parameter sets, where its Saltelli
    design makes several per base point), its two systems as shipped or all native (the same
    factors and requirements: they are read from the shipped spec, not written again here)."""
    import re

    from quadtrack.orchestration.campaigns.spec import load_spec
    from quadtrack.orchestration.catalog import native_system_file
    from quadtrack.paths import SPECS_DIR

    text = (SPECS_DIR / "robustness.toml").read_text()
    text, found = re.subn(r"(?m)^samples = \d+.*$", f"samples = {n}", text)
    text, methods = re.subn(r'(?m)^method = "\w+"', 'method = "sobol"', text)
    assert found == methods == 1, "robustness.toml changed: update the bench"
    if native:
        for c in ("pcstsm", "smc2"):
            old = f'controller = "{c}"\ncase = "ground"\n'
            assert text.count(old) == 1, "robustness.toml changed: update the bench"
            text = text.replace(old, f'ssd = "{native_system_file(c)}"\n')
    path = folder / f"paired-{'native' if native else 'python'}.toml"
    path.write_text(text)
    return load_spec(path)


def paired(n: int = 12) -> list[dict]:
    """Seconds per run of each system of the paired study (:func:`_paired_spec`), per FMU
    set and stepper (kernel, Python loop), ``n`` samples each, in this process (one worker),
    each run made by both steppers one after the other (a slow phase of the machine hits
    both), the first sample untimed (its instantiation)."""
    from quadtrack.orchestration.campaigns.engine import tasks
    from quadtrack.orchestration.campaigns.worker import drop_all, run_task
    from quadtrack.orchestration.cosim import kernel

    out = []
    saved = os.environ.get(kernel.ENV)
    with tempfile.TemporaryDirectory() as d:
        for native in (False, True):
            spec = _paired_spec(Path(d), n + 1, native)
            walls: dict[tuple[str, str], list[float]] = {}
            try:
                for task in tasks(spec):
                    for stepper in ("kernel", "python"):
                        if stepper == "python":
                            os.environ[kernel.ENV] = "0"
                        elif saved is None:
                            os.environ.pop(kernel.ENV, None)
                        else:
                            os.environ[kernel.ENV] = saved
                        t0 = time.perf_counter()
                        row = run_task(task)
                        if row["status"] != "ok":
                            raise SystemExit(f"paired run failed: {row['error']}")
                        if task.sample > 0:
                            walls.setdefault((stepper, task.system.name), []).append(
                                time.perf_counter() - t0)
                drop_all()
            finally:
                if saved is None:
                    os.environ.pop(kernel.ENV, None)
                else:
                    os.environ[kernel.ENV] = saved
            for stepper in ("kernel", "python"):
                per_run = {name: sum(w) / len(w) for (st, name), w in walls.items()
                           if st == stepper}
                out.append({"fmus": "native" if native else "Python", "stepper": stepper,
                            "s_per_run": per_run, "load": os.getloadavg()[0]})
    return out


def paired_engine(workers: int = 2, samples: dict | None = None) -> list[dict]:
    """The paired study through the campaign engine (a LocalCluster of ``workers``, parquet
    files and all), kernel on: steady runs/s of each FMU set (``samples`` per set)."""
    samples = samples or {"Python": 20, "native": 300}
    out = []
    with tempfile.TemporaryDirectory() as d:
        for native in (False, True):
            fmus = "native" if native else "Python"
            spec = _paired_spec(Path(d), samples[fmus], native)
            e = engine(spec, workers, Path(d) / fmus)
            out.append({"fmus": fmus, **e, "load": os.getloadavg()[0]})
    return out


def paired_lines(rows: list[dict], engine_rows: list[dict] = (), workers: int = 2) \
        -> list[str]:
    """The paired study's table, and the cost of :data:`PAIRED_SAMPLES` samples."""
    lines = [f"paired study: robustness.toml's systems and factors, 8 s runs, one worker "
             f"(s/run, mean); the cost of {PAIRED_SAMPLES:,} samples x 2 systems:",
             f"  {'FMUs':<8}{'stepper':<9}{'PC&STSM':>9}{'2-SMC':>9}{'runs/s':>9}"
             f"{'core-h':>9}{f'h on {workers} cores':>14}{'load':>7}"]
    for r in rows:
        a, b = r["s_per_run"]["pcstsm"], r["s_per_run"]["smc2"]
        core_h = PAIRED_SAMPLES * (a + b) / 3600
        lines.append(f"  {r['fmus']:<8}{r['stepper']:<9}{a:>9.4f}{b:>9.4f}"
                     f"{2 / (a + b):>9.1f}{core_h:>9.2f}{core_h / workers:>14.2f}"
                     f"{r['load']:>7.1f}")
    for e in engine_rows:
        rate = e["steady_runs_per_s"]
        lines.append(f"  through the engine, {e['workers']} workers, kernel, {e['fmus']} FMUs: "
                     f"{e['runs']} runs, {rate:.1f} runs/s steady ({rate / e['workers']:.1f} "
                     f"per worker): {PAIRED_SAMPLES:,} samples in "
                     f"{2 * PAIRED_SAMPLES / rate / 3600:.2f} h (load {e['load']:.1f})")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--stop", type=float, default=3.0)
    ap.add_argument("--memory-runs", type=int, default=1000)
    ap.add_argument("--memory-only", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--paired-only", action="store_true",
                    help="only the paired study (Python and native FMUs, kernel and loop)")
    ap.add_argument("--paired-samples", type=int, default=12)
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = ap.parse_args(argv)
    if args.memory_only:
        print(json.dumps(memory(args.memory_runs)))
        return 0
    pair, pair_engine = paired(args.paired_samples), paired_engine()
    if args.paired_only:
        print("\n".join(paired_lines(pair, pair_engine)))
        return 0
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        spec = _spec(folder, args.runs, args.stop)
        # the 1-minute load average after each phase: on a shared machine a load above the
        # core count means the phase shared its cores with other work
        load = {}
        base = plain(spec)
        load["plain"] = os.getloadavg()[0]
        loop = reused(spec)
        load["reused"] = os.getloadavg()[0]
        one = engine(spec, 1, folder)
        load["engine_1"] = os.getloadavg()[0]
        two = engine(spec, 2, folder)
        load["engine_2"] = os.getloadavg()[0]
    mem = subprocess.run([sys.executable, "-m", "quadtrack.orchestration.bench.campaigns",
                          "--memory-only",
                          "--memory-runs", str(args.memory_runs)], cwd=ROOT, check=True,
                         capture_output=True, text=True)
    mem = json.loads(mem.stdout.strip().splitlines()[-1])
    per_plain = base / args.runs
    per_one = 1.0 / one["steady_runs_per_s"]
    fig = {"runs": args.runs, "stop_time_s": args.stop, "plain_wall_s": base,
           "plain_runs_per_s": args.runs / base, "reused_wall_s": loop,
           "engine_1": one, "engine_2": two,
           "overhead_1_worker_pct": 100.0 * (per_one / per_plain - 1.0),
           "overhead_vs_reused_pct": 100.0 * (per_one / (loop / args.runs) - 1.0),
           "speedup_2_vs_1": two["steady_runs_per_s"] / one["steady_runs_per_s"],
           "memory": mem, "load_average_1min": load}
    print(f"{args.runs} runs of {args.stop:g} s (PC&STSM ground), cores: {os.cpu_count()}")
    print(f"  plain loop (load + simulate + metrics): {base:7.1f} s  "
          f"{args.runs / base:6.2f} runs/s   (load {load['plain']:.1f})")
    print(f"  reused Cosimulation loop, no Dask:      {loop:7.1f} s  "
          f"{args.runs / loop:6.2f} runs/s   (load {load['reused']:.1f})")
    for e in (one, two):
        phase = f"engine_{e['workers']}"
        print(f"  campaign, {e['workers']} worker(s):           {e['wall_s']:7.1f} s  "
              f"{e['runs_per_s']:6.2f} runs/s overall, {e['steady_runs_per_s']:6.2f} steady"
              f"   (load {load[phase]:.1f})")
    print(f"  per-run overhead of the engine (1 worker, steady): "
          f"{fig['overhead_1_worker_pct']:+.1f} % against the plain loop, "
          f"{fig['overhead_vs_reused_pct']:+.1f} % against the reused loop")
    print(f"  speedup 2 workers / 1 (steady): {fig['speedup_2_vs_1']:.2f} (goal >= 1.6)")
    n = mem["runs"]
    print(f"  worker RSS after 100 runs: {mem['rss_100_mb']:.1f} MiB, after {n}: "
          f"{mem[f'rss_{n}_mb']:.1f} MiB ({n} runs of 0.5 s in {mem['wall_s']:.0f} s)")
    print("\n".join(paired_lines(pair, pair_engine)))
    fig["paired"], fig["paired_engine"] = pair, pair_engine
    if args.json:
        args.json.write_text(json.dumps(fig, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
