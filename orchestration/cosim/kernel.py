"""The compiled stepping kernel (kernel.c): its build with gcc, its loading with ctypes, and its
tables, made from the master's :class:`Call` and :class:`Step` records.

The master's fixed-step exchange is three flat lists of raw FMI calls (the reads, the sets,
the steps); :class:`Tables` turns them into the C structs of kernel.c and :class:`KernelRun`
runs a stretch of steps in C, records into the master's row array and hands control back at
a position the caller asks for, at the first status other than fmi2OK, when the stop flag is
set, and at the end. What to do then (a Warning passes, a Discard is retried, a checkpoint is
taken, an input file drives its inputs, progress is reported) stays in the master's Python.

The library is ``quadtrack_kernel.so`` in the FMU build folder, built by ``quadtrack build``
(``python -m quadtrack.orchestration.cosim.kernel -d DIR`` alone) where gcc is found.
``QUADTRACK_KERNEL=0`` turns it off; ``QUADTRACK_KERNEL=/path/to/lib.so`` takes another one.
A library built from another version of kernel.c is not used (its source digest differs),
nor one whose size or SHA-256 is not what its build wrote next to it
(``quadtrack_kernel.so.sha256``: a library cut short would kill the process with SIGBUS once
mapped).

The GIL: :func:`load` opens the library with ``ctypes.CDLL``, so every kernel call releases
the GIL, and the tables hold compiled functions only, the FMUs' own C entry points (fmpy's
function table), never a Python callable: pythonfmu takes the GIL itself
(``PyGILState_Ensure``) for its Python code. A record whose function is Python (a call
logger, a test's stand-in) makes :meth:`Tables.from_records` refuse, and the master keeps
its Python loop.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import sys
from pathlib import Path

import numpy as np

from quadtrack import process
from quadtrack.contract.errors import RunError
from quadtrack.paths import BUILD_DIR

SOURCE = Path(__file__).with_name("kernel.c")
LIBRARY_NAME = "quadtrack_kernel.so"
ABI = 2  # kernel.c's QT_KERNEL_ABI: the layout of the structs below
ENV = "QUADTRACK_KERNEL"

# positions and results, as kernel.c numbers them
READ, RECORD, CHECK, SET, STEP, PHASES = range(6)
DONE, PAUSE, STATUS, STOP, FULL = range(5)

#: gcc flags: those of the native twins (fmus/native/build.py), -ffp-contract=off above all
#: (t0 + k * h rounded as Python rounds it: no fused multiply-add)
CFLAGS = ["-std=c99", "-O2", "-fPIC", "-ffp-contract=off", "-fno-fast-math",
          "-fvisibility=hidden", "-Wall", "-Wextra", "-pedantic"]


class KernelError(RunError):
    """The kernel could not be built, or a library that claims to be it is not."""


def source_digest() -> str:
    """The first 16 hex digits of kernel.c's SHA-256: the library built from it says the same."""
    return hashlib.sha256(SOURCE.read_bytes()).hexdigest()[:16]


def default_path() -> Path:
    """The library in the FMU build folder (where ``quadtrack build`` puts it)."""
    return BUILD_DIR / LIBRARY_NAME


def compiler() -> str | None:
    return shutil.which("gcc")


def build(out: Path | None = None, cc: str | None = None) -> Path | None:
    """Compile kernel.c into ``out`` (default :func:`default_path`); None where no gcc is
    found. KernelError with the compiler's output if it fails or warns."""
    from quadtrack.fmus.native.build import fmi_headers

    cc = cc or compiler()
    if cc is None:
        return None
    out = Path(out) if out is not None else default_path()
    out.parent.mkdir(parents=True, exist_ok=True)
    part = out.with_name(out.name + ".part")
    cmd = [cc, *CFLAGS, f"-I{fmi_headers()}", f'-DQT_KERNEL_SOURCE="{source_digest()}"',
           "-o", str(part), str(SOURCE), "-shared", "-Wl,-z,defs"]
    try:
        proc = process.run_child(cmd, capture_output=True, text=True)
    except BaseException:  # stopped (a signal): no half-written library left behind
        part.unlink(missing_ok=True)
        raise
    if proc.returncode != 0 or proc.stderr.strip():
        part.unlink(missing_ok=True)
        raise KernelError(f"compiling the stepping kernel failed:\n$ {' '.join(cmd)}\n"
                          f"{proc.stdout}{proc.stderr}")
    record = integrity_path(out)
    record_part = record.with_name(record.name + ".part")
    try:
        # the library's size and checksum, checked before it is ever mapped (load): a
        # truncated library mapped by dlopen kills the process with SIGBUS on first use
        record_part.write_text(_integrity_text(part))
        part.replace(out)  # atomic: a process loading the old one keeps its mapping
        record_part.replace(record)
    except BaseException:
        for f in (part, record_part):
            f.unlink(missing_ok=True)
        raise
    return out


