"""Monte-Carlo campaigns (issue 11): spec checks, sampling, the reusing worker, the parquet
store, Dask engines (serial, LocalCluster, a real scheduler with two workers), resume after a
killed client, a killed worker, and the report."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from fmu_helpers import needs_front
from tree import ROOT

from quadtrack.orchestration.analysis.metrics import figures
from quadtrack.orchestration.campaigns import requirements, store
from quadtrack.orchestration.campaigns.engine import run_campaign, tasks
from quadtrack.orchestration.campaigns.report import wilson, write_campaign_report
from quadtrack.orchestration.campaigns.sampling import samples, unit_design
from quadtrack.orchestration.campaigns.spec import SpecError, load_spec
from quadtrack.orchestration.campaigns.store import CampaignFolderError
from quadtrack.orchestration.campaigns.worker import (
    HEARTBEAT_FAILED,
    METRICS,
    ClosingHeartbeat,
    drop_all,
    run_task,
)
from quadtrack.orchestration.cosim import System, simulate

BIN = Path(sys.executable).parent
SHIM = ROOT / "fmus" / "shim"

PARAMS = """
[parameters."PaperDisturbance.scale"]
uniform = [0.0, 2.0]
[parameters."TargetTrajectory.x_rate"]
normal = { mean = 1.0, std = 0.2 }
min = 0.5
max = 1.5
[tied.mass]
parameters = ["QuadrotorPlant.m", "QuadrotorPlant.Ixx", "QuadrotorPlant.Iyy", "QuadrotorPlant.Izz"]
relative = 0.3
"""
# checked on every run of these tests: the engines must agree on them bit for bit too
REQUIREMENTS = """
[[requirement]]
name = "keeps_distance"
stl = "always (rho >= rho_min)"
[[requirement]]
name = "levels"
stl = "eventually[0,0.3] (att_error <= 0.5)"
"""


def write_spec(path: Path, fmu_dir: Path, samples=4, stop=0.5, params=PARAMS,
               systems=("pcstsm", "smc2"), method="sobol", requirements=REQUIREMENTS) -> Path:
    text = [f'name = "t"\nstop_time = {stop}\nstep = 0.001\noutput_interval = 0.01\n'
            f'[sampling]\nsamples = {samples}\nseed = 11\nmethod = "{method}"\n']
    for s in systems:
        text.append(f'[[system]]\ncontroller = "{s}"\nfmu_dir = "{fmu_dir}"\n')
    path.write_text("".join(text) + params + requirements)
    return path


def columns(directory) -> dict:
    t = store.read_runs(directory)
    return {n: t[n].to_pylist() for n in t.column_names if n != "wall_s"}


def assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for n in a:
        if n in ("system", "status", "error"):
            assert a[n] == b[n], n
        else:  # bit for bit, NaN where both are NaN
            assert np.array_equal(np.array(a[n], float), np.array(b[n], float), equal_nan=True), n


@pytest.fixture(scope="module")
def serial(fmu_dir, tmp_path_factory):
    """The 8 runs of the small spec, serially in this process: the reference."""
    d = tmp_path_factory.mktemp("serial")
    spec = load_spec(write_spec(d / "spec.toml", fmu_dir))
    out = run_campaign(spec, d / "out", workers=0)
    drop_all()
    assert (out.ok, out.failed, out.total) == (8, 0, 8)
    return spec, d / "out"


# -- spec -------------------------------------------------------------------------------------


@pytest.mark.parametrize("params, message", [
    ('[parameters."QuadrotorPlant.mass"]\nuniform = [0.1, 1.0]\n',
     "bad parameter name: QuadrotorPlant of system pcstsm has no parameter 'mass'"),
    ('[parameters."Nobody.m"]\nuniform = [0.1, 1.0]\n', "has no component 'Nobody'"),
    ('[parameters."QuadrotorPlant.m"]\nuniform = [-0.5, 1.0]\n',
     "bad range: QuadrotorPlant.m would take values in [-0.5, 1], outside its valid "
     "range [0, inf]"),
    ('[parameters."QuadrotorPlant.m"]\nuniform = [1.0, 0.5]\n', "low 1.0 must be below high 0.5"),
    ('[parameters."QuadrotorPlant.phi0"]\nuniform = [0.0, 2.0]\n', "outside its valid range"),
    ('[tied.m]\nparameters = ["QuadrotorPlant.m"]\nrelative = 1.2\n', "must be below 1"),
    ('[parameters."QuadrotorPlant.d2_mode"]\nuniform = [0, 1]\n', "only Real parameters"),
])
def test_bad_spec_is_refused_before_anything_runs(fmu_dir, tmp_path, params, message):
    path = write_spec(tmp_path / "bad.toml", fmu_dir, params=params)
    with pytest.raises(SpecError) as exc:
        load_spec(path)
    assert message in str(exc.value)


@pytest.mark.slow
def test_unknown_system_and_cli_error_without_output(fmu_dir, tmp_path):
    path = write_spec(tmp_path / "bad.toml", fmu_dir, systems=("pid",))
    with pytest.raises(SpecError, match="unknown system: controller 'pid'"):
        load_spec(path)
    proc = subprocess.run([BIN / "quadtrack", "campaign", str(path), "--out",
                           str(tmp_path / "out"), "--workers", "0"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2
    assert "error:" in proc.stderr and "unknown system" in proc.stderr
    assert not (tmp_path / "out").exists()  # nothing ran, nothing written


def test_samples_depend_on_seed_and_index_only(fmu_dir, tmp_path):
    for method in ("sobol", "random"):
        a = unit_design(method, 3, 8, seed=5)
        b = unit_design(method, 3, 32, seed=5)
        assert np.array_equal(a, b[:8])
        assert not np.array_equal(a, unit_design(method, 3, 8, seed=6))
        assert (a > 0).all() and (a < 1).all()
    lhs = unit_design("lhs", 2, 10, seed=1)  # one point per tenth of each axis
    assert sorted((lhs[:, 0] * 10).astype(int)) == list(range(10))
    spec = load_spec(write_spec(tmp_path / "s.toml", fmu_dir, samples=64))
    vals = samples(spec)
    m = np.array([v["QuadrotorPlant.m"] for v in vals])
    assert 0.5 * 0.7 <= m.min() and m.max() <= 0.5 * 1.3 and m.max() - m.min() > 0.25
    for v in vals:  # the tie: one scale on all four
        s = v["QuadrotorPlant.m"] / 0.5
        assert v["QuadrotorPlant.Ixx"] == pytest.approx(0.004 * s, rel=1e-12)
        assert v["QuadrotorPlant.Izz"] == pytest.approx(0.008 * s, rel=1e-12)
    x = np.array([v["TargetTrajectory.x_rate"] for v in vals])
    assert 0.5 <= x.min() and x.max() <= 1.5 and abs(np.median(x) - 1.0) < 0.05


# -- worker -----------------------------------------------------------------------------------


@needs_front
def test_reused_worker_equals_fresh_run_and_survives_a_bad_sample(serial, fmu_dir):
    spec, _ = serial
    good = tasks(spec)[2]
    bad = type(good)(**{**vars(good), "values": (("QuadrotorPlant.m", -1.0),)})
    drop_all()
    first = run_task(good)
    failed = run_task(bad)
    again = run_task(good)  # after a failure the Cosimulation was rebuilt
    drop_all()
    assert failed["status"] == "failed"
    assert "parameter m=-1.0 must be > 0" in failed["error"]
    assert all(math.isnan(failed[m]) for m in METRICS)
    system = System.load(good.system.ssd, fmu_dir=fmu_dir, start_values=dict(good.values))
    fresh = figures(simulate(system, spec.stop_time, spec.step, spec.output_interval),
                    spec.rho_d, spec.band)
    for m in METRICS:
        assert np.array_equal(first[m], fresh[m], equal_nan=True), m
        assert np.array_equal(again[m], fresh[m], equal_nan=True), m
    for r in spec.requirements:  # robustness: finite for a run, NaN for a failed one
        assert first[r.column] == again[r.column] and math.isfinite(first[r.column])
        assert math.isnan(failed[r.column])
    # 0.5 s cannot hold the band for the 1 s settling needs; ψ starts 0.5 rad off
    assert math.isnan(first["settle_time_s"]) and first["max_attitude_error_rad"] > 0.4


# -- store and report ---------------------------------------------------------------------------


@pytest.mark.slow
def test_store_deduplicates_and_report_counts(tmp_path, monkeypatch):
    schema = store.runs_schema(["P.a"])
    runs = store.PartStore(tmp_path / store.RUNS, schema)
    nan = float("nan")

    def row(i, system, ts, status="ok"):
        return {"sample": i, "system": system, "status": status,
                "error": None if status == "ok" else "MasterError: diverged", "P.a": 0.1 * i,
                "settle_time_s": ts, "overshoot_m": 0.01 * i, "rms_error_m": 0.001,
                "max_error_m": 0.01, "max_attitude_error_rad": 0.1, "wall_s": 0.5}

    assert runs.append([row(0, "A", 1.0), row(0, "B", 3.0), row(1, "A", 1.5)]) == 3
    assert runs.append([row(0, "A", 9.9), row(1, "B", nan), row(2, "A", nan, "failed")]) == 2
    assert store.PartStore(tmp_path / store.RUNS, schema).append([row(1, "B", 7.0)]) == 0
    runs.append([row(2, "B", 1.2), row(3, "A", 2.5), row(3, "B", 1.9)])
    runs.compact()
    assert len(list((tmp_path / store.RUNS).glob("part-*"))) == 1
    monkeypatch.setattr(store, "MERGE_ROWS", 2)  # merged after every 2 rows appended
    other = store.PartStore(tmp_path / "other", schema)
    for i in range(5):
        other.append([row(i, "A", 1.0)])
    assert len(list((tmp_path / "other").glob("part-*"))) == 2
    assert store.read_dataset(tmp_path / "other")["sample"].to_pylist() == list(range(5))
    t = store.read_runs(tmp_path)
    keys = list(zip(t["sample"].to_pylist(), t["system"].to_pylist(), strict=True))
    assert keys == sorted(keys) and len(keys) == 8
    assert t["settle_time_s"].to_pylist()[0] == 1.0  # the first write of (0, A) kept
    text = write_campaign_report(tmp_path).read_text()
    # A: settles < 2 s in samples 0, 1 (2 of 4); B: in 2, 3 (2 of 4)
    lo, hi = wilson(2, 4)
    assert f"| A | 4 | 3 (75.0%) | 3 | 50.0% [{lo:.1%}, {hi:.1%}] |" in text
    assert "| B | 4 | 4 (100.0%) | 3 | 50.0%" in text
    assert "both settle / only A / only B / neither | 2 / 1 / 1 / 0" in text
    assert "failed: MasterError: diverged" in text
    assert "No ρ(t) stored" in text
    assert (tmp_path / "figures" / "settle_time.png").stat().st_size > 1000


# -- engines ----------------------------------------------------------------------------------


@pytest.mark.slow
def test_local_cluster_two_workers_equals_serial_bit_for_bit(serial, tmp_path):
    spec, ref = serial
    pages = []  # the Dask dashboard (bokeh is installed): its link, and that it answers

    def dashboard(link):
        with urllib.request.urlopen(link, timeout=30) as page:
            pages.append((link, page.status))

    out = run_campaign(spec, tmp_path / "out", workers=2, save_traces=True,
                       on_dashboard=dashboard)
    assert (out.ok, out.failed) == (8, 0)
    assert len(pages) == 1 and pages[0][0].startswith("http://") and pages[0][1] == 200
    assert_same(columns(ref), columns(tmp_path / "out"))
    a = columns(ref)
    assert a["sample"] == [0, 0, 1, 1, 2, 2, 3, 3] and a["system"] == ["pcstsm", "smc2"] * 4
    vals = samples(spec)
    assert a["QuadrotorPlant.m"][::2] == [v["QuadrotorPlant.m"] for v in vals]
    tr = store.read_trace(tmp_path / "out", "smc2", 3)
    assert tr["time"][-1] == pytest.approx(0.5) and len(tr["time"]) == 51
    rho = np.sqrt(sum((tr[q] - tr[f"target_{q}"]) ** 2 for q in "xyz"))
    # the requirement of the spec, by hand on the stored record: min(ρ) − ρmin
    rho_min = requirements.constants(spec.rho_d, spec.band)["rho_min"]
    assert a["req.keeps_distance"][7] == float(np.min(rho - rho_min))
    stored = store.read_rho(tmp_path / "out")
    assert stored["rho_m"].to_pylist()[7] == rho[::5].tolist()
    again = run_campaign(spec, tmp_path / "out", workers=0)  # all stored: nothing runs
    assert (again.skipped, again.ok) == (8, 0)


def test_other_spec_in_the_same_folder_is_refused(serial, fmu_dir, tmp_path):
    _, ref = serial
    # another stop time: another spec (more samples of the same one would grow the folder)
    other = load_spec(write_spec(tmp_path / "o.toml", fmu_dir, samples=5, stop=0.6))
    with pytest.raises(CampaignFolderError, match="of another spec"):  # a UsageError: exit 2
        run_campaign(other, ref, workers=0)


def _own_tmpdir(tmp_path, monkeypatch) -> None:
    """A process killed with SIGKILL cannot remove its extracted FMUs: let them land in this
    test's folder, not in the machine's temp dir."""
    (tmp_path / "tmp").mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))


@pytest.mark.slow
def test_resume_after_the_client_is_killed(fmu_dir, tmp_path, monkeypatch):
    _own_tmpdir(tmp_path, monkeypatch)
    spec_path = write_spec(tmp_path / "spec.toml", fmu_dir, samples=12, stop=1.0)
    out = tmp_path / "out"
    cmd = [str(BIN / "quadtrack"), "campaign", str(spec_path), "--out", str(out),
           "--workers", "0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list((out / store.RUNS).glob("part-*"))) < 3:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    before = store.read_runs(out).num_rows
    assert 3 <= before < 24, "the client was to be killed mid-campaign"
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert f"{before} already stored; total 24" in proc.stdout
    assert "\r" not in proc.stderr + proc.stdout and "run/s" not in proc.stderr  # no bar
    spec = load_spec(spec_path)
    run_campaign(spec, tmp_path / "ref", workers=0)
    drop_all()
    got = columns(out)
    assert list(zip(got["sample"], got["system"], strict=True)) == \
        [(i, s) for i in range(12) for s in ("pcstsm", "smc2")]
    assert_same(columns(tmp_path / "ref"), got)


@pytest.mark.slow
def test_worker_killed_mid_campaign_loses_nothing(fmu_dir, tmp_path, monkeypatch):
    from distributed import Client, LocalCluster

    _own_tmpdir(tmp_path, monkeypatch)  # the workers inherit it

    spec = load_spec(write_spec(tmp_path / "spec.toml", fmu_dir, samples=8, stop=1.0))
    killed = []
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster, Client(cluster) as client:
        pids = sorted(client.run(os.getpid).values())
        assert len(pids) == 2

        def kill_one(rows):
            if not killed:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])

        out = run_campaign(spec, tmp_path / "out", client=client, on_rows=kill_one)
        after = sorted(client.run(os.getpid).values())
    assert killed and pids[0] not in after  # really killed (the nanny started a new one)
    assert (out.ok, out.failed) == (16, 0)
    run_campaign(spec, tmp_path / "ref", workers=0)
    drop_all()
    assert_same(columns(tmp_path / "ref"), columns(tmp_path / "out"))


def _exit_status(proc: subprocess.Popen, what: str) -> None:
    if proc.returncode == 134 and not SHIM.exists():
        pytest.xfail(f"{what} aborted at exit (134): the known pythonfmu exit defect that "
                     "fmus/shim fixes")
    assert proc.returncode == 0, f"{what} exited with {proc.returncode}"


@pytest.mark.slow
def test_real_scheduler_and_two_workers_through_the_cli(serial, tmp_path):
    spec, ref = serial
    sched_file = tmp_path / "scheduler.json"
    procs = []
    dask = str(BIN / "dask")
    try:
        procs.append(subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0",
                                       "--no-dashboard", "--scheduler-file", str(sched_file)],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for _ in range(2):
            procs.append(subprocess.Popen([dask, "worker", address, "--nthreads", "1",
                                           "--no-nanny", "--no-dashboard", "--host",
                                           "127.0.0.1"], stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        run = subprocess.run([str(BIN / "quadtrack"), "campaign", spec.path, "--out",
                              str(tmp_path / "out"), "--scheduler", address],
                             capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, run.stderr
        assert "8 runs" in run.stdout and "(8 ok, 0 failed)" in run.stdout
        assert_same(columns(ref), columns(tmp_path / "out"))
        with Client(address, timeout="30s") as c:
            c.shutdown()  # the scheduler and both workers close themselves
        for p in procs:
            p.wait(timeout=60)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait(timeout=30)
    _exit_status(procs[0], "dask scheduler")
    for p in procs[1:]:
        _exit_status(p, "dask worker")


def test_a_closing_worker_drops_only_its_heartbeat_failure():
    """The heartbeat traceback a Dask worker logs when the cluster closes it mid-heartbeat is
    dropped while it closes, and kept while it runs; other records pass."""
    import logging
    from types import SimpleNamespace

    from distributed.core import Status

    def record(msg):
        return logging.LogRecord("distributed.worker", logging.ERROR, __file__, 1, msg, (), None)

    worker = SimpleNamespace(status=Status.running)
    f = ClosingHeartbeat(worker)
    assert f.filter(record(HEARTBEAT_FAILED + "."))  # the scheduler went away: said
    for status in (Status.closing, Status.closing_gracefully, Status.closed):
        worker.status = status
        assert not f.filter(record(HEARTBEAT_FAILED + "."))
        assert f.filter(record("Compute Failed"))


# -- growing a folder (issue 30) -------------------------------------------------------------


def _grow_spec(tmp_path, fmu_dir, samples: int, method: str = "saltelli", stop: float = 0.3):
    """The small spec at ``samples``, its file rewritten (the same study: the same file)."""
    return load_spec(write_spec(tmp_path / "grow.toml", fmu_dir, samples=samples, stop=stop,
                                method=method))


def _report_lines(directory) -> list[str]:
    """report.md without its line on N (a grown folder's names the counts it grew from)."""
    return [line for line in (Path(directory) / "report.md").read_text().splitlines()
            if not line.startswith("Samples: N = ")]


@pytest.mark.slow
def test_grow_8_16_32_equals_a_fresh_32(fmu_dir, tmp_path):
    """8 -> 16 (on two workers) -> 32 base points of Saltelli's design: the rows, ρ(t), the
    Sobol' indices and the report of a fresh campaign of 32, bit for bit; each step runs only
    the base points it lacks."""
    from pyarrow import parquet

    rows = 5 * 2  # (D + 2) parameter sets of a base point, D = 3 factors; 2 systems
    grown, fresh = tmp_path / "grown", tmp_path / "fresh"
    for n, workers, skipped in ((8, 0, 0), (16, 2, 8 * rows), (32, 0, 16 * rows)):
        out = run_campaign(_grow_spec(tmp_path, fmu_dir, n), grown, workers=workers)
        assert (out.skipped, out.ok + out.failed, out.total) == (skipped, n * rows - skipped,
                                                                 n * rows)
    run_campaign(_grow_spec(tmp_path, fmu_dir, 32), fresh, workers=0)
    drop_all()
    assert_same(columns(fresh), columns(grown))
    assert store.read_rho(fresh).equals(store.read_rho(grown))
    reports = [write_campaign_report(d).read_text() for d in (grown, fresh)]
    assert parquet.read_table(grown / "sensitivity.parquet").equals(
        parquet.read_table(fresh / "sensitivity.parquet"))
    assert _report_lines(grown) == _report_lines(fresh)
    assert "base points of Saltelli's design (160 parameter sets), seed 11; this folder grew " \
           "8 → 16 → 32" in reports[0]
    assert "Samples: N = 32 base points of Saltelli's design (160 parameter sets), seed 11.\n" \
        in reports[1]
    assert store.read_meta(grown)["grown_from"] == [8, 16]


def test_growth_is_refused_in_one_line_for_a_shrink_a_latin_hypercube_and_a_held_folder(
        fmu_dir, tmp_path, capsys):
    """Through the CLI: exit 2, one line, the folder untouched; and a growth into a folder
    another campaign holds is refused by the lock, before any run."""
    from quadtrack.orchestration import cli
    from quadtrack.orchestration.campaigns.engine import _check_meta

    def state(folder):
        return {p.name: p.stat().st_mtime_ns for p in folder.iterdir()}

    for method, held, asked, message in (
            ("lhs", 2, 4, "a lhs design cannot grow to 4 (a Latin hypercube stratifies"),
            ("sobol", 4, 2, "a folder only grows, never shrinks to 2: give --samples 4")):
        out = tmp_path / method
        out.mkdir()
        spec = _grow_spec(tmp_path, fmu_dir, held, method)
        _check_meta(spec, out)  # the folder of a campaign of ``held`` samples (no run needed)
        before = state(out)
        code = cli.main(["campaign", spec.path, "--samples", str(asked), "--out", str(out),
                         "--workers", "0"])
        err = capsys.readouterr().err
        assert code == 2 and message in err and err.count("\n") == 1, err
        assert state(out) == before
    bigger = _grow_spec(tmp_path, fmu_dir, 8, "sobol")
    before = state(tmp_path / "sobol")
    assert cli.main(["campaign", bigger.path, "--out", str(tmp_path / "sobol"),
                     "--dry-run"]) == 0  # what a growth would run: 4 samples x 2 systems
    assert f"  grows {tmp_path / 'sobol'} from 4 to 8 samples: the 8 runs beyond its 8\n" \
        in capsys.readouterr().out
    assert state(tmp_path / "sobol") == before
    with store.locked(tmp_path / "sobol"), \
            pytest.raises(CampaignFolderError, match="is in use by another campaign"):
        run_campaign(bigger, tmp_path / "sobol", workers=0)
    assert store.read_meta(tmp_path / "sobol")["samples"] == 4  # nothing written


@pytest.mark.slow
def test_a_signal_during_growth_keeps_what_is_stored_and_the_same_command_resumes(
        fmu_dir, tmp_path, monkeypatch):
    _own_tmpdir(tmp_path, monkeypatch)
    out = tmp_path / "out"
    run_campaign(_grow_spec(tmp_path, fmu_dir, 4, "sobol", stop=1.0), out, workers=0)
    spec_path = write_spec(tmp_path / "grow.toml", fmu_dir, samples=4, stop=1.0)
    cmd = [str(BIN / "quadtrack"), "campaign", str(spec_path), "--samples", "16", "--out",
           str(out), "--workers", "0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    # the 4 samples' merged part, then 2 parts of the growth
    while time.monotonic() < deadline and len(list((out / store.RUNS).glob("part-*"))) < 3:
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "the same command resumes" in err, err
    before = store.read_runs(out).num_rows
    assert 8 < before < 32, "the growth was to be stopped midway"
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert f"{before} already stored; total 32" in proc.stdout
    run_campaign(_grow_spec(tmp_path, fmu_dir, 16, "sobol", stop=1.0), tmp_path / "ref",
                 workers=0)
    drop_all()
    assert_same(columns(tmp_path / "ref"), columns(out))
    assert store.read_meta(out)["grown_from"] == [4]
