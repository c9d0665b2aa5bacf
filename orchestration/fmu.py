"""Loading FMI 2.0 Co-Simulation FMUs with fmpy, with their log messages captured.

:class:`FmuInstance` wraps fmpy's ``FMU2Slave`` for the master: it keeps the FMU's log lines,
exposes the raw ``fmi2GetReal``/``fmi2SetReal``/``fmi2DoStep`` functions (fmpy 0.3.32's
``_functions`` table: its convenience methods build ctypes arrays on every call), and checks
statuses itself.
"""

from __future__ import annotations

import atexit
import ctypes
import itertools
import shutil
import struct
import sys
import tempfile
import zipfile
from collections import deque
from pathlib import Path
from types import MappingProxyType
from typing import NamedTuple

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    calloc,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    free,
)
from fmpy.logging import addLoggerProxy

STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}

# One extraction per FMU file and process, and its shared library never unloaded: pythonfmu
# 0.7.0 binaries keep interpreter state in library statics, and loading a fresh copy of the
# library after an earlier one was unloaded corrupted the interpreter after a few cycles
# (measured: the 4th load/unload cycle failed in pythonfmu's constructor, later ones crashed).
_EXTRACTED: dict[tuple, Path] = {}


@atexit.register
def _remove_extracted() -> None:
    for d in _EXTRACTED.values():
        shutil.rmtree(d, ignore_errors=True)


class FmuError(RuntimeError):
    """An FMU could not be loaded or answered a call with a status worse than Warning
    (``status``: the FMI status, None when no call failed)."""

    status: int | None = None


# fmpy's logger proxy (it formats the variadic FMI message) keeps ONE Python logger per process,
# the last one registered, and a logger collected while an FMU still logs crashes the process.
# So one logger lives as long as the process and routes each message by the
# componentEnvironment of the callbacks its instance was created with.
_SINKS: dict[int, object] = {}
_KEYS = itertools.count(1)


def _dispatch(env, instance_name, status, category, message):
    sink = _SINKS.get(env or 0)
    if sink is not None:
        sink(instance_name, status, category, message)


_LOGGER = fmi2CallbackLoggerTYPE(_dispatch)
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)


def log_callbacks(sink) -> tuple[fmi2CallbackFunctions, int]:
    """fmi2 callbacks whose log messages go to ``sink(instance, status, category, message)``
    (bytes, int, bytes, bytes), and the key to pass to :func:`drop_sink` when done."""
    key = next(_KEYS)
    _SINKS[key] = sink
    cb = fmi2CallbackFunctions()
    cb.logger = _LOGGER
    cb.allocateMemory = _ALLOCATE
    cb.freeMemory = _FREE
    cb.componentEnvironment = ctypes.c_void_p(key)
    addLoggerProxy(ctypes.byref(cb))
    return cb, key


def drop_sink(key: int) -> None:
    _SINKS.pop(key, None)


class LogBook:
    """Collects FMU log messages by instance name (the last ``keep`` lines of each) for the
    instances created with its :attr:`callbacks`. Messages of status ``echo_level`` or worse
    (0 = every message) are also printed to ``stream`` as they come (default: none)."""

    def __init__(self, keep: int = 200, echo_level: int | None = None, stream=None):
        self.lines: dict[str, deque] = {}
        self.entries: dict[str, deque] = {}  # (status, category, text) by instance name
        self.worst: dict[str, int] = {}  # the worst status each instance has logged
        self.keep = keep
        self.echo_level, self.stream = echo_level, stream
        self.callbacks, self.key = log_callbacks(self.add)

    def add(self, instance_name, status, category, message) -> None:
        name = instance_name.decode(errors="replace") if instance_name else "?"
        text = message.decode(errors="replace") if isinstance(message, bytes) else str(message)
        line = f"[{STATUS.get(status, status)}] {text}"
        self.lines.setdefault(name, deque(maxlen=self.keep)).append(line)
        category = category.decode(errors="replace") if isinstance(category, bytes) else category
        self.entries.setdefault(name, deque(maxlen=self.keep)).append(
            (int(status), category or "", text))
        if isinstance(status, int) and status > self.worst.get(name, 0):
            self.worst[name] = status
        if self.echo_level is not None and status >= self.echo_level:
            print(f"{name}: {line}", file=self.stream or sys.stderr, flush=True)

    def of(self, name: str) -> list[str]:
        return list(self.lines.get(name, ()))

    def messages(self, name: str, status: int | None = None) -> list[str]:
        """The texts instance ``name`` logged (of one ``status`` only, if given)."""
        return [text for s, _, text in self.entries.get(name, ())
                if status is None or s == status]

    def close(self) -> None:
        """Stop collecting (call after every instance of this book is freed)."""
        drop_sink(self.key)


