"""The compiled stepping kernel (orchestration/cosim/kernel.c, issue 20): its library, its
tables, and its records against the master's Python loop, bit for bit, for the Python FMUs,
the native twins and a mixed system, in both schemes."""

from __future__ import annotations

import ctypes
import random
import shutil
import subprocess

import numpy as np
import pytest

from quadtrack.orchestration.cosim import kernel as K
from quadtrack.orchestration.master import Cosimulation, System, time_grid
from quadtrack.orchestration.native import native_system_file
from quadtrack.orchestration.systems import SYSTEMS_DIR, system_file, variation_files

H = 1e-3
MODES = ("gauss-seidel", "jacobi")
SETS = ("python", "native", "mixed")


@pytest.fixture(scope="module")
def kernel(stepping_kernel):
    if stepping_kernel is None:
        pytest.skip("the stepping kernel was not built (no gcc on PATH)")
    got = K.load()
    assert got is not None, K.why_not()
    return got


@pytest.fixture(scope="module")
def all_dir(fmu_dir, request, tmp_path_factory):
    """The native twins next to the session's Python FMUs (symlinks: each pythonfmu library
    is loaded once per file and process)."""
    if shutil.which("gcc") is None:
        pytest.skip("the native twins need gcc")
    twins = request.getfixturevalue("twins_dir")
    d = tmp_path_factory.mktemp("kernel_all")
    for f in (*fmu_dir.glob("*.fmu"), *twins.glob("*.fmu")):
        (d / f.name).symlink_to(f)
    return d


def load(which: str, all_dir, **start) -> System:
    """PC&STSM ground with the paper's disturbances: every FMU Python, every FMU native, or
    the native plant among Python FMUs."""
    ssd = {"python": system_file("pcstsm", "ground"), "native": native_system_file("pcstsm"),
           "mixed": SYSTEMS_DIR / "pcstsm-native.ssd"}[which]
    return System.load(ssd, variation_files("disturbed"), start_values=start, fmu_dir=all_dir)


def kernel_run(kernel, co: Cosimulation, stop_time: float, pauses=()):
    """The run of ``co`` to ``stop_time`` through the kernel alone (every output, each step),
    pausing at each position of ``pauses`` and resuming; the rows."""
    n, every, n_rows = time_grid(co.time, stop_time, co.step)
    rows = np.empty((n_rows, len(co.columns)))
    tables = K.Tables.from_records(co._read_calls, co._set_calls, co._steps)
    run = K.KernelRun(kernel, tables, co._run.Y, rows, t0=co.start_time, h=co.step,
                      stop_time=stop_time, k0=co.k, n=n, every=every)
    for until in [*sorted(pauses), -1]:
        event = run.go(until)
        if event == K.DONE:
            break
        assert event == K.PAUSE and run.i * K.PHASES + run.phase == until
    assert event == K.DONE and run.r == n_rows
    return rows


# -- the library ---------------------------------------------------------------------------
def test_a_library_built_from_another_kernel_source_is_not_used(kernel, tmp_path,
                                                                 monkeypatch):
    from quadtrack.fmus.native.build import fmi_headers

    other = tmp_path / "old_kernel.so"
    subprocess.run(["gcc", *K.CFLAGS, f"-I{fmi_headers()}", '-DQT_KERNEL_SOURCE="0123abcd"',
                    "-o", str(other), str(K.SOURCE), "-shared"], check=True)
    with pytest.raises(K.KernelError, match="built from another kernel.c"):
        K.Kernel(other)
    monkeypatch.setenv(K.ENV, str(other))
    assert K.load() is None and "rebuild it (quadtrack build)" in K.why_not()
    monkeypatch.setenv(K.ENV, "0")
    assert K.load() is None and K.why_not() == "turned off (QUADTRACK_KERNEL=0)"
    monkeypatch.setenv(K.ENV, str(tmp_path / "missing.so"))
    assert K.load() is None and "no kernel library at" in K.why_not()


def test_tables_take_compiled_functions_only(kernel, all_dir):
    """The FMUs' own entry points (those of pythonfmu FMUs are PYFUNCTYPE objects over the
    same C address) make tables; a Python callable or a ctypes callback made from one does
    not: the kernel calls no Python."""
    with Cosimulation(load("mixed", all_dir), H) as co:
        assert K.Tables.from_records(co._read_calls, co._set_calls, co._steps) is not None
        step = co._steps[0]
        thunk = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double,
                                 ctypes.c_double, ctypes.c_int)(step.fn)
        for fake in (lambda *a: step.fn(*a), thunk):
            steps = [step._replace(fn=fake), *co._steps[1:]]
            assert K.Tables.from_records(co._read_calls, co._set_calls, steps) is None
        assert K.c_function(step.fn) == ctypes.cast(step.inst.slave._functions["fmi2DoStep"],
                                                     ctypes.c_void_p).value


# -- the records ------------------------------------------------------------------------------
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("which", SETS)
def test_kernel_records_equal_the_python_loop_paused_anywhere(kernel, all_dir, which, mode):
    """0.6 s at 1 ms through the Python loop, and through the kernel paused at 40 random
    positions (every phase of a step) and resumed: the same rows, bit for bit."""
    stop = 0.6
    with Cosimulation(load(which, all_dir), H, mode) as co:
        loop = co.run(stop, max_retries=0).data
    rng = random.Random(20)
    pauses = {rng.randrange(1, 601 * K.PHASES) for _ in range(40)}
    with Cosimulation(load(which, all_dir), H, mode) as co:
        rows = kernel_run(kernel, co, stop, pauses)
    assert abs(loop[:, 1:]).max() > 0.1  # a real flight
    assert np.array_equal(rows, loop)
