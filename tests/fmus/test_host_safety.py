"""The host layer (issue 9): exact time grid, record size, atomic writes, archive checks,
stopping between steps, and Discard retried by rollback and substeps."""

from __future__ import annotations

import errno
import logging
import os
import signal
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmu_helpers import needs_front

from quadtrack.orchestration.catalog import system_file, variation_files
from quadtrack.orchestration.cosim import (
    Cosimulation,
    GridError,
    Interrupted,
    MasterError,
    Results,
    StopRequest,
    System,
    check_record_size,
    partial_path,
    simulate,
    stop_on_signals,
    time_grid,
    write_atomic,
)
from quadtrack.orchestration.cosim.master import CHECKPOINT_EVERY
from quadtrack.orchestration.fmi import FmuError, FmuFile


def load(fmu_dir, variation="disturbed", **start):
    return System.load(system_file("pcstsm", "ground"), variation_files(variation),
                       start_values=start, fmu_dir=fmu_dir)


# -- time grid -----------------------------------------------------------------------------
def test_time_grid_counts_steps_and_rows_with_both_ends():
    assert time_grid(0.0, 1.0, 1e-3) == (1000, 1, 1001)
    assert time_grid(0.0, 1.0, 1e-3, 0.3) == (1000, 300, 5)     # 0, .3, .6, .9 and 1.0
    assert time_grid(0.0, 1.0, 1e-3, 5.0) == (1000, 1000, 2)    # interval > run: both ends
    assert time_grid(0.0, 20.0, 1e-3, 1e-2) == (20000, 10, 2001)
    assert time_grid(0.5, 1.0, 0.25) == (2, 1, 3)


@pytest.mark.parametrize("stop,step,match", [
    (1.0, 2.0, r"step 2 s is longer than the run \(1 s"),
    (4e-4, 1e-3, "longer than the run"),
    (1.0, 0.3, r"does not divide the run of 1 s \(3.33333 steps\).*e.g. 0.25 s"),
    (1.0003, 1e-3, "does not divide"),
    (float("inf"), 1e-3, "must be finite"),
    (1.0, 0.0, "positive number"),
])
def test_time_grid_refuses_what_would_not_end_at_the_stop_time(stop, step, match):
    with pytest.raises(GridError, match=match):
        time_grid(0.0, stop, step)


def test_record_size_is_refused_before_allocating():
    assert check_record_size(1001, 36) == 1001 * 36 * 8
    with pytest.raises(GridError, match=r"1000000000001 rows x 36 columns.*--output-interval"):
        check_record_size(10**12 + 1, 36)


def test_interval_that_does_not_divide_the_run_still_ends_at_the_stop_time(fmu_dir):
    r = simulate(load(fmu_dir), 0.35, 1e-3, output_interval=0.1)
    assert r.time.tolist() == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.35], abs=1e-12)
    assert r.time[-1] == 0.35  # exactly
    every_step = simulate(load(fmu_dir), 0.35, 1e-3)
    assert np.array_equal(r.data[-1, 1:], every_step.data[-1, 1:])  # the real row at 0.35


# -- atomic writes -------------------------------------------------------------------------
def _results(n=5, value=1.0):
    return Results(["time", "a"], np.column_stack([np.arange(n) * 0.1, np.full(n, value)]))


def test_write_is_atomic_and_a_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
    out = tmp_path / "r.csv"
    _results(3, 1.0).write_csv(out)
    old = out.read_bytes()

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError, match="No space left"):
        _results(1000, 2.0).write_csv(out)
    assert out.read_bytes() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv"]  # no temporary left over


def test_interrupted_write_removes_its_temporary_file(tmp_path):
    out = tmp_path / "r.csv"
    out.write_text("old\n")

    def write(f):
        f.write("time,a\n0,")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_atomic(out, write)
    assert out.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["r.csv"]


def test_partial_results_have_their_own_name_and_the_reader_knows():
    assert partial_path(Path("out/r.csv")) == Path("out/r.partial.csv")
    assert partial_path(Path("r.dat")) == Path("r.dat.partial.csv")


def test_partial_marker_round_trip(tmp_path):
    p = _results().write_csv(partial_path(tmp_path / "r.csv"))
    assert Results.read_csv(p).meta["partial"] is True
    assert Results.read_csv(_results().write_csv(tmp_path / "r.csv")).meta["partial"] is False


# -- FMU archives ----------------------------------------------------------------------------
def _damaged(src: Path, dst: Path, drop=(), replace=None) -> Path:
    replace = replace or {}
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w") as zo:
        for info in zi.infolist():
            if not any(info.filename.startswith(d) for d in drop):
                zo.writestr(info, replace.get(info.filename, zi.read(info.filename)))
    return dst