def _ascii_dir(prefix: str) -> Path:
    d = Path(tempfile.mkdtemp(prefix=prefix))
    text = str(d)
    # pythonfmu decodes only %20 in resource URIs: '+', '#' or non-ASCII crash the host
    if not text.isascii() or any(c in text for c in "+# %"):
        shutil.rmtree(d, ignore_errors=True)
        raise FmuError(f"temporary folder {text!r} is not plain ASCII; set TMPDIR to one that is")
    return d


PLATFORM = "linux64"


def _elf_problem(head: bytes, size: int) -> str | None:
    """Why the first bytes ``head`` of a ``size``-byte file are not an x86-64 ELF shared
    library whose section table lies inside the file, or None (a truncated copy has its
    section headers past its end)."""
    if len(head) < 64 or head[:4] != b"\x7fELF":
        return "not an ELF file"
    if head[4] != 2 or head[5] != 1:
        return "not a 64-bit little-endian ELF file"
    e_type, e_machine = struct.unpack_from("<HH", head, 16)
    if e_type != 3 or e_machine != 62:
        return f"not an x86-64 shared library (ELF type {e_type}, machine {e_machine})"
    e_shoff, = struct.unpack_from("<Q", head, 40)
    e_shentsize, e_shnum = struct.unpack_from("<HH", head, 58)
    end = e_shoff + e_shentsize * e_shnum
    if end > size:
        return f"truncated ({size} bytes, its section table ends at byte {end})"
    return None


def check_archive(path: Path, md) -> None:
    """FmuError (one line) unless ``path`` holds what loading it will need: the binary
    ``binaries/linux64/<modelIdentifier>.so`` as an x86-64 shared library, and for a pythonfmu
    FMU ``resources/slavemodule.txt`` and the slave script it names (without it pythonfmu
    0.7.0 crashes the host process: measured, a segfault)."""
    ident = md.coSimulation.modelIdentifier
    try:
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
            lib = f"binaries/{PLATFORM}/{ident}.so"
            if lib not in names:
                raise FmuError(f"{path}: no {lib} in the archive (the FMU was not built for "
                               f"{PLATFORM}; rebuild it here)")
            info = z.getinfo(lib)
            with z.open(info) as f:
                head = f.read(64)
            problem = _elf_problem(head, info.file_size)
            if problem:
                raise FmuError(f"{path}: {lib} is {problem}; rebuild the FMU")
            if (md.generationTool or "").lower().startswith("pythonfmu"):
                if "resources/slavemodule.txt" not in names:
                    raise FmuError(f"{path}: pythonfmu FMU without resources/slavemodule.txt")
                module = z.read("resources/slavemodule.txt").decode(errors="replace").strip()
                if f"resources/{module}.py" not in names:
                    raise FmuError(f"{path}: pythonfmu FMU without its slave script "
                                   f"resources/{module}.py (named in slavemodule.txt)")
    except (zipfile.BadZipFile, OSError, KeyError) as exc:
        raise FmuError(f"{path}: not a readable FMU archive ({exc})") from exc