def integrity_path(lib: Path) -> Path:
    """Where the size and checksum of the library ``lib`` are written at build time."""
    lib = Path(lib)
    return lib.with_name(lib.name + ".sha256")


def _digest(path: Path) -> tuple[int, str]:
    """(size in bytes, SHA-256) of the file at ``path``, read once through one descriptor."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 16), b""):
            size += len(block)
            h.update(block)
    return size, h.hexdigest()


def _integrity_text(lib: Path) -> str:
    size, sha = _digest(lib)
    return f"{sha}  {size}  {LIBRARY_NAME}\n"


def integrity_problem(lib: Path) -> str | None:
    """None if the library at ``lib`` is the one its build recorded (size and SHA-256 in
    :func:`integrity_path`), else why not, ending with how to rebuild it. Read without mapping
    it: a file cut short (a full disk, a copy interrupted) is refused here, not met by SIGBUS."""
    lib = Path(lib)
    record = integrity_path(lib)
    rebuild = "rebuild it (quadtrack build)"
    try:
        words = record.read_text(encoding="ascii").split()
    except (OSError, UnicodeDecodeError):
        return f"{lib}: no record of its size and checksum ({record.name}); {rebuild}"
    try:
        sha, size = words[0], int(words[1])
    except (IndexError, ValueError):
        return f"{lib}: its record {record.name} is not a size and checksum; {rebuild}"
    try:
        got_size, got_sha = _digest(lib)
    except OSError as exc:
        return f"{lib}: cannot be read ({exc.strerror or exc}); {rebuild}"
    if got_size != size:
        return (f"{lib}: {got_size} bytes, its build wrote {size} (cut short or replaced); "
                f"{rebuild}")
    if got_sha != sha:
        return f"{lib}: its checksum is not the one its build wrote (changed); {rebuild}"
    return None


# -- the structs of kernel.c -----------------------------------------------------------------
class QtCall(ctypes.Structure):
    _fields_ = [("fn", ctypes.c_void_p), ("c", ctypes.c_void_p), ("vrs", ctypes.c_void_p),
                ("n", ctypes.c_size_t), ("buf", ctypes.c_void_p), ("src", ctypes.c_void_p),
                ("every", ctypes.c_int64)]


class QtStep(ctypes.Structure):
    _fields_ = [("fn", ctypes.c_void_p), ("c", ctypes.c_void_p), ("every", ctypes.c_int64)]


_i64 = ctypes.c_int64


class QtRun(ctypes.Structure):
    _fields_ = [("reads", ctypes.c_void_p), ("n_reads", _i64),
                ("sets", ctypes.c_void_p), ("n_sets", _i64),
                ("steps", ctypes.c_void_p), ("n_steps_fmu", _i64),
                ("y", ctypes.c_void_p), ("n_y", _i64),
                ("rows", ctypes.c_void_p), ("n_rows", _i64), ("n_cols", _i64),
                ("rec", ctypes.c_void_p),
                ("t0", ctypes.c_double), ("h", ctypes.c_double), ("stop_time", ctypes.c_double),
                ("k0", _i64), ("n", _i64), ("every", _i64),
                ("stop", ctypes.c_void_p),
                ("i", _i64), ("phase", _i64), ("j", _i64), ("r", _i64),
                ("status", _i64)]


class Kernel:
    """The loaded library (``ctypes.CDLL``: its calls release the GIL)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        try:
            lib = ctypes.CDLL(str(self.path))
            lib.qt_kernel_abi.restype = ctypes.c_int
            lib.qt_kernel_source.restype = ctypes.c_char_p
            lib.qt_kernel_run_size.restype = ctypes.c_size_t
            lib.qt_kernel_run.restype = ctypes.c_int
            lib.qt_kernel_run.argtypes = [ctypes.POINTER(QtRun), ctypes.c_int64]
        except (OSError, AttributeError) as exc:
            raise KernelError(f"{self.path}: not a stepping kernel library ({exc})") from exc
        abi, size = lib.qt_kernel_abi(), lib.qt_kernel_run_size()
        if abi != ABI or size != ctypes.sizeof(QtRun):
            raise KernelError(f"{self.path}: kernel ABI {abi} ({size}-byte run), this master "
                              f"needs ABI {ABI} ({ctypes.sizeof(QtRun)} bytes); rebuild it "
                              "(quadtrack build)")
        built_from = lib.qt_kernel_source().decode()
        if built_from != source_digest():
            raise KernelError(f"{self.path}: built from another kernel.c ({built_from}, this "
                              f"one is {source_digest()}); rebuild it (quadtrack build)")
        self.lib = lib
        self.run = lib.qt_kernel_run