@pytest.mark.parametrize("kind,match", [
    ("noscript", "without its slave script resources/quadtrack_targettrajectory_"),
    ("noslavemodule", "without resources/slavemodule.txt"),
    ("nobinary", "no binaries/linux64/TargetTrajectory.so in the archive"),
    ("garbage", "TargetTrajectory.so is not an ELF file"),
    ("truncated", r"TargetTrajectory.so is truncated \(\d+ bytes"),
])
def test_damaged_archive_is_one_line_error_on_load(tmp_path, fmu_dir, kind, match):
    src = fmu_dir / "TargetTrajectory.fmu"
    lib = "binaries/linux64/TargetTrajectory.so"
    data = zipfile.ZipFile(src).read(lib)
    args = {"noscript": {"drop": ["resources/quadtrack_"]},
            "noslavemodule": {"drop": ["resources/slavemodule.txt"]},
            "nobinary": {"drop": [lib]},
            "garbage": {"replace": {lib: b"\x00garbage" * 64}},
            "truncated": {"replace": {lib: data[: len(data) // 2]}}}[kind]
    with pytest.raises(FmuError, match=match) as info:
        FmuFile(_damaged(src, tmp_path / "TargetTrajectory.fmu", **args))
    assert "\n" not in str(info.value)


def test_library_that_dlopen_refuses_is_an_fmu_error(tmp_path, fmu_dir):
    """An intact ELF header over a body dlopen cannot map: caught at instantiation."""
    from quadtrack.orchestration.fmi import FmuInstance, LogBook

    src = fmu_dir / "TargetTrajectory.fmu"
    lib = "binaries/linux64/TargetTrajectory.so"
    data = bytearray(zipfile.ZipFile(src).read(lib))
    data[64:4096] = b"\xff" * (4096 - 64)  # program headers destroyed, size unchanged
    f = FmuFile(_damaged(src, tmp_path / "TargetTrajectory.fmu", replace={lib: bytes(data)}))
    book = LogBook()
    with pytest.raises(FmuError, match="TargetTrajectory.so cannot be loaded"):
        FmuInstance("TargetTrajectory", f, book)
    book.close()


# -- stop between steps ----------------------------------------------------------------------
def test_stop_request_ends_the_run_between_steps_with_the_rows_so_far(fmu_dir):
    stop = StopRequest()
    calls = []

    def progress(fraction):
        calls.append(fraction)
        if fraction >= 0.3:
            stop.signum = signal.SIGINT

    with pytest.raises(Interrupted) as info:
        simulate(load(fmu_dir), 1.0, 1e-3, output_interval=0.07, progress=progress, stop=stop)
    exc = info.value
    assert exc.signum == signal.SIGINT and "SIGINT" in str(exc) and "answered" not in str(exc)
    # progress runs at recorded rows (every 70 steps): the first at or after 0.3 s is 0.35 s
    assert exc.time == pytest.approx(0.35, abs=1e-12)
    res = exc.results
    assert res.time[-1] == exc.time and res.meta["partial"]
    assert np.all(np.diff(res.time) > 0) and np.all(np.isfinite(res.data))
    assert res.time == pytest.approx([0.07 * i for i in range(6)], abs=1e-12)
    whole = simulate(load(fmu_dir), 0.35, 1e-3)
    assert np.array_equal(res.data[-1, 1:], whole.data[-1, 1:])  # the row where it stopped is real


def test_stop_on_signals_turns_sigint_into_a_flag_and_restores_the_handler():
    """Inside the block a signal only sets the request; a run that stops on it has acted on
    it. One that no run acted on is not lost: after the block, it goes to the caller's own
    handler (here Python's KeyboardInterrupt)."""
    from quadtrack import process

    before = signal.getsignal(signal.SIGINT)
    with stop_on_signals() as stop:
        os.kill(os.getpid(), signal.SIGINT)  # no KeyboardInterrupt
        assert stop.signum == signal.SIGINT
        stop.acted()
        os.kill(os.getpid(), signal.SIGTERM)  # after the stop: recorded, nothing else
        assert stop.signum == 0 and process.received() == signal.SIGINT
    assert signal.getsignal(signal.SIGINT) is before
    assert process.received() == 0  # forgotten with the handlers
    with pytest.raises(KeyboardInterrupt):
        with stop_on_signals() as stop:
            os.kill(os.getpid(), signal.SIGINT)
            assert stop.signum == signal.SIGINT
    assert signal.getsignal(signal.SIGINT) is before


# -- Discard: rollback, replay, substeps -------------------------------------------------------
class DiscardOnce:
    """Wraps the plant's fmi2DoStep: answers Discard ``times`` times to the step from
    ``t_fail`` (any size), and records every (t, h) it is called with."""

    def __init__(self, do_step, t_fail, times=1):
        self.do_step, self.t_fail, self.left, self.calls = do_step, t_fail, times, []

    def __call__(self, c, t, h, flag):
        self.calls.append((round(t, 9), h))
        if self.left and abs(t - self.t_fail) < 1e-12:
            self.left -= 1
            return 2
        return self.do_step(c, t, h, flag)


def _inject(co, t_fail, times=1):
    """Put a DiscardOnce in front of the plant's raw fmi2DoStep (the master's loop calls the
    ``Step`` records of ``co._steps``)."""
    i = next(i for i, s in enumerate(co._steps) if s.inst.name == "QuadrotorPlant")
    fake = DiscardOnce(co._steps[i].fn, t_fail, times)
    co._steps[i] = co._steps[i]._replace(fn=fake)
    return fake


@pytest.mark.parametrize("mode", ["gauss-seidel", "jacobi"])
def test_discard_is_retried_by_replay_and_substeps(fmu_dir, mode, caplog):
    h, k_fail = 1e-3, 250
    plain = simulate(load(fmu_dir), 0.4, h, mode=mode)
    with Cosimulation(load(fmu_dir), h, mode) as co:
        fake = _inject(co, k_fail * h, times=2)  # h and h/2 fail, h/4 works
        with caplog.at_level(logging.WARNING, "quadtrack.master"):
            res = co.run(0.4, max_retries=3)
    assert np.array_equal(res.time, plain.time)  # the grid is kept
    assert np.array_equal(res.data[: k_fail + 1], plain.data[: k_fail + 1])
    after = np.abs(res.data[k_fail + 1, 1:] - plain.data[k_fail + 1, 1:])
    assert np.max(after) > 0  # that one step really was cut in four...
    state = [res.names.index(n) for n in ("x", "y", "z", "phi", "theta", "psi")]
    assert np.max(np.abs(res.data[k_fail + 1:, state] - plain.data[k_fail + 1:, state])) < 1e-4
    # ...and the flight is the same to 0.1 mm / 0.1 mrad over the rest of the run
    k_ck = (k_fail // CHECKPOINT_EVERY) * CHECKPOINT_EVERY
    i = fake.calls.index((round(k_fail * h, 9), h))
    replay = [(round(j * h, 9), h) for j in range(k_ck, k_fail)]
    t = k_fail * h
    level1 = replay + [(round(t, 9), h / 2)]                    # refused at its first substep
    level2 = replay + [(round(t + m * h / 4, 9), h / 4) for m in range(4)]
    assert fake.calls[i + 1: i + 1 + len(level1) + len(level2)] == level1 + level2
    assert fake.calls[i + 1 + len(level1) + len(level2)] == (round(t + h, 9), h)
    text = caplog.text
    assert "retry 1/3: 2 substeps" in text and "retry 2/3: 4 substeps" in text
    assert "retry 2/3 succeeded" in text


@pytest.mark.parametrize("mode", ["gauss-seidel", "jacobi"])
def test_replay_from_the_checkpoint_is_bit_for_bit(fmu_dir, mode, monkeypatch):
    """The same Discard at t = 0.25 s retried from a checkpoint 50 steps back (replayed) and
    from one taken right at that step (nothing replayed) gives the same run, bit for bit."""
    from quadtrack.orchestration.cosim import master

    def run(every):
        monkeypatch.setattr(master, "CHECKPOINT_EVERY", every)
        with Cosimulation(load(fmu_dir), 1e-3, mode) as co:
            fake = _inject(co, 0.25)
            return co.run(0.4, max_retries=1), fake.calls

    replayed, calls_a = run(100)
    direct, calls_b = run(50)
    assert len(calls_a) - len(calls_b) == 50  # 0.2 ... 0.249 stepped twice
    assert np.array_equal(replayed.data, direct.data)


class SignalInRetry(DiscardOnce):
    """DiscardOnce whose every retried substep is refused too; at the ``at``-th call after the
    first Discard it sends the process ``signum`` (a real signal, as Ctrl-C would)."""

    def __init__(self, do_step, t_fail, signum, at):
        super().__init__(do_step, t_fail, times=10**6)
        self.signum, self.at, self.after = signum, at, None

    def __call__(self, c, t, h, flag):
        if self.after is not None:
            self.after += 1
            if self.after == self.at:
                os.kill(os.getpid(), self.signum)
        status = super().__call__(c, t, h, flag)
        if status == 2 and self.after is None:
            self.after = 0
        return status


@pytest.mark.parametrize("at", [3, 60], ids=["while replaying", "between substeps"])
def test_a_signal_during_a_discard_retry_stops_the_run_there(fmu_dir, at):
    """A retry of many substeps takes long (2 + 4 + ... 2^16 of them): a signal in it is seen
    between two of its steps, not when the retry gives up. The run stops with Interrupted at
    the time of the discarded step, with every row up to it (the last at that time, from the
    outputs read there), as a stop between two steps does."""
    h, t_fail = 1e-3, 0.137
    plain = simulate(load(fmu_dir), 0.2, h, output_interval=0.01)
    with stop_on_signals() as stop, Cosimulation(load(fmu_dir), h) as co:
        i = next(i for i, s in enumerate(co._steps) if s.inst.name == "QuadrotorPlant")
        fake = SignalInRetry(co._steps[i].fn, t_fail, signal.SIGTERM, at)
        co._steps[i] = co._steps[i]._replace(fn=fake)
        t0 = time.perf_counter()
        with pytest.raises(Interrupted) as info:
            co.run(0.2, 0.01, max_retries=16, stop=stop)
        assert time.perf_counter() - t0 < 30  # 2^17 substeps would take minutes
    exc = info.value
    assert exc.signum == signal.SIGTERM and exc.time == pytest.approx(t_fail, abs=1e-12)
    res = exc.results
    assert res.time[:-1] == pytest.approx(plain.time[:14], abs=1e-12)
    assert res.time[-1] == pytest.approx(t_fail, abs=1e-12)
    whole = simulate(load(fmu_dir), t_fail, h, output_interval=0.01)
    assert np.array_equal(res.data[-1, 1:], whole.data[-1, 1:])  # the row at t_fail is real
    assert fake.after >= at


def test_no_retry_stops_at_the_first_discard(fmu_dir):
    with Cosimulation(load(fmu_dir), 1e-3) as co:
        _inject(co, 0.05)
        with pytest.raises(MasterError, match=r"QuadrotorPlant answered Discard to "
                           r"fmi2DoStep\(0.05, 0.001\)") as info:
            co.run(0.1, max_retries=0)
    assert info.value.results.time[-1] == pytest.approx(0.05)


def test_system_that_cannot_save_state_is_not_retried(tmp_path, fmu_dir):
    src = fmu_dir / "TargetTrajectory.fmu"
    md = zipfile.ZipFile(src).read("modelDescription.xml").decode()
    _damaged(src, tmp_path / "TargetTrajectory.fmu", replace={"modelDescription.xml": md.replace(
        'canGetAndSetFMUstate="true"', 'canGetAndSetFMUstate="false"').encode()})
    for f in fmu_dir.glob("*.fmu"):
        if f.name != "TargetTrajectory.fmu":
            os.symlink(f, tmp_path / f.name)
    with Cosimulation(load(tmp_path), 1e-3) as co:
        _inject(co, 0.05)
        with pytest.raises(MasterError, match=r"no retry: TargetTrajectory cannot save its "
                           r"state \(canGetAndSetFMUstate=false\)"):
            co.run(0.1)


@needs_front
def test_a_real_divergence_is_retried_then_reported_with_the_fmu_reason(fmu_dir, caplog):
    system = load(fmu_dir, **{"PaperDisturbance.scale": 400.0})
    with caplog.at_level(logging.WARNING, "quadtrack.master"):
        with pytest.raises(MasterError) as info:
            simulate(system, 2.0, 1e-3, max_retries=2)
    msg = str(info.value)
    assert "still Discard after 2 retries, the last with 4 substeps of 0.00025 s" in msg
    assert "left |" in msg  # the plant's own reason
    assert caplog.text.count("answered Discard") == 2
    t_fail = float(msg.split("stopped at t=")[1].split(" s")[0])
    assert info.value.results.time[-1] == pytest.approx(t_fail, abs=1e-9)


@needs_front
def test_error_logged_in_initialization_records_nothing(fmu_dir):
    """The validation layer refuses a broken relation before any FMU loads, naming the value's
    source; a value it never saw (set on the checked system afterwards, as a third-party
    block's own rule would be) is refused by the FMU in initialization: nothing recorded."""
    from quadtrack.contract.variables import ParameterError

    with pytest.raises(ParameterError, match=r"APFPCPositionController: rho_min=3.0 must be "
                       r"< rho_d=2.0 \(rho_min from start values\)"):
        load(fmu_dir, **{"APFPCPositionController.rho_min": 3.0})
    system = load(fmu_dir)
    system.components["APFPCPositionController"].parameters["rho_min"] = 3.0
    with pytest.raises(MasterError, match="rho_min=3.0 must be < rho_d=2.0") as info:
        simulate(system, 0.1, 1e-3)
    assert "initialization failed" in str(info.value)
    assert info.value.results is None


def test_start_value_for_a_connected_input_is_refused(fmu_dir):
    from quadtrack.orchestration.cosim.ssp import SystemFileError

    with pytest.raises(SystemFileError, match="QuadrotorPlant.U1 is an input connected to "
                       "APFPCPositionController.U1"):
        load(fmu_dir, **{"QuadrotorPlant.U1": float("nan")})