class FmuFile:
    """An FMU on disk, read and extracted once (several instances may share it)."""

    def __init__(self, path):
        self.path = Path(path)
        if not self.path.is_file():
            raise FmuError(f"FMU file {self.path} does not exist (run `make fmus`?)")
        try:
            self.md = read_model_description(str(self.path), validate=False)
        except Exception as exc:  # fmpy raises several kinds for a broken zip / XML
            raise FmuError(f"{self.path}: not a readable FMU ({exc})") from exc
        if self.md.coSimulation is None:
            raise FmuError(f"{self.path}: not a Co-Simulation FMU")
        check_archive(self.path, self.md)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self._dir = None
        self._feedthrough: bool | None = None

    @property
    def unzipdir(self) -> Path:
        if self._dir is None:
            st = self.path.stat()
            key = (str(self.path.resolve()), st.st_mtime_ns, st.st_size)
            d = _EXTRACTED.get(key)
            if d is None or not d.is_dir():
                d = _ascii_dir("quadtrack_fmu_")
                extract(str(self.path), str(d))
                _EXTRACTED[key] = d
            self._dir = d
        return self._dir

    def io_arrays(self):
        """``(ivr, ovr, ibuf, obuf)``: ctypes value-reference arrays and value buffers of all
        inputs and all outputs, in modelDescription order (for the raw fmi2Get/SetReal)."""
        ins = [v for v in self.md.modelVariables if v.causality == "input"]
        outs = [v for v in self.md.modelVariables if v.causality == "output"]
        ivr = (ctypes.c_uint * len(ins))(*[v.valueReference for v in ins])
        ovr = (ctypes.c_uint * len(outs))(*[v.valueReference for v in outs])
        return ivr, ovr, (ctypes.c_double * len(ins))(), (ctypes.c_double * len(outs))()

    def feedthrough(self) -> bool:
        """True if any output depends on an input (ModelStructure/Outputs dependencies)."""
        if self._feedthrough is None:
            self._feedthrough = self._any_dependency()
        return self._feedthrough

    def _any_dependency(self) -> bool:
        inputs = {i + 1 for i, v in enumerate(self.md.modelVariables) if v.causality == "input"}
        for out in self.md.outputs:
            deps = out.dependencies
            if deps is None:
                if inputs:
                    return True  # no dependency information: assume the worst
                continue
            index = {id(v): i + 1 for i, v in enumerate(self.md.modelVariables)}
            if any(index[id(d)] in inputs for d in deps):
                return True
        return False



def _logged(slave: FMU2Slave, name: str, fn, call_fn=None):
    """``fn`` (a raw FMI function of ``slave``; ``call_fn``, another pointer to it, is what is
    called if given) that reports each call to slave's call logger."""
    call_fn = call_fn or fn

    def call(*args):
        res = call_fn(*args)
        shown = args
        if len(args) == 4 and isinstance(args[3], ctypes.POINTER(ctypes.c_double)):
            # the master passes a bare pointer into its buffer: show all nvr values
            values = (ctypes.c_double * args[2]).from_address(ctypes.addressof(args[3].contents))
            shown = (*args[:3], values)
        slave._log_fmi_args(name, fn.argnames, fn.argtypes, shown, fn.restype, res)
        return res
    return call


class FmuDiscard(FmuError):
    """The FMU answered fmi2Discard: the call (a step) was refused, the instance is usable."""


class FmuFatal(FmuError):
    """The FMU answered fmi2Fatal: the instance is gone and must not be freed again."""


def status_error(name: str, status: int, what: str, t: float, log: str,
                 note: str = "") -> FmuError:
    """The exception for ``status`` (> Warning) answered by instance ``name`` to ``what`` at
    t (s): FmuDiscard, FmuError (Error) or FmuFatal, with ``.status``; ``log``: its log lines."""
    cls = {2: FmuDiscard, 4: FmuFatal}.get(status, FmuError)
    note = f" ({note})" if note else ""
    exc = cls(f"{name} answered {STATUS.get(status, status)} to {what} at t={t:.9g} s{note}; "
              f"its log:\n  {log}")
    exc.status = status
    return exc