_LOADED: dict[str, Kernel | str] = {}


def requested() -> str | None:
    """The library path the environment asks for, or None when the kernel is turned off
    (``QUADTRACK_KERNEL=0``)."""
    value = os.environ.get(ENV, "").strip()
    if value.lower() in ("0", "off", "no", "false"):
        return None
    return value or str(default_path())


def load() -> Kernel | None:
    """The kernel to use, or None (turned off, not built, or not usable: :func:`why_not`).
    Loaded once per process and path."""
    path = requested()
    if path is None:
        return None
    got = _LOADED.get(path)
    if got is None:
        if not Path(path).is_file():
            got = f"no kernel library at {path} (quadtrack build makes it where gcc is found)"
        else:
            got = integrity_problem(Path(path))  # before dlopen maps it
            try:
                got = got or Kernel(Path(path))
            except KernelError as exc:
                got = str(exc)
        _LOADED[path] = got
    return got if isinstance(got, Kernel) else None


def why_not() -> str | None:
    """Why :func:`load` gives None (None when it gives the kernel)."""
    path = requested()
    if path is None:
        return f"turned off ({ENV}=0)"
    if load() is not None:
        return None
    return _LOADED[path]


# -- the tables ---------------------------------------------------------------------------------
def c_function(fn) -> int | None:
    """The C address of ``fn`` if it is a ctypes function pointer to compiled code (an FMU's
    entry point, from its library or made from an address), None for anything else: a Python
    callable, or a ctypes callback made from one (its address is a thunk into Python)."""
    if not isinstance(fn, ctypes._CFuncPtr):
        return None
    if any(type(v).__name__ == "CThunkObject" for v in (fn._objects or {}).values()):
        return None
    return ctypes.cast(fn, ctypes.c_void_p).value


def _pointer(obj) -> int:
    """The address of a ctypes array or pointer."""
    return ctypes.cast(obj, ctypes.c_void_p).value


class Tables:
    """The reads, the sets and the steps of the exchange as kernel.c's structs (and every
    buffer they point into kept alive). Make with :meth:`from_records`."""

    def __init__(self, reads, sets, steps, keep):
        self.reads, self.sets, self.steps = reads, sets, steps
        self._keep = keep

    @classmethod
    def from_records(cls, read_calls, set_calls, steps) -> Tables | None:
        """From the master's :class:`Call` lists (``fn(c, vrs, n, buf)``, a set gathering
        ``buf = Yn[src]`` first) and :class:`Step` list (``fn(c, t, h, 1)``). None if a
        record's function is not compiled code (see :func:`c_function`)."""
        keep = []
        tables = []
        for calls in (read_calls, set_calls):
            array = (QtCall * max(1, len(calls)))()
            for slot, call in zip(array, calls, strict=False):
                fn = c_function(call.fn)
                if fn is None:
                    return None
                slot.fn, slot.c, slot.n = fn, call.c, call.n
                slot.every = getattr(call, "every", 1)  # its rate multiple (1: every step)
                slot.vrs, slot.buf = _pointer(call.vrs), _pointer(call.buf)
                if call.src is not None:
                    src = np.ascontiguousarray(call.src, dtype=np.int64)
                    if len(src) != call.n:
                        raise KernelError(f"{call.inst.name}: {len(src)} sources for "
                                          f"{call.n} values")
                    keep.append(src)
                    slot.src = src.ctypes.data
                keep.append(call)
            tables.append((array, len(calls)))
        array = (QtStep * max(1, len(steps)))()
        for slot, step in zip(array, steps, strict=False):
            fn = c_function(step.fn)
            if fn is None:
                return None
            slot.fn, slot.c = fn, step.c
            slot.every = getattr(step, "every", 1)
            keep.append(step)
        return cls(tables[0], tables[1], (array, len(steps)), keep)


