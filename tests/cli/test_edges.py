"""Nothing breaks at the edges (issue 19, host side): signals at any moment of any subcommand,
output targets that are not regular files, every subcommand's bad input as one ``error:`` line,
the documented limits, the campaign folder rules. The CLI runs in subprocesses (its own
TMPDIR each, so that a leaked extraction folder or temporary file is seen); every run is
checked to end by its own hand (never a signal) and without a traceback.
docs/fmus.md, "Bad input: what the user sees", has a row per case."""

from __future__ import annotations

import os
import random
import signal
import socket
import stat
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from tree import ROOT

from quadtrack.orchestration.cosim import Results

ROOTED = os.geteuid() == 0
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def quadtrack(*args) -> list[str]:
    return [sys.executable, "-m", "quadtrack.orchestration.cli", *map(str, args)]


def own_tmp(tmp_path: Path) -> tuple[dict, Path]:
    tmp = tmp_path / "tmp"
    tmp.mkdir(exist_ok=True)
    return dict(os.environ, TMPDIR=str(tmp), MPLBACKEND="Agg"), tmp


def run(tmp_path, *args, timeout=600, **kwargs) -> subprocess.CompletedProcess:
    """``quadtrack ARGS`` in a subprocess with its own TMPDIR, which must be empty after it."""
    env, tmp = own_tmp(tmp_path)
    p = subprocess.run(quadtrack(*args), cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=timeout, **kwargs)
    own_end(p.returncode, p.stderr)
    assert sorted(tmp.iterdir()) == [], sorted(tmp.iterdir())
    return p


def own_end(status, stderr: str) -> None:
    assert status >= 0, f"killed by signal {-status}:\n{stderr}"
    assert "Traceback" not in stderr, stderr


def caught(pid: int) -> bool:
    """True once the process catches SIGTERM and SIGHUP (quadtrack's handlers are on)."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    mask = int(text.split("SigCgt:")[1].split()[0], 16)
    return all(mask >> (s - 1) & 1 for s in (signal.SIGTERM, signal.SIGHUP))


def wait_caught(proc, timeout=60) -> float:
    t0 = time.perf_counter()
    while not caught(proc.pid):
        assert proc.poll() is None, proc.communicate()
        assert time.perf_counter() - t0 < timeout
        time.sleep(0.002)
    return time.perf_counter()


# -- signals at any moment -------------------------------------------------------------------
def _simulate_with_signals(tmp_path, delay: float, signums, gap: float, stop=2.0):
    """``quadtrack simulate`` receiving ``signums`` from ``delay`` s after its handlers are on,
    ``gap`` s apart; (status, stderr, files of the output folder, leftovers in TMPDIR,
    whether it had ended before the first signal)."""
    env, tmp = own_tmp(tmp_path)
    out = tmp_path / "o" / "r.csv"
    out.parent.mkdir(exist_ok=True)
    for f in out.parent.iterdir():
        f.unlink()
    proc = subprocess.Popen(quadtrack("simulate", "pcstsm", "--stop-time", stop,
                                      "--output-file", out), cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t_on = wait_caught(proc)
    while time.perf_counter() - t_on < delay and proc.poll() is None:
        time.sleep(0.001)
    late = True
    if signums and proc.poll() is None:
        # stopped, it cannot end between "is it alive" and the first signal: that signal
        # arrives while it lives (delivered when it goes on)
        proc.send_signal(signal.SIGSTOP)
        while (state := _state(proc.pid)) not in ("T", "Z", None):
            time.sleep(0.0005)
        late = state != "T"
        if not late:
            proc.send_signal(signums[0])
        proc.send_signal(signal.SIGCONT)
        for s in signums[1:]:
            time.sleep(gap)
            if proc.poll() is None:
                proc.send_signal(s)
    _, stderr = proc.communicate(timeout=300)
    return proc.returncode, stderr, out, sorted(tmp.iterdir()), late


def _state(pid: int) -> str | None:
    """The process's state letter (R, S, T: stopped, Z: ended), None once it is reaped."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except OSError:
        return None