# FMI types and their ctypes scalars, fmpy setters and Python conversions: written once
_TYPES = {
    "Real": (ctypes.c_double, "fmi2SetReal", "fmi2GetReal"),
    "Integer": (ctypes.c_int, "fmi2SetInteger", "fmi2GetInteger"),
    "Boolean": (ctypes.c_int, "fmi2SetBoolean", "fmi2GetBoolean"),
}


def to_fmi(var, value, owner: str = ""):
    """``value`` as the Python number FMI type ``var.type`` takes (float, int, 0/1); FmuError
    for a non-integral Integer, a Boolean other than 0/1, or a String/Enumeration."""
    kind = var.type
    if kind == "Real":
        return float(value)
    if kind in ("Integer", "Boolean"):
        x = float(value)
        if x != int(x) or (kind == "Boolean" and int(x) not in (0, 1)):
            raise FmuError(f"{owner}{var.name} is "
                           f"{'an Integer' if kind == 'Integer' else 'a Boolean'};"
                           f" {value!r} is not")
        return int(x)
    raise FmuError(f"{owner}{var.name} has type {kind}; only Real, Integer and Boolean are "
                   "set")


def keeps_gil(md) -> bool:
    """True for FMUs whose raw calls are made without releasing the GIL: pythonfmu FMUs (they
    take it back at once for their Python code: releasing and retaking it cost about 2.7k
    instructions per call, measured with callgrind) and our native twins (they call no
    thread). Others, fmpy's container for one (it can step its components in threads that
    need the GIL), get the GIL released as ctypes does by default."""
    import os
    if os.environ.get("QT_NOGIL"):
        return False
    tool = (md.generationTool or "").lower()
    return tool.startswith(("pythonfmu", "quadtrack fmus/native"))


def _holding_gil(fn):
    """The foreign function ``fn`` as a ctypes PYFUNCTYPE function: same pointer, argument
    and result types, but called with the GIL held."""
    address = ctypes.cast(fn, ctypes.c_void_p).value
    return ctypes.PYFUNCTYPE(fn.restype, *fn.argtypes)(address)


class RawCalls(NamedTuple):
    """The instance's raw FMI functions (fmpy's ``_functions``, logged when asked): the
    master's loop calls them with preallocated buffers and checks the status itself."""

    get_real: object
    set_real: object
    do_step: object


RAW_NAMES = ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep")  # the fields of RawCalls, in order