class KernelRun:
    """One run of the kernel over ``tables``: points 0 .. ``n`` at ``t0 + (k0 + i) * h``
    (the last labelled ``stop_time``), recording into ``rows`` (a C-contiguous float64
    array, time first) each ``every`` steps and at the last point, every output of ``y``
    (a ctypes double array) or those at ``rec``. ``stop``: a ctypes int, the stop flag.

    :meth:`go` runs from the cursor (``i``, ``phase``, ``j``; ``r`` rows recorded) to the
    next event and returns it (DONE, PAUSE, STATUS with :attr:`status`, STOP)."""

    def __init__(self, kernel: Kernel, tables: Tables, y, rows: np.ndarray, *, t0: float,
                 h: float, stop_time: float, k0: int, n: int, every: int,
                 rec: np.ndarray | None = None, stop=None):
        if rows.dtype != np.float64 or not rows.flags.c_contiguous or rows.ndim != 2:
            raise KernelError("the record must be a C-contiguous 2-D float64 array")
        n_y = len(y)
        width = n_y if rec is None else len(rec)
        if rows.shape[1] != 1 + width:
            raise KernelError(f"the record has {rows.shape[1]} columns, not 1 + {width}")
        self.kernel, self.tables, self.rows = kernel, tables, rows
        self._rec = None if rec is None else np.ascontiguousarray(rec, dtype=np.int64)
        if self._rec is not None and len(self._rec) and (self._rec.min() < 0
                                                         or self._rec.max() >= n_y):
            raise KernelError("a recorded column is not in the output vector")
        self._stop = stop
        s = QtRun()
        (s.reads, s.n_reads), (s.sets, s.n_sets) = ((ctypes.addressof(a), m) for a, m in
                                                   (tables.reads, tables.sets))
        s.steps, s.n_steps_fmu = ctypes.addressof(tables.steps[0]), tables.steps[1]
        s.y, s.n_y = ctypes.addressof(y), n_y
        s.rows, s.n_rows, s.n_cols = rows.ctypes.data, rows.shape[0], rows.shape[1]
        s.rec = None if self._rec is None else self._rec.ctypes.data
        s.t0, s.h, s.stop_time = t0, h, stop_time
        s.k0, s.n, s.every = k0, n, every
        s.stop = None if stop is None else ctypes.addressof(stop)
        self._y = y
        self.s = s
        self._ref = ctypes.byref(s)

    # the cursor
    @property
    def i(self) -> int:
        return self.s.i

    @property
    def phase(self) -> int:
        return self.s.phase

    @property
    def j(self) -> int:
        return self.s.j

    @property
    def r(self) -> int:
        return self.s.r

    @property
    def status(self) -> int:
        return self.s.status

    def seek(self, i: int, phase: int = READ, j: int = 0) -> None:
        """Put the cursor at call ``j`` of ``phase`` of step ``i``."""
        self.s.i, self.s.phase, self.s.j = i, phase, j

    def add_row(self, t: float, values) -> None:
        """Record a row the kernel did not (the point where a stop request ends a run)."""
        self.rows[self.s.r, 0] = t
        self.rows[self.s.r, 1:] = values
        self.s.r += 1

    def go(self, until: int = -1) -> int:
        """Run to the next event; ``until``: pause when the cursor enters the position
        ``step * PHASES + phase`` (not the one it starts at; -1: no pause)."""
        event = self.kernel.run(self._ref, until)
        if event == FULL:
            raise KernelError(f"the record of {self.s.n_rows} rows is full at step {self.s.i}")
        return event


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m quadtrack.orchestration.cosim.kernel",
                                 description="build the stepping kernel (kernel.c) with gcc")
    ap.add_argument("-d", "--dest", type=Path, default=None,
                    help="output folder (default: the FMU build folder)")
    args = ap.parse_args(argv)
    out = build(None if args.dest is None else args.dest / LIBRARY_NAME)
    if out is None:
        print("no gcc: the stepping kernel is not built (the master keeps its Python loop)")
        return 0
    print(f"built {out}")
    return 0


if __name__ == "__main__":
    sys.exit(process.main_guarded(main))