@pytest.mark.slow
def test_signals_at_any_moment_of_a_simulate_run(tmp_path, systems):
    """From the moment its handlers are on (the first thing `quadtrack` does) to its end, any
    number of SIGINT/SIGTERM/SIGHUP at any moment: the process ends by its own hand with 128 +
    a signal it received, prints no traceback, leaves no temporary file or extraction
    folder, and the rows it recorded are in r.csv (the run was complete) or r.partial.csv
    (it was not), never both, never a cut file. The moments are spread over a whole run
    (imports, loading, initialization, stepping, writing, exit), measured first."""
    status, stderr, out, left, _ = _simulate_with_signals(tmp_path, 1e9, [], 0)
    assert status == 0 and left == [], stderr
    t0 = time.perf_counter()
    _simulate_with_signals(tmp_path, 1e9, [], 0)
    whole = time.perf_counter() - t0
    rng = random.Random(19)
    trials = [(rng.uniform(0, whole), [rng.choice(SIGNALS) for _ in range(rng.randint(1, 4))],
               rng.choice([0.0, 0.001, 0.02])) for _ in range(24)]
    trials += [(0.0, [signal.SIGTERM], 0.0), (0.0, [signal.SIGINT] * 3, 0.0)]
    for delay, signums, gap in trials:
        status, stderr, out, left, late = _simulate_with_signals(tmp_path, delay, signums, gap)
        case = f"delay {delay:.3f} s, {[s.name for s in signums]}, gap {gap}"
        own_end(status, stderr)
        assert left == [], (case, left)
        files = sorted(p.name for p in out.parent.iterdir())
        if late:  # it had ended before the first signal: a whole run
            assert status == 0 and files == ["r.csv"], (case, stderr)
            continue
        assert status in {128 + s for s in signums}, (case, status, stderr)
        assert files in ([], ["r.csv"], ["r.partial.csv"]), (case, files)
        if files == ["r.csv"]:
            r = Results.read_csv(out)
            assert len(r) == 2001 and r.time[-1] == 2.0, case
        if files == ["r.partial.csv"]:
            r = Results.read_csv(out.with_name("r.partial.csv"))
            assert r.meta["partial"] and 0 <= r.time[-1] < 2.0, case
            assert np.all(np.isfinite(r.data)) and np.all(np.diff(r.time) > 0), case
            assert f"interrupted at t = {r.time[-1]:.9g} s" in stderr, (case, stderr)


