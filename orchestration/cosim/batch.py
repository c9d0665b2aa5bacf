"""The batched runner: many worlds (parameter sets) of one system in one call, stepped in C.

:func:`run_batch` takes a :class:`~.system.System` (as the master reads it from its system
file: its blocks in causal order, its connections, its parameter values) and a list of
samples (``{"Component.parameter": value}``), and gives each sample's outcome: the
:class:`~.results.Results` the master would give (bit for bit, every recorded column), or the
error it would raise. The worlds are stepped by batch.c, which links the native twins' model
files (fmus/native/*.c) directly and steps each block as its twin's core answers the master's
calls (no FMI call, no Python in the loop), in the master's order for the system's mode, on
its grid (:mod:`.grid`), after its initialization; POSIX threads share the worlds, and the
ctypes call releases the GIL.

A world whose run would leave the OK/Warning path (a value the validation layer or the model
refuses, a step answered with Discard, an Error) is handed back to the FMU path: the master
runs that sample alone (its Discard retry included) and its outcome is the world's, with the
same failure, time and message. A system that is not made of twinned blocks only (a plug-in
block, an assembled or third-party FMU) runs every sample on the FMU path, with a one-line
note (:attr:`Batch.note`). A Python FMU and its twin are equal bit for bit
(tests/fmus/test_twins.py), so a system of Python FMUs runs batched through their twins.

The library is ``quadtrack_batch.so`` in the FMU build folder, compiled on first use (gcc)
from batch.c and the model files with the twins' flags (-ffp-contract=off) and
-fno-math-errno (:data:`EXTRA_FLAGS`); one built from other sources or flags is built again
(its source digest is compared).
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from quadtrack import process
from quadtrack.contract.errors import QuadtrackError, RunError, UsageError
from quadtrack.paths import BUILD_DIR

from .grid import time_grid
from .results import Results
from .schedule import check_mode
from .system import System

_log = logging.getLogger("quadtrack.batch")

SOURCE = Path(__file__).with_name("batch.c")
LIBRARY_NAME = "quadtrack_batch.so"
ABI = 2  # batch.c's QT_BATCH_ABI
ENGINES = ("batch", "fmu")
OK, HANDED, STOPPED = range(3)  # batch.c's QB_*
#: the most worlds one C call holds records for, and the most bytes of their records: the
#: memory of a batch stays bounded whatever the number of samples
CHUNK = 256
CHUNK_BYTES = 64 << 20


class BatchError(RunError):
    """The batched runner could not be built or loaded."""


_i64 = ctypes.c_int64
_p = ctypes.c_void_p


class QbRun(ctypes.Structure):
    _fields_ = [("nb", _i64), ("model", _p), ("nx", _p), ("r_off", _p), ("in_off", _p),
                ("in_dst", _p), ("in_src", _p), ("out_off", _p), ("out_r", _p), ("ny", _i64),
                ("jacobi", _i64), ("rec", _p), ("nrec", _i64),
                ("t0", ctypes.c_double), ("h", ctypes.c_double),
                ("stop_time", ctypes.c_double), ("n", _i64), ("every", _i64),
                ("n_rows", _i64), ("nworlds", _i64), ("r0", _p), ("rows", _p), ("status", _p),
                ("at_step", _p), ("warnings", _p), ("threads", _i64), ("stop", _p),
                ("lanes", _i64)]


def _twins():
    from quadtrack.fmus.native.build import TWINS

    return TWINS


#: What the batched runner is compiled with beyond the twins' flags (fmus/native/build.py
#: CFLAGS: -ffp-contract=off, no -ffast-math): -fno-math-errno, since nothing reads errno
#: (the models test an argument before a libm call that would fail): sqrt becomes the
#: sqrtsd instruction, correctly rounded as libm's is, without a call and a test, and gcc may
#: treat libm's functions as pure. Every result is the same, bit for bit
#: (tests/fmus/test_batch*.py); measured with callgrind: -1.1 % of a world-step's
#: instructions. -flto was measured too (+0.7 %) and is not used.
#: -Wno-psabi: gcc notes that a 32-byte vector (the lanes of LANES = 4) passed by value
#: between two static functions of plant.c would be passed otherwise with AVX; nothing
#: outside the library sees them.
EXTRA_FLAGS = ("-fno-math-errno", "-Wno-psabi")
#: Worlds a thread steps in lockstep, the plant's RK4 of all of them in the lanes of one GCC
#: vector (fmus/native/plant_rk4.h); the library's -DQT_LANES. Measured: docs/native.md "The
#: batched runner".
LANES = 4


def flags(lanes: int = LANES) -> list[str]:
    """The compiler flags of the library (the twins' and :data:`EXTRA_FLAGS`) with ``lanes``
    worlds per lane group."""
    from quadtrack.fmus.native.build import CFLAGS

    if not isinstance(lanes, int) or isinstance(lanes, bool) or not 1 <= lanes <= 16:
        raise UsageError(f"lanes must be an integer from 1 to 16, not {lanes!r}")
    return [f for f in CFLAGS if f != "-fvisibility=hidden"] + ["-fvisibility=hidden",
                                                                 *EXTRA_FLAGS,
                                                                 f"-DQT_LANES={lanes}"]


_DIGESTS: dict[tuple, str] = {}


def source_digest(lanes: int = LANES) -> str:
    """A digest of everything the library is compiled from: batch.c, each twin's model file,
    the shared headers (qt_linked.h among them) and its generated model_vars.h, and its
    flags (``lanes`` among them). Made again
    only when one of those files changed (their sizes and times): it took ~20 ms, paid
    three times by every :func:`run_batch` call (a campaign chunk's)."""
    from quadtrack.fmus.native.build import HERE, INTERFACE

    files = [SOURCE, INTERFACE, HERE / "qt_linked.h",
             *(f for twin in _twins() for f in twin.sources[1:])]
    key = (lanes, *((str(f), st.st_size, st.st_mtime_ns) for f in files if (st := f.stat())))
    got = _DIGESTS.get(key)
    if got is None:
        got = _DIGESTS[key] = _digest(lanes)
    return got


def _digest(lanes: int) -> str:
    from quadtrack.fmus.native.build import HERE, INTERFACE, header_text

    h = hashlib.sha256(SOURCE.read_bytes())
    h.update(" ".join(flags(lanes)).encode())  # a library of other flags has another name
    h.update(INTERFACE.read_bytes())
    h.update((HERE / "qt_linked.h").read_bytes())
    for twin in _twins():
        for f in twin.sources[1:]:
            h.update(f.read_bytes())
        h.update(header_text(twin, "batch").encode())
    return h.hexdigest()[:16]


def build(out: Path | None = None, cc: str = "gcc", lanes: int = LANES) -> Path:
    """Compile batch.c with every twin's model file into ``out`` (default: the FMU folder),
    ``lanes`` worlds per lane group; BatchError with the compiler's output if it fails or
    warns, or without gcc."""
    import shutil

    from quadtrack.fmus.native.build import HERE, write_sources

    if shutil.which(cc) is None:
        raise BatchError(f"the batched runner needs the C compiler {cc!r}, which is not on PATH")
    out = Path(out) if out is not None else default_path()
    out.parent.mkdir(parents=True, exist_ok=True)
    part = out.with_name(f"{out.name}.{os.getpid()}.part")
    cflags = flags(lanes)
    with process.temporary_directory(prefix="quadtrack_batch_") as t:
        objects = []
        for twin in _twins():
            d = Path(t) / twin.prefix
            write_sources(twin, d, "batch")
            obj = d / f"{twin.prefix}.o"
            _compile([cc, *cflags, f"-I{d}", "-c", "-o", str(obj), str(d / twin.source)],
                     twin.source)
            objects.append(str(obj))
        try:
            _compile([cc, *cflags, "-pthread", f"-I{HERE}",
                      f'-DQT_BATCH_SOURCE="{source_digest(lanes)}"', "-o", str(part), str(SOURCE),
                      *objects, "-shared", "-Wl,-z,defs", "-lm"], "batch.c")
        except BaseException:
            part.unlink(missing_ok=True)
            raise
    part.replace(out)  # atomic: a process that loaded the old one keeps its mapping
    return out


def _compile(cmd: list[str], what: str) -> None:
    proc = process.run_child(cmd, capture_output=True, text=True)
    if proc.returncode != 0 or proc.stderr.strip():
        raise BatchError(f"compiling {what} for the batched runner failed:\n$ {' '.join(cmd)}\n"
                         f"{proc.stdout}{proc.stderr}")


_LIB: dict[str, ctypes.CDLL] = {}


ENV = "QUADTRACK_BATCH"


def default_path() -> Path:
    """``quadtrack_batch-<digest>.so`` in the FMU folder (a library of other sources has
    another name, so a process never loads a stale one), or the path ``QUADTRACK_BATCH``
    names."""
    named = os.environ.get(ENV)
    if named:
        return Path(named)
    return BUILD_DIR / LIBRARY_NAME.replace(".so", f"-{source_digest()}.so")


_UNAVAILABLE: dict[str, str | None] = {}


def unavailable(library: Path | None = None) -> str | None:
    """Why the batched runner cannot be used here (no gcc, a failed build), or None; the
    library is built on the first call."""
    key = str(library or default_path())
    if key not in _UNAVAILABLE:
        try:
            load(library)
            _UNAVAILABLE[key] = None
        except BatchError as exc:
            _UNAVAILABLE[key] = str(exc).splitlines()[0]
    return _UNAVAILABLE[key]


def load(path: Path | None = None) -> ctypes.CDLL:
    """The library (``ctypes.CDLL``: its calls release the GIL), built first where it is
    missing; once per process and path."""
    path = Path(path) if path is not None else default_path()
    got = _LIB.get(str(path))
    if got is not None:
        return got
    if not path.is_file():
        build(path)
    lib = ctypes.CDLL(str(path))
    lib.qt_batch_source.restype = ctypes.c_char_p
    lib.qt_batch_models.restype = ctypes.c_char_p
    lib.qt_batch_run.argtypes = [ctypes.POINTER(QbRun)]
    # the ABI first: a library older than qt_batch_lanes() has no such function
    if lib.qt_batch_abi() != ABI or not 1 <= (lanes := lib.qt_batch_lanes()) <= 16 \
            or lib.qt_batch_source().decode() != source_digest(lanes):
        raise BatchError(f"{path} is not the batched runner of these sources; delete it")
    _LIB[str(path)] = lib
    return lib


# -- a system as batch.c's tables ---------------------------------------------------------------
@dataclass
class Plan:
    """A system as batch.c steps it: per block (causal order) its twin, the layout of its
    values (by the twin's value references), its connected inputs (from the output vector),
    its outputs (the output vector is :meth:`System.output_columns`); ``base``: every block's
    values before a sample's (defaults, then the system's values)."""

    system: System
    twins: list
    names: list[list[str]]  # per block, its variable names by value reference
    r_off: np.ndarray
    base: np.ndarray
    tables: dict = field(default_factory=dict)

    def index(self, block: int, name: str) -> int:
        return int(self.r_off[block]) + self.names[block].index(name)


def why_not(system: System, library: Path | None = None) -> str | None:
    """Why ``system`` cannot run batched (None if it can): a component that is not a block of
    ours with a native twin (the Python FMU or the twin itself), a component with a rate of
    its own (multi-rate systems are the master's), or no batched runner here
    (:func:`unavailable`)."""
    from quadtrack.fmus.native.build import TWIN_BY_NAME

    from .validate import block_of

    problem = unavailable(library)
    if problem is not None:
        return f"{system.name} runs on the FMU path: {problem}"
    if system.rates():  # batch.c steps every block at the base step
        return (f"{system.name} runs on the FMU path: its components "
                f"{', '.join(sorted(system.rates()))} have rates of their own, which the "
                "batched runner does not step")

    for name in system.order:
        fmu = system.components[name].fmu
        md = fmu.md
        block = md.modelName
        twin = TWIN_BY_NAME.get(block)
        ident = (md.coSimulation.modelIdentifier if md.coSimulation is not None else None)
        if twin is None or block_of(fmu) is None or ident not in (block, f"{block}C",
                                                                  f"{block}C3"):
            return (f"{name} ({fmu.path.name}) is not a block with a native twin, so "
                    f"{system.name} runs on the FMU path")
    return None


_PLANS: dict[tuple, tuple] = {}


def plan(system: System, library: Path | None = None) -> Plan:
    """The tables of ``system`` (check :func:`why_not` first) for the library at ``library``
    (default: :func:`default_path`); made once per System object."""
    key = (id(system), str(library or default_path()))
    got = _PLANS.get(key)
    if got is not None and got[0] is system:
        return got[1]
    made = _plan(system, library)
    if len(_PLANS) > 64:
        _PLANS.clear()
    _PLANS[key] = (system, made)  # the System is held, so its id is not reused
    return made


def _plan(system: System, library: Path | None) -> Plan:
    from quadtrack.fmus.native.build import TWIN_BY_NAME, variables

    lib = load(library)
    prefixes = lib.qt_batch_models().decode().split(",")
    comps = [system.components[n] for n in system.order]
    twins = [TWIN_BY_NAME[c.fmu.md.modelName] for c in comps]
    rows = [variables(t.block, t.me) for t in twins]
    names = [[r[1] for r in rs] for rs in rows]
    for t, rs in zip(twins, rows, strict=True):
        if lib.qt_batch_nvr(prefixes.index(t.prefix)) != len(rs):
            raise BatchError(f"the batched runner's {t.prefix} is not this checkout's "
                             f"{t.block_name}; delete {library or default_path()}")
    r_off = np.cumsum([0] + [len(n) for n in names]).astype(np.int64)
    base = np.concatenate([[r[3] for r in rs] for rs in rows]).astype(np.float64)
    p = Plan(system, twins, names, r_off, base)
    for b, c in enumerate(comps):
        for key, value in c.parameters.items():
            base[p.index(b, key)] = float(value)
    cols = system.output_columns()
    col_of = {(c, v): i for i, (_, c, v) in enumerate(cols)}
    out_off, out_r, in_off, in_dst, in_src = [0], [], [0], [], []
    for b, c in enumerate(comps):
        out_r += [names[b].index(o) for o in c.outputs]
        out_off.append(len(out_r))
        for inp, src, out in c.inputs:
            in_dst.append(names[b].index(inp))
            in_src.append(col_of[(src, out)])
        in_off.append(len(in_dst))
    i64 = np.int64
    p.tables = {"model": np.array([prefixes.index(t.prefix) for t in twins], i64),
                "nx": np.array([t.nx for t in twins], i64),
                "r_off": r_off, "in_off": np.array(in_off, i64),
                "in_dst": np.array(in_dst or [0], i64), "in_src": np.array(in_src or [0], i64),
                "out_off": np.array(out_off, i64), "out_r": np.array(out_r or [0], i64),
                "ny": len(cols)}
    return p


def _world_values(p: Plan, sample: dict) -> np.ndarray | None:
    """A sample's values over the plan's base, checked as the system file's are (each value,
    then the block's relations); None where the validation layer refuses it (the FMU path
    then gives its error)."""
    from quadtrack.contract.variables import ParameterError

    from .validate import check_value

    r = p.base.copy()
    by_comp: dict[str, dict] = {}
    slots = p.tables.setdefault("slots", {})  # what a sample's key names, once per plan
    try:
        for key, value in sample.items():
            slot = slots.get(key)
            if slot is None:
                slot = slots[key] = _slot(p, key)
            if slot is False:
                return None
            comp, name, fmu, block, at = slot
            v = check_value(fmu, name, value, key, block)
            by_comp.setdefault(comp, {})[name] = v
            r[at] = float(v)
        for comp, vals in by_comp.items():
            block, fixed = _relations_of(p, comp)
            values = {**fixed, **vals}
            if not all(rel.holds(values) for rel in block.relations):
                return None
    except (ParameterError, QuadtrackError, TypeError, ValueError):
        return None
    return r


def _slot(p: Plan, key: str):
    """What the sample key ``Component.parameter`` names in the plan: (component, parameter,
    its FMU, its block, its index in a world's values), or False for a key the batched
    runner cannot set (no such component, not a parameter of its block)."""
    from .validate import block_of

    comp, sep, name = key.partition(".")
    if not sep or comp not in p.system.components:
        return False
    fmu = p.system.components[comp].fmu
    blocks = p.tables.setdefault("blocks", {})  # block_of() per component, once per plan
    block = blocks.get(comp) or blocks.setdefault(comp, block_of(fmu))
    if name not in block.parameter_names:
        return False
    return comp, name, fmu, block, p.index(p.system.order.index(comp), name)


def _relations_of(p: Plan, comp: str):
    """The block of ``comp`` and its values before a sample's (the block's defaults, then the
    system's values), which a sample's values go over before its relations are checked;
    once per plan."""
    got = p.tables.setdefault("fixed", {}).get(comp)
    if got is None:
        block = p.tables["blocks"][comp]
        got = p.tables["fixed"][comp] = (block, {**block.defaults(),
                                                 **p.system.components[comp].parameters})
    return got


@dataclass
class Batch:
    """The outcomes of :func:`run_batch`, one per sample in order: :class:`Results`, or the
    :class:`~quadtrack.contract.errors.QuadtrackError` the master raised for it. ``engine``:
    ``batch`` or ``fmu`` (the whole system on the FMU path, ``note`` saying why);
    ``handed``: the samples the batch handed to the FMU path; ``warnings``: per sample, the
    steps a controller made with a warning (batched worlds; -1 on the FMU path);
    ``handed_at``: per handed sample, the step of the grid at which the batch stopped it (0
    for values refused before the run)."""

    outcomes: list
    engine: str
    note: str | None = None
    handed: list[int] = field(default_factory=list)
    warnings: list[int] = field(default_factory=list)
    handed_at: dict[int, int] = field(default_factory=dict)


def _fmu_run(system: System, sample: dict, stop_time, step, output_interval, mode, outputs,
             max_retries):
    """One sample on the FMU path (the master, as ``quadtrack simulate`` runs it): its
    Results, or the error it raised."""
    from .master import MAX_RETRIES, simulate

    try:
        return simulate(_with_values(system, sample), stop_time, step, output_interval, mode,
                        outputs=outputs,
                        max_retries=MAX_RETRIES if max_retries is None else max_retries)
    except QuadtrackError as exc:
        return exc


def _with_values(system: System, sample: dict) -> System:
    import copy

    desc = copy.deepcopy(system.desc)
    desc.apply(dict(sample))
    return System(desc)


def run_batch(system: System, samples, stop_time: float, step: float = 1e-3,
              output_interval: float | None = None, mode: str = "gauss-seidel", *,
              outputs=None, engine: str = "batch", threads: int | None = None,
              max_retries: int | None = None, stop=None, library: Path | None = None,
              hand_back: bool = True, lanes: bool = True) -> Batch:
    """Run every sample of ``samples`` (``{"Component.parameter": value}`` each) on
    ``system`` from t = 0 to ``stop_time`` (s) at ``step`` (s), recording each
    ``output_interval`` (s; default every step) in ``mode``: the outcomes the master gives
    for each (see :class:`Batch`). ``outputs``: the columns to record (default all);
    ``engine``: ``batch`` (the FMU path for a system that cannot run batched, with a note)
    or ``fmu`` (every sample through the master); ``threads`` (default: this process's
    cores); ``stop``: a :class:`~.stop.StopRequest` (default: the process's signals);
    ``library``: the batched runner's library (default: :func:`default_path`, built if
    missing); ``hand_back`` False: a world that leaves the OK path is not run on the FMU
    path here, its outcome is None (the caller runs it its own way; :attr:`Batch.handed`);
    ``lanes`` False: one world after the other, each plant step alone (the same records, bit
    for bit: the reference the lane groups are tested against).
    Raises :class:`~.errors.Interrupted` when stopped, GridError for a bad grid."""
    from quadtrack.contract.errors import UsageError

    from .errors import Interrupted
    from .stop import StopRequest

    if engine not in ENGINES:
        raise UsageError(f"unknown engine {engine!r}; choose from {', '.join(ENGINES)}")
    mode = check_mode(mode)
    samples = [dict(s) for s in samples]
    n, every, n_rows = time_grid(0.0, stop_time, step, output_interval)
    cols = [c for c, _, _ in system.output_columns()]
    recorded = cols if outputs is None else system.columns_for(outputs)
    outputs = None if outputs is None else recorded
    note = why_not(system, library) if engine == "batch" else f"{system.name}: engine fmu asked for"
    if note is not None:
        if engine == "batch":
            _log.warning("%s", note)
        return Batch([_fmu_run(system, s, stop_time, step, output_interval, mode, outputs,
                               max_retries) for s in samples], "fmu", note,
                     warnings=[-1] * len(samples))
    p = plan(system, library)
    rec = np.array([cols.index(c) for c in recorded], dtype=np.int64)
    stop = stop if stop is not None else StopRequest()
    lib = load(library)
    outcomes: list = [None] * len(samples)
    warnings = [0] * len(samples)
    handed = []
    handed_at: dict[int, int] = {}
    meta = {"system": system.name, "step": step, "mode": mode, "runner": "master",
            "stepper": "batch"}
    per_call = worlds_per_call(len(samples), n_rows * (1 + len(rec)) * 8)
    for lo in range(0, len(samples), per_call):
        chunk = list(range(lo, min(lo + per_call, len(samples))))
        values = [_world_values(p, samples[i]) for i in chunk]
        live = [i for i, v in zip(chunk, values, strict=True) if v is not None]
        handed += [i for i, v in zip(chunk, values, strict=True) if v is None]
        if live:
            r0 = np.ascontiguousarray([v for v in values if v is not None], dtype=np.float64)
            rows = np.empty((len(live), n_rows, 1 + len(rec)))
            status = np.zeros(len(live), np.int64)
            at_step = np.zeros(len(live), np.int64)
            warned = np.zeros(len(live), np.int64)
            t = p.tables
            run = QbRun(p.r_off.size - 1, _ptr(t["model"]), _ptr(t["nx"]), _ptr(t["r_off"]),
                        _ptr(t["in_off"]), _ptr(t["in_dst"]), _ptr(t["in_src"]),
                        _ptr(t["out_off"]), _ptr(t["out_r"]), t["ny"],
                        int(mode == "jacobi"), _ptr(rec), len(rec), 0.0, step, stop_time, n,
                        every, n_rows, len(live), _ptr(r0), _ptr(rows), _ptr(status),
                        _ptr(at_step), _ptr(warned), threads or _cores(),
                        ctypes.cast(ctypes.pointer(stop.flag), ctypes.c_void_p),
                        0 if lanes else 1)
            if lib.qt_batch_run(ctypes.byref(run)) != 0:
                raise BatchError("the batched runner ran out of memory or threads")
            if (status == STOPPED).any():
                signum = stop.acted()
                raise Interrupted(signum, 0.0, None)
            for j, i in enumerate(live):
                if status[j] == OK:
                    outcomes[i] = Results(["time", *recorded], rows[j], meta=dict(meta))
                    warnings[i] = int(warned[j])
                else:
                    handed.append(i)
                    handed_at[i] = int(at_step[j])
    handed_at.update((i, 0) for i in handed if i not in handed_at)
    for i in sorted(handed) if hand_back else ():
        outcomes[i] = _fmu_run(system, samples[i], stop_time, step, output_interval, mode,
                               outputs, max_retries)
        warnings[i] = -1
    return Batch(outcomes, "batch", None, sorted(handed), warnings,
                 dict(sorted(handed_at.items())))


def worlds_per_call(worlds: int, record_bytes: int, lanes: int = LANES) -> int:
    """How many of ``worlds`` one C call steps, each recording ``record_bytes``: at most
    :data:`CHUNK` and :data:`CHUNK_BYTES` of records, and the calls of equal size, a whole
    number of lane groups where that stays within both (a campaign chunk of 256 worlds of
    8 s was one call of 255 and one of a lone world; it is two of 128)."""
    most = max(1, min(CHUNK, CHUNK_BYTES // max(1, record_bytes)))
    calls = -(-max(1, worlds) // most)
    even = -(-max(1, worlds) // calls)
    grouped = -(-even // lanes) * lanes
    return grouped if grouped <= most else even


def _ptr(a: np.ndarray) -> int:
    return a.ctypes.data


def _cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


__all__ = ["Batch", "BatchError", "ENGINES", "build", "load", "plan", "run_batch", "why_not"]