class FmuInstance:
    """One instance of an FMU, the one driver every part of the project uses (master,
    linearization, benchmarks, third-party runners, tests).

    Every FMI status goes through :meth:`check` (OK and Warning pass; Discard, Error and Fatal
    raise :class:`FmuDiscard`, :class:`FmuError`, :class:`FmuFatal` with the FMU's log), and
    every value by name through :func:`to_fmi`. ``raw`` holds the function pointers of the
    master's inner loop; ``feedthrough`` comes from the modelDescription.
    """

    def __init__(self, name: str, fmu: FmuFile, logbook: LogBook, fmi_logger=None):
        """``fmi_logger(message)``: called with every FMI call made on this instance, its
        arguments and status (fmpy's format), raw calls of the master's loop included."""
        self.name, self.file, self.logbook = name, fmu, logbook
        md = fmu.md
        try:
            self.slave = FMU2Slave(guid=md.guid, unzipDirectory=str(fmu.unzipdir),
                                   modelIdentifier=md.coSimulation.modelIdentifier,
                                   instanceName=name, fmiCallLogger=fmi_logger)
        except Exception as exc:  # noqa: BLE001 - fmpy wraps dlopen's OSError in Exception
            raise FmuError(f"{fmu.path}: binaries/{PLATFORM}/{md.coSimulation.modelIdentifier}"
                           f".so cannot be loaded: {exc}") from exc
        try:
            self.slave.instantiate(loggingOn=True, callbacks=logbook.callbacks)
        except Exception as exc:
            log = "\n  ".join(logbook.of(name)) or "(no log lines)"
            raise FmuError(f"{name}: failed to instantiate {fmu.path.name}: {exc}\n  {log}") \
                from exc
        f = self.slave._functions
        loop = {n: f[n] for n in RAW_NAMES}
        if keeps_gil(md):
            loop = {n: _holding_gil(fn) for n, fn in loop.items()}
        if fmi_logger is not None:
            loop = {n: _logged(self.slave, n, f[n], loop[n]) for n in RAW_NAMES}
            f = {n: _logged(self.slave, n, fn) for n, fn in f.items()}
        self._f = f
        #: every raw FMI function of this instance (fmpy's table; logged if asked), for callers
        #: that need the status itself, e.g. tests of the call sequence: ``fmi[name](c, ...)``
        self.fmi = MappingProxyType(f)
        self.c = self.slave.component
        self.raw = RawCalls(*(loop[n] for n in RAW_NAMES))
        self.feedthrough = fmu.feedthrough()
        self.can_save = bool(md.coSimulation.canGetAndSetFMUstate)
        self.alive = True
        self.fatal = False

    # -- statuses: the one place ----------------------------------------------------------------
    def fail(self, what: str, status: int, t: float, note: str = ""):
        """Raise the :func:`status_error` for ``status`` answered to ``what`` at t (s), with
        the FMU's log and an optional ``note`` of the master's."""
        if status >= 4:
            self.fatal = True
        log = "\n  ".join(self.logbook.of(self.name)) or "(no log lines)"
        raise status_error(self.name, status, what, t, log, note)

    def check(self, status: int, what: str, t: float) -> int:
        """``status`` if it is OK or Warning, else raise (see :meth:`fail`)."""
        if status > 1:
            self.fail(what, status, t)
        return status

    def last_log_is_error(self) -> bool:
        """True if the FMU's last log line has status Error or Fatal: its Discard then reports
        a failure (our slaves log Error and answer Discard, see docs/fmus.md), not a step
        that was too large, and a retry with smaller steps cannot help."""
        lines = self.logbook.of(self.name)
        return bool(lines) and lines[-1].startswith(("[Error]", "[Fatal]"))

    def check_log(self, what: str, t: float) -> None:
        """FmuError if the FMU has logged at status Error or worse, whatever the status it
        answered: an FMU that reports a problem only in its log has still failed."""
        if self.logbook.worst.get(self.name, 0) >= 3:
            log = "\n  ".join(self.logbook.of(self.name))
            raise FmuError(f"{self.name} logged an error during {what} at t={t:.9g} s; its "
                           f"log:\n  {log}")

    def call(self, what: str, t: float, *args):
        """Call fmpy's ``self.slave.<what>(*args)``, turning a failed status into FmuError."""
        try:
            return getattr(self.slave, what)(*args)
        except FMICallException as exc:
            self.fail(what, exc.status, t)

    # -- the FMI life cycle -----------------------------------------------------------------------
    def setup(self, start_time: float = 0.0, values: dict | None = None) -> None:
        """fmi2SetupExperiment at ``start_time`` (s) and the start ``values`` by name."""
        self.call("setupExperiment", start_time, None, start_time)
        self.set_start(values or {})

    def initialize(self, start_time: float = 0.0, values: dict | None = None) -> None:
        """:meth:`setup`, then enter and exit initialization mode."""
        self.setup(start_time, values)
        self.call("enterInitializationMode", start_time)
        self.call("exitInitializationMode", start_time)

    def reset(self, t: float = 0.0) -> None:
        self.call("reset", t)

    def do_step(self, t: float, h: float) -> None:
        """fmi2DoStep over [t, t + h] (s); FmuDiscard if the FMU refuses the step."""
        self.check(self.raw.do_step(self.c, t, h, 1), f"fmi2DoStep({t:.9g}, {h:g})", t)

    # -- FMU state ----------------------------------------------------------------------------
    def get_state(self, t: float = 0.0):
        if not self.can_save:
            raise FmuError(f"{self.name} cannot save its state (canGetAndSetFMUstate=false)")
        return self.call("getFMUstate", t)

    def set_state(self, state, t: float = 0.0) -> None:
        self.call("setFMUstate", t, state)

    def free_state(self, state) -> None:
        if not self.fatal:
            self.call("freeFMUstate", 0.0, state)

    # -- values ---------------------------------------------------------------------------------
    def variable(self, name: str):
        v = self.file.variables.get(name)
        if v is None:
            raise FmuError(f"{self.name} has no variable {name!r}")
        return v

    def refs(self, names) -> ctypes.Array:
        """The value references of ``names`` as the ctypes array the raw calls take."""
        vrs = [self.variable(n).valueReference for n in names]
        return (ctypes.c_uint * len(vrs))(*vrs)

    def set_values(self, values: dict, t: float = 0.0) -> None:
        """Set variables by name, each converted by its type (:func:`to_fmi`)."""
        for name, value in values.items():
            v = self.variable(name)
            ctype, setter, _ = _TYPES.get(v.type, (None, None, None))
            x = to_fmi(v, value, f"{self.name}.")
            status = self._f[setter](self.c, (ctypes.c_uint * 1)(v.valueReference), 1,
                                     (ctype * 1)(x))
            self.check(status, f"setting {name}={value!r}", t)

    def get_values(self, names, t: float = 0.0) -> list:
        """The values of ``names`` (float, int or bool by their FMI type)."""
        out = []
        for name in names:
            v = self.variable(name)
            if v.type not in _TYPES:
                raise FmuError(f"{self.name}.{name} has type {v.type}; only Real, Integer and "
                               "Boolean are read")
            ctype, _, getter = _TYPES[v.type]
            buf = (ctype * 1)()
            self.check(self._f[getter](self.c, (ctypes.c_uint * 1)(v.valueReference), 1, buf),
                       f"reading {name}", t)
            out.append(bool(buf[0]) if v.type == "Boolean" else buf[0])
        return out

    def set_start(self, values: dict) -> None:
        """Set parameter/start values by name (:meth:`set_values`, t = 0 in messages), and
        turn a refusal that was only logged (an FMU without the FMI front) into FmuError."""
        for name, value in values.items():
            self.set_values({name: value})
            # built without the FMI front (no C compiler, fmus/shim/), pythonfmu answers OK to
            # a parameter our slave refused: its log line is then the only sign
            for line in self.logbook.of(self.name)[-3:]:
                if line.startswith("[Error]") and f"parameter {name}=" in line:
                    raise FmuError(f"{self.name}: {line}")

    def get_real(self, vrs, buf, t: float) -> None:
        self.check(self.raw.get_real(self.c, vrs, len(vrs), buf), "fmi2GetReal", t)

    def set_real(self, vrs, buf, t: float) -> None:
        self.check(self.raw.set_real(self.c, vrs, len(vrs), buf), "fmi2SetReal", t)

    def free(self) -> None:
        if self.alive:
            self.alive = False
            if self.fatal:
                # pythonfmu 0.7.0 has already dropped its Python objects after a Fatal status;
                # fmi2FreeInstance would release them again and corrupt memory: leak instead
                return
            try:
                self.slave.terminate()
            except Exception:  # noqa: BLE001 - a failed FMU may refuse; we free it anyway
                pass
            # fmi2FreeInstance only: fmpy's freeInstance() would also unload the library
            self.slave.fmi2FreeInstance(self.c)

    def __enter__(self) -> FmuInstance:
        return self

    def __exit__(self, *exc) -> None:
        self.free()