@pytest.mark.parametrize("signum", SIGNALS)
def test_a_signal_outside_the_run_ends_with_its_status(tmp_path, signum):
    """A subcommand without FMUs (`systems`) and one loading the FMU stack (`variables`):
    a signal as soon as the handlers are on ends it with 128 + the signal, not by it."""
    for command in ("systems", "variables"):
        env, tmp = own_tmp(tmp_path)
        proc = subprocess.Popen(quadtrack(command), cwd=tmp_path, env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_caught(proc)
        proc.send_signal(signum)
        _, stderr = proc.communicate(timeout=120)
        own_end(proc.returncode, stderr)
        assert proc.returncode in (128 + signum, 0), (command, proc.returncode, stderr)
        assert sorted(tmp.iterdir()) == []


def _pool_with_signals(tmp_path, args, ready, signums, group: bool, hold: bool = False):
    """``quadtrack ARGS`` in its own session; ``signums`` once ``ready()`` (polled), to its
    process group (a terminal's Ctrl-C) or to it alone (kill); (status, stderr, its
    descendants still alive after it ended, its descendants when signalled). ``hold``: the
    first descendant that starts a run (:func:`_running_an_fmu`) is stopped (SIGSTOP) before
    ``ready()`` is polled, and continued only once the signals are sent, so its runs are
    still to do when they land, however late this process sees ``ready()`` (a loaded machine
    once let every run finish first)."""
    env, tmp = own_tmp(tmp_path)
    proc = subprocess.Popen(quadtrack(*args), cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    t0 = time.time()
    held = None
    while (hold and held is None) or not ready():
        assert proc.poll() is None, proc.communicate()
        assert time.time() - t0 < 300
        if hold and held is None:
            held = _running_an_fmu(proc.pid, tmp)
        time.sleep(0.05)
    kids = _descendants(proc.pid)
    for s in signums:
        if group:
            os.killpg(proc.pid, s)
        else:
            proc.send_signal(s)
        time.sleep(0.05)
    if held is not None:
        os.kill(held, signal.SIGCONT)
    try:
        _, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    time.sleep(1.0)
    alive = [k for k in kids if _alive(k)]
    for k in alive:  # never left behind, even when the test fails
        os.kill(k, signal.SIGKILL)
    assert sorted(tmp.iterdir()) == [], sorted(tmp.iterdir())
    return proc.returncode, stderr, alive, kids


def _descendants(pid: int) -> list[int]:
    table = {}
    for line in subprocess.run(["ps", "-eo", "pid=,ppid="], capture_output=True,
                               text=True).stdout.splitlines():
        a, b = map(int, line.split())
        table.setdefault(b, []).append(a)
    out, todo = [], [pid]
    while todo:
        for k in table.get(todo.pop(), []):
            out.append(k)
            todo.append(k)
    return out


def _running_an_fmu(pid: int, tmp: Path) -> int | None:
    """A descendant of ``pid`` that has mapped a binary from ``tmp`` (an FMU it extracted
    there for its first run), stopped with SIGSTOP; None while there is none. A worker is
    only found once it took a task, so the cluster has started and its other workers go on."""
    for k in _descendants(pid):
        try:
            maps = Path(f"/proc/{k}/maps").read_text()
        except OSError:  # ended meanwhile
            continue
        if str(tmp) in maps:
            os.kill(k, signal.SIGSTOP)
            return k
    return None


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.parametrize("group", [True, False], ids=["ctrl-c to the group", "kill the parent"])
def test_reproduce_stops_with_its_workers(tmp_path, group):
    """`quadtrack reproduce` in a process pool: SIGINT to the whole group, or SIGTERM to the
    parent only (which passes it on), while the workers run: the parent ends by its own hand
    (130 / 143), the workers end too (none left), and nothing is left in TMPDIR (each worker
    removed its extraction folders)."""
    signum = signal.SIGINT if group else signal.SIGTERM
    _, tmp = own_tmp(tmp_path)

    def running():  # the workers have extracted their FMUs: their runs are going
        return len(list(tmp.glob("quadtrack_fmu_*"))) >= 10

    status, stderr, alive, kids = _pool_with_signals(
        tmp_path, ["reproduce", "--stop-time", 20, "--no-linearize", "--no-sensed", "--workers",
                   2, "--limit", "workers=2", "--out", tmp_path / "rep"], running, [signum] * 2,
        group)
    own_end(status, stderr)
    assert status == 128 + signum, stderr
    assert len(kids) >= 2 and alive == []
    assert "interrupted" in stderr


CAMPAIGN = textwrap.dedent('''
    name = "edges"
    stop_time = 2.0
    step = 0.001
    output_interval = 0.01
    [[system]]
    controller = "pcstsm"
    fmu_dir = "{fmu_dir}"
    [sampling]
    samples = {samples}
    [parameters."QuadrotorPlant.m"]
    uniform = [0.45, 0.55]
''')


def _spec(tmp_path, fmu_dir, samples=6, name="spec.toml") -> Path:
    text = CAMPAIGN.format(fmu_dir=fmu_dir, samples=samples)
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.slow
@pytest.mark.parametrize("workers", [0, 2], ids=["serial", "local cluster"])
def test_a_campaign_stopped_by_a_signal_resumes_without_a_failed_run(tmp_path, fmu_dir,
                                                                    workers):
    """SIGTERM to the campaign while its runs go on: exit 143 by its own hand, no worker left,
    nothing in TMPDIR (dask's scratch folder included); no run is stored as failed (a stop
    is not a failure), and the same command then finishes every run, each once."""
    from quadtrack.orchestration.campaigns import store

    spec = _spec(tmp_path, fmu_dir, samples=40)
    out = tmp_path / "out"
    # the FMU path: the batched runner does these 40 runs before a signal could land
    args = ["campaign", spec, "--out", out, "--workers", workers, "--limit", "workers=2",
            "--engine", "fmu"]

    def storing():  # the first runs are stored: the campaign is under way
        return any((out / "runs.parquet").glob("part-*.parquet"))

    # a worker stopped while the others store: the signal lands with runs left to do
    status, stderr, alive, _ = _pool_with_signals(tmp_path, args, storing, [signal.SIGTERM],
                                                  False, hold=workers > 0)
    own_end(status, stderr)
    assert status == 143 and alive == [], stderr
    assert "the same command resumes" in stderr
    stored = store.read_runs(out)
    assert set(stored["status"].to_pylist()) <= {"ok"}
    assert stored is not None and 0 < len(stored) < 40
    p = run(tmp_path, *args)
    assert p.returncode == 0, p.stderr
    assert f"{len(stored)} already stored" in p.stdout
    runs = store.read_runs(out)
    assert runs["status"].to_pylist() == ["ok"] * 40
    assert sorted(runs["sample"].to_pylist()) == list(range(40))


# -- output targets that are not regular files ------------------------------------------------
def _char_device(tmp_path, major_minor=(1, 3), name="null") -> Path:
    """/dev/null (or /dev/full) itself for a user who cannot replace it; a private node of
    the same device for root, so that a regression could never replace the system's own."""
    if not ROOTED:
        return Path("/dev/null" if major_minor == (1, 3) else "/dev/full")
    node = tmp_path / name
    os.mknod(node, 0o666 | stat.S_IFCHR, os.makedev(*major_minor))
    return node


def test_a_character_device_is_a_sink_written_in_place(tmp_path):
    dev = _char_device(tmp_path)
    before = os.stat(dev)
    p = run(tmp_path, "simulate", "pcstsm", "--stop-time", 0.2, "--output-file", dev)
    assert p.returncode == 0 and f"wrote {dev} (201 rows" in p.stdout, p.stderr
    after = os.stat(dev)
    assert stat.S_ISCHR(after.st_mode) and after.st_rdev == before.st_rdev
    assert after.st_ino == before.st_ino  # the same node, not a file renamed over it
    assert sorted(p.name for p in dev.parent.iterdir() if "r." in p.name) == []


def test_partial_results_into_a_sink_stay_in_it(tmp_path):
    """A run stopped early with --output-file a device: its partial rows go to the device
    (there is no file beside it: /dev/null.partial.csv would be a new file in /dev)."""
    dev = _char_device(tmp_path)
    p = run(tmp_path, "simulate", "pcstsm", "--stop-time", 5, "--start-values",
            "PaperDisturbance.scale", 400, "--max-retries", 1, "--output-file", dev)
    assert p.returncode == 1 and "partial results up to t = " in p.stderr, p.stderr
    assert f": {dev}\n" in p.stderr or p.stderr.rstrip().endswith(str(dev)), p.stderr
    assert not Path(f"{dev}.partial.csv").exists()
    assert stat.S_ISCHR(os.stat(dev).st_mode)


@pytest.mark.skipif(not ROOTED, reason="a private /dev/full node needs mknod (root)")
def test_a_device_that_refuses_the_write_keeps_the_results_elsewhere(tmp_path):
    dev = _char_device(tmp_path, (1, 7), "full")
    env, tmp = own_tmp(tmp_path)
    p = subprocess.run(quadtrack("simulate", "pcstsm", "--stop-time", 0.2, "--output-file",
                                 dev), cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=600)
    own_end(p.returncode, p.stderr)
    assert p.returncode == 1
    assert f"cannot write {dev}: No space left on device" in p.stderr
    rescue = Path(p.stderr.split("the results are saved in ")[1].split()[0])
    assert rescue.parent == tmp and len(Results.read_csv(rescue)) == 201
    assert stat.S_ISCHR(os.stat(dev).st_mode)


def test_a_fifo_is_written_through_to_its_reader(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()))
    reader.start()
    p = run(tmp_path, "simulate", "pcstsm", "--stop-time", 0.2, "--output-file", fifo)
    reader.join(60)
    assert p.returncode == 0, p.stderr
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    lines = got[0].splitlines()
    assert lines[0].startswith("time,") and len(lines) == 202


def test_a_fifo_without_a_reader_waits_and_a_signal_ends_the_wait(tmp_path):
    """The write waits for a reader, as `echo > fifo` does; a signal ends the wait: the
    results go to a new file in the temp dir instead, and the status is the signal's."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    env, tmp = own_tmp(tmp_path)
    proc = subprocess.Popen(quadtrack("simulate", "pcstsm", "--stop-time", 0.2,
                                      "--output-file", fifo), cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.time()
    while proc.poll() is None and not list(tmp.glob("quadtrack_fmu_*")):
        time.sleep(0.05)
        assert time.time() - t0 < 120
    time.sleep(3.0)  # the run of 0.2 s is over: it waits for a reader
    assert proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=60)
    own_end(proc.returncode, stderr)
    assert proc.returncode == 143, stderr
    assert "no reader opened the FIFO" in stderr
    rescue = Path(stderr.split("the results are saved in ")[1].split()[0])
    assert len(Results.read_csv(rescue)) == 201
    rescue.unlink()
    assert sorted(tmp.iterdir()) == []
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_a_unix_socket_is_connected_to_and_written_through(tmp_path):
    path = tmp_path / "sock"
    srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    srv.bind(str(path))
    srv.listen()
    got = []

    def serve():
        conn, _ = srv.accept()
        with conn:
            chunks = []
            while data := conn.recv(65536):
                chunks.append(data)
            got.append(b"".join(chunks).decode())

    server = threading.Thread(target=serve)
    server.start()
    p = run(tmp_path, "simulate", "pcstsm", "--stop-time", 0.2, "--output-file", path)
    server.join(60)
    srv.close()
    assert p.returncode == 0, p.stderr
    assert stat.S_ISSOCK(os.stat(path).st_mode)
    assert len(got[0].splitlines()) == 202


def test_a_socket_nobody_listens_on_keeps_the_results_elsewhere(tmp_path):
    path = tmp_path / "sock"
    srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    srv.bind(str(path))
    srv.close()  # the file stays; no one listens
    env, tmp = own_tmp(tmp_path)
    p = subprocess.run(quadtrack("simulate", "pcstsm", "--stop-time", 0.2, "--output-file",
                                 path), cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=600)
    own_end(p.returncode, p.stderr)
    assert p.returncode == 1 and f"cannot write {path}: Connection refused" in p.stderr
    assert "the results are saved in" in p.stderr
    assert stat.S_ISSOCK(os.stat(path).st_mode)


def test_a_symbolic_link_is_followed_and_stays_a_link(tmp_path):
    target = tmp_path / "real.csv"
    target.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    p = run(tmp_path, "simulate", "pcstsm", "--stop-time", 0.1, "--output-file", link)
    assert p.returncode == 0, p.stderr
    assert link.is_symlink() and len(Results.read_csv(target)) == 101


@pytest.mark.skipif(not ROOTED, reason="a private block device node needs mknod (root)")
def test_a_block_device_is_refused_before_the_run(tmp_path):
    node = tmp_path / "disk"
    os.mknod(node, 0o600 | stat.S_IFBLK, os.makedev(7, 250))  # opened by no one: refused
    p = run(tmp_path, "simulate", "pcstsm", "--stop-time", 0.1, "--output-file", node)
    assert p.returncode == 2
    assert p.stderr == f"error: --output-file {node} is a block device (a disk); results are " \
                       "not written onto one\n"


@pytest.mark.parametrize("args, message", [
    (["reproduce", "--route", "inprocess", "--stop-time", 0.05, "--out", "/sys/x"],
     "error: --out /sys/x: cannot create a file in /sys"),
    (["linearize", "--quick", "--no-fmu", "--out", "/sys/x"],
     "error: --out /sys/x: cannot create a file in /sys"),
    (["campaign", "SPEC", "--out", "/sys/x"], "error: --out /sys/x: cannot create a file in /sys"),
    (["campaign", "SPEC", "--out", "AFILE"], "is not a folder"),
    (["build", "--dest", "/sys/x"], "error: --dest /sys/x: cannot create a file in /sys"),
], ids=["reproduce", "linearize", "campaign read-only", "campaign a file", "build"])
def test_every_output_folder_is_checked_before_anything_runs(tmp_path, fmu_dir, args, message):
    spec = _spec(tmp_path, fmu_dir)
    (tmp_path / "afile").write_text("mine\n")
    args = [spec if a == "SPEC" else tmp_path / "afile" if a == "AFILE" else a for a in args]
    t0 = time.perf_counter()
    p = run(tmp_path, *args)
    assert p.returncode == 2 and p.stderr.startswith("error: ") and message in p.stderr, \
        p.stderr
    assert len(p.stderr.splitlines()) == 1 and time.perf_counter() - t0 < 60
    assert (tmp_path / "afile").read_text() == "mine\n"


# -- every subcommand: one error line ---------------------------------------------------------
def test_a_closed_stdout_ends_quietly(tmp_path):
    """`quadtrack simulate ... | true`: the reader is gone before the summary is printed; no
    BrokenPipeError traceback, exit 141 (what a shell reports for SIGPIPE); the results are
    written all the same."""
    env, tmp = own_tmp(tmp_path)
    out = tmp_path / "r.csv"
    p = subprocess.run(f"{' '.join(quadtrack('simulate', 'pcstsm', '--stop-time', 0.2))} "
                       f"--output-file {out} | true; exit ${{PIPESTATUS[0]}}", shell=True,
                       executable="/bin/bash", cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=600)
    own_end(p.returncode, p.stderr)
    assert p.returncode == 141 and p.stderr == ""
    assert len(Results.read_csv(out)) == 201 and sorted(tmp.iterdir()) == []


@pytest.mark.parametrize("args, message", [
    (["demo", "--stop-time", 1e9], "1e+12 steps, more than the limit of 1e+07 steps "
                                   "(communication steps of one run; --limit steps=N raises it)"),
    (["demo", "--step", 1e-9, "--stop-time", 1], "1e+09 steps, more than the limit"),
    (["reproduce", "--route", "inprocess", "--step", 1e-9], "steps, more than the limit"),
    (["reproduce", "--route", "inprocess", "--workers", -1], "--workers -1: expected 0"),
    (["linearize", "--no-fmu", "--step", 1e-9], "--step 1e-09: 3 s at a step of 1e-09 s: "
                                                "3e+09 steps"),
    (["linearize", "--quick", "--fmu-dir", "NOWHERE"], "--fmu-dir NOWHERE does not exist "
                                                       "(build them with `quadtrack build`, "
                                                       "or --no-fmu for the Python models)"),
    (["simulate", "pcstsm", "--limit", "stepz=1"], "unknown limit 'stepz'; the limits are "
                                                   "steps, record-mib, retries, samples, "
                                                   "workers"),
    (["simulate", "pcstsm", "--limit", "steps"], "--limit 'steps': expected NAME=VALUE"),
    (["simulate", "pcstsm", "--limit", "steps=-1"], "limit steps='-1': expected a positive"),
], ids=["demo stop time", "demo step", "reproduce step", "reproduce workers", "linearize step",
        "linearize fmu dir", "unknown limit", "limit without value", "negative limit"])
def test_every_subcommand_refuses_with_one_error_line(tmp_path, args, message):
    args = [str(tmp_path / "nowhere") if a == "NOWHERE" else a for a in args]
    message = message.replace("NOWHERE", str(tmp_path / "nowhere"))
    p = run(tmp_path, *args)
    assert p.returncode == 2, p.stderr
    assert p.stderr.startswith("error: ") and message in p.stderr, p.stderr
    assert len(p.stderr.splitlines()) == 1


def test_a_limit_is_raised_by_its_option(tmp_path, systems):
    """`--limit steps=N`: the same run refused with the default limit is allowed."""
    args = ["simulate", systems / "pcstsm.ssd", "--stop-time", 0.3, "--output-file",
            tmp_path / "r.csv"]
    p = run(tmp_path, *args, "--limit", "steps=100")
    assert p.returncode == 2 and "300 steps, more than the limit of 100 steps" in p.stderr
    p = run(tmp_path, *args, "--limit", "steps=100", "--limit", "steps=300")
    assert p.returncode == 0, p.stderr
    p = run(tmp_path, *args, "--max-retries", 20)
    assert p.returncode == 2 and "--max-retries 20: 20 halvings" in p.stderr
    p = run(tmp_path, *args, "--max-retries", 20, "--limit", "retries=20")
    assert p.returncode == 0, p.stderr


def test_workers_above_the_cores_are_capped_with_a_message(tmp_path):
    from quadtrack.orchestration.cosim import Limits

    said = []
    assert Limits({"workers": 2}).workers(1000, "--workers", said.append) == 2
    assert said == ["--workers 1000: capped at 2 worker processes (the limit `workers`, one "
                    "per core; --limit workers=N raises it)"]
    assert Limits({"workers": 2}).workers(2, "--workers", said.append) == 2 and len(said) == 1
    assert Limits().workers(None, "--workers", said.append) is None
    p = run(tmp_path, "reproduce", "--route", "inprocess", "--stop-time", 0.05, "--no-linearize",
            "--no-sensed", "--workers", 1000, "--limit", "workers=2", "--out", tmp_path / "o")
    assert p.returncode == 0, p.stderr
    assert "warning: --workers 1000: capped at 2 worker processes" in p.stderr
    assert "16 runs in" in p.stdout


# -- campaigns -----------------------------------------------------------------------------
@pytest.mark.slow
def test_campaign_folder_must_be_new_empty_or_the_same_campaign(tmp_path, fmu_dir):
    spec = _spec(tmp_path, fmu_dir, samples=2)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "report.md").write_text("my own report\n")
    p = run(tmp_path, "campaign", spec, "--out", mine, "--workers", 0)
    assert p.returncode == 2
    assert p.stderr == (f"error: --out {mine} is not a campaign folder (it holds report.md, "
                        "and no campaign.json); give a new or empty folder, or the folder of "
                        "a campaign of this spec\n")
    assert sorted(x.name for x in mine.iterdir()) == ["report.md"]
    assert (mine / "report.md").read_text() == "my own report\n"
    empty = tmp_path / "empty"
    empty.mkdir()
    assert run(tmp_path, "campaign", spec, "--out", empty, "--workers", 0).returncode == 0
    again = run(tmp_path, "campaign", spec, "--out", empty, "--workers", 0)
    assert again.returncode == 0 and "2 already stored" in again.stdout
    other = _spec(tmp_path, fmu_dir, samples=2, name="other.toml")
    other.write_text(other.read_text().replace("stop_time = 2.0", "stop_time = 1.0"))
    p = run(tmp_path, "campaign", other, "--out", empty, "--workers", 0)
    assert p.returncode == 2 and "of another spec" in p.stderr
    # more samples of the same (sobol) spec: the folder grows by the one it lacks
    more = run(tmp_path, "campaign", spec, "--samples", 3, "--out", empty, "--workers", 0)
    assert more.returncode == 0 and "1 runs in" in more.stdout
    assert "2 already stored; total 3" in more.stdout


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["cut short", "empty"])
def test_a_corrupt_part_is_named_then_set_aside_and_redone(tmp_path, fmu_dir, damage):
    from quadtrack.orchestration.campaigns import store

    spec = _spec(tmp_path, fmu_dir, samples=2)
    out = tmp_path / "out"
    assert run(tmp_path, "campaign", spec, "--out", out, "--workers", 0).returncode == 0
    good = store.read_runs(out)
    part = sorted((out / store.RUNS).glob("part-*.parquet"))[0]
    part.write_bytes(part.read_bytes()[:40] if damage == "cut short" else b"")
    p = run(tmp_path, "campaign-report", out)
    assert p.returncode == 2 and p.stderr.startswith(f"error: {part} is not a readable part "
                                                     "of the campaign (")
    assert (f"running the campaign again on {out} (the same command) sets it aside in "
            f"{out / 'set-aside'} and does its runs again") in p.stderr
    p = run(tmp_path, "campaign", spec, "--out", out, "--workers", 0)
    assert p.returncode == 0, p.stderr
    assert f"warning: {part} is not a readable part of the campaign" in p.stderr
    assert (out / "set-aside" / store.RUNS / part.name).is_file()
    again = store.read_runs(out)
    assert again["sample"].to_pylist() == good["sample"].to_pylist()
    for name in good.column_names:  # the runs done again are the same runs, bit for bit
        if name not in ("system", "status", "error", "wall_s"):
            assert np.array_equal(np.array(again[name].to_pylist(), float),
                                  np.array(good[name].to_pylist(), float), equal_nan=True), name
    assert run(tmp_path, "campaign-report", out).returncode == 0


def test_a_corrupt_campaign_description_is_named(tmp_path, fmu_dir):
    spec = _spec(tmp_path, fmu_dir, samples=1)
    out = tmp_path / "out"
    assert run(tmp_path, "campaign", spec, "--out", out, "--workers", 0).returncode == 0
    (out / "campaign.json").write_text("{not json")
    p = run(tmp_path, "campaign", spec, "--out", out, "--workers", 0)
    assert p.returncode == 2 and f"error: {out / 'campaign.json'} does not read" in p.stderr


@pytest.mark.parametrize("edit, message", [
    ({"samples = 6": "samples = 100000000000"}, "sampling.samples: 1e+11 samples, more than "
                                                 "the limit of 1e+06 samples"),
    ({"stop_time = 2.0": "stop_time = 1e9"}, "1e+09 s at a step of 0.001 s: 1e+12 steps, more "
                                             "than the limit"),
    ({"uniform = [0.45, 0.55]": "uniform = [0.0, 0.55]"}, "bad range: QuadrotorPlant.m would "
                                                          "take values in [0, 0.55]: "
                                                          "QuadrotorPlant.m=0.0: must be > 0"),
], ids=["1e11 samples", "stop time 1e9", "an open bound"])
def test_a_spec_past_a_limit_or_a_range_is_refused_before_any_run(tmp_path, fmu_dir, edit,
                                                                  message):
    spec = tmp_path / "spec.toml"
    text = CAMPAIGN.format(fmu_dir=fmu_dir, samples=6)
    for a, b in edit.items():
        text = text.replace(a, b)
    spec.write_text(text)
    t0 = time.perf_counter()
    p = run(tmp_path, "campaign", spec, "--out", tmp_path / "out", "--workers", 0)
    assert p.returncode == 2 and message in p.stderr, p.stderr
    assert not (tmp_path / "out").exists() and time.perf_counter() - t0 < 60


def test_a_spec_that_is_not_utf8_or_not_a_file_is_named(tmp_path, fmu_dir):
    spec = tmp_path / "spec.toml"
    spec.write_text(CAMPAIGN.format(fmu_dir=fmu_dir, samples=2), encoding="utf-16")
    p = run(tmp_path, "campaign", spec, "--out", tmp_path / "o")
    assert p.returncode == 2 and "is not UTF-8 text" in p.stderr
    p = run(tmp_path, "campaign", tmp_path, "--out", tmp_path / "o")
    assert p.returncode == 2 and "is a folder, not a campaign spec" in p.stderr


@pytest.mark.slow
def test_a_scheduler_address_is_checked_and_given_up_on(tmp_path, fmu_dir):
    """Not an address: exit 2 at once. An address that accepts connections and never
    answers (dask's Client waited there for ever): given up on after --connect-timeout."""
    spec = _spec(tmp_path, fmu_dir, samples=1)
    p = run(tmp_path, "campaign", spec, "--out", tmp_path / "o", "--scheduler", "not a url")
    assert p.returncode == 2 and "--scheduler 'not a url' is not a scheduler address" in p.stderr
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen()
    try:
        address = f"tcp://127.0.0.1:{srv.getsockname()[1]}"
        t0 = time.perf_counter()
        p = run(tmp_path, "campaign", spec, "--out", tmp_path / "o", "--scheduler", address,
                "--connect-timeout", 2)
        assert p.returncode == 1, p.stderr
        assert f"the Dask scheduler {address} did not answer within 2 s" in p.stderr
        assert time.perf_counter() - t0 < 60
    finally:
        srv.close()


# -- edges found by probing (not in the issue) ---------------------------------------------------
@pytest.mark.parametrize("args, message", [
    (["--start-time", -1e308, "--stop-time", 1e308], "the run of inf s at a step of 0.001 s has "
                                                     "more steps than can be counted"),
    (["--step", 5e-324, "--stop-time", 1], "has more steps than can be counted"),
    (["--start-time", -1e20, "--stop-time", 1, "--output-interval", 1e19],
     "1e+23 steps, more than the limit"),
], ids=["an infinite span", "a denormal step", "a run of 1e20 s"])
def test_a_grid_past_what_can_be_counted_is_refused(tmp_path, args, message):
    """An OverflowError traceback before (round() of an infinite step count)."""
    p = run(tmp_path, "simulate", "pcstsm", *args, "--output-file", tmp_path / "r.csv")
    assert p.returncode == 2 and p.stderr.startswith("error: ") and message in p.stderr, \
        p.stderr


def test_a_file_name_too_long_is_refused_before_the_run(tmp_path):
    """The run used to go, then neither the file nor its rescue copy (named after it) could
    be written: the results were lost."""
    out = tmp_path / ("a" * 250 + ".csv")
    p = run(tmp_path, "simulate", "pcstsm", "--stop-time", 0.1, "--output-file", out)
    assert p.returncode == 2 and p.stdout == ""
    assert "the file name is 254 bytes long, more than" in p.stderr


def test_an_fmu_folder_that_refuses_files_is_named_before_the_build(tmp_path):
    """QUADTRACK_HOME unwritable: the build's own traceback was the message."""
    env, tmp = own_tmp(tmp_path)
    p = subprocess.run(quadtrack("simulate", "pcstsm", "--stop-time", 0.1, "--output-file",
                                 tmp_path / "r.csv"), cwd=tmp_path, capture_output=True,
                       text=True, timeout=600, env=dict(env, QUADTRACK_HOME="/sys/x"))
    own_end(p.returncode, p.stderr)
    assert p.returncode == 2
    assert p.stderr == ("error: the FMU folder /sys/x/fmus: cannot create a file in /sys "
                        "(Permission denied); QUADTRACK_HOME chooses another\n")


def test_docs_list_every_limit_with_its_default():
    """docs/fmus.md's table of limits is the code's LIMITS: every name, every default."""
    from quadtrack.orchestration.cosim import LIMITS

    text = (ROOT / "docs" / "fmus.md").read_text()
    table = text[text.index("## Limits"):]
    table = table[:table.index("\n## ")]
    rows = {r.split("|")[1].strip().strip("`"): r.split("|")[2].strip()
            for r in table.splitlines() if r.startswith("| `")}
    assert set(rows) == set(LIMITS)
    for name, limit in LIMITS.items():
        if name == "workers":
            assert rows[name] == "the cores"
        else:
            assert float(rows[name].split()[0]) == limit.default, name


@pytest.mark.parametrize("args", [
    ["demo", "--stop-time", 20],
    ["linearize", "--quick", "--no-fmu", "--out", "OUT"],
    ["reproduce", "--route", "inprocess", "--no-linearize", "--no-sensed", "--workers", 0,
     "--out", "OUT"],
    ["build", "--dest", "OUT"],
], ids=["demo", "linearize", "reproduce in process", "build"])
@pytest.mark.parametrize("when", [0.0, 1.5], ids=["at once", "later"])
def test_every_subcommand_ends_by_its_own_hand_on_a_signal(tmp_path, args, when):
    """SIGTERM then SIGINT into other subcommands, as soon as their handlers are on or a
    moment later: 143 by their own hand (or 0 if they were done), no traceback, nothing left
    in TMPDIR, no process of theirs left behind (build's compiler subprocesses included)."""
    env, tmp = own_tmp(tmp_path)
    args = [tmp_path / "out" if a == "OUT" else a for a in args]
    proc = subprocess.Popen(quadtrack(*args), cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    wait_caught(proc)
    time.sleep(when)
    kids = _descendants(proc.pid)
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.01)
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        _, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    own_end(proc.returncode, stderr)
    assert proc.returncode in (143, 0), stderr
    time.sleep(1.0)
    assert [k for k in kids if _alive(k)] == []
    assert sorted(tmp.iterdir()) == []


def test_an_error_raised_once_a_signal_came_is_the_interruption(monkeypatch):
    """What the CLI, a campaign and the build tools count as a stop by a signal: the handler's
    KeyboardInterrupt, or any error once a signal has come (numpy's import turns the
    KeyboardInterrupt into ImportError, Dask's client into its own errors); never SystemExit,
    and no error before any signal."""
    from quadtrack import process

    monkeypatch.setattr(process._state, "first", 0)
    assert process.interruption(KeyboardInterrupt())
    assert not process.interruption(ImportError("numpy"))
    monkeypatch.setattr(process._state, "first", int(signal.SIGHUP))
    assert process.interruption(ImportError("numpy"))
    assert process.interruption(OSError("stream closed"))
    assert not process.interruption(SystemExit(2))


def test_the_twins_build_without_its_compiler_says_so(tmp_path):
    """``python -m quadtrack.fmus.native.build`` with a compiler that is not on PATH: one
    error line naming it, exit 1, no traceback and nothing built (it raised FileNotFoundError)."""
    p = subprocess.run([sys.executable, "-m", "quadtrack.fmus.native.build", "--cc",
                        "no-such-cc", "-d", str(tmp_path / "out")], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 1, p.stderr
    assert "error: the C compiler 'no-such-cc' is not on PATH" in p.stderr
    assert "Traceback" not in p.stderr and not (tmp_path / "out").exists()
