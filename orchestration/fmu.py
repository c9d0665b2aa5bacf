"""Loading FMI 2.0 Co-Simulation FMUs with fmpy, with their log messages captured.

:class:`FmuFile` is an FMU on disk (an ``.fmu`` archive or a folder it was extracted into),
checked once, with the one loaded library its instances share. :class:`FmuInstance` wraps
fmpy's ``FMU2Slave`` for every part of the project: it keeps the FMU's log lines, exposes the
raw ``fmi2GetReal``/``fmi2SetReal``/``fmi2DoStep`` functions (fmpy 0.3.32's ``_functions``
table: its convenience methods build ctypes arrays on every call), and checks statuses itself.
"""

from __future__ import annotations

import copy
import ctypes
import itertools
import multiprocessing.util
import os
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


def _remove(folder: Path, owner: int) -> None:
    """Delete an extraction ``folder`` if this process made it (``owner``: its pid): a forked
    child inherits its parent's folders and may use them, but they are not its to delete."""
    if os.getpid() == owner:
        shutil.rmtree(folder, ignore_errors=True)


def _remember(key: tuple, folder: Path) -> None:
    """Keep ``folder`` for ``key`` and delete it when this process ends, by a multiprocessing
    finalizer: multiprocessing runs those at a normal exit (from its own atexit handler) and
    in its children too (a process pool's worker ends with ``os._exit`` and so runs no atexit
    handler); a forked child starts with none of its parent's."""
    _EXTRACTED[key] = folder
    multiprocessing.util.Finalize(None, _remove, args=(folder, os.getpid()), exitpriority=0)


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

    def clear(self, name: str) -> None:
        """Forget what instance ``name`` logged: its lines, entries and worst status (after a
        fmi2Reset, say, so that later checks see only what came after)."""
        for book in (self.lines, self.entries, self.worst):
            book.pop(name, None)

    def close(self) -> None:
        """Stop collecting (call after every instance of this book is freed)."""
        drop_sink(self.key)


def _plain(path: Path) -> bool:
    # pythonfmu decodes only %20 in resource URIs: '+', '#' or non-ASCII crash the host
    text = str(path)
    return text.isascii() and not any(c in text for c in "+# %")


def _ascii_dir(prefix: str) -> Path:
    d = Path(tempfile.mkdtemp(prefix=prefix))
    if not _plain(d):
        shutil.rmtree(d, ignore_errors=True)
        raise FmuError(f"temporary folder {str(d)!r} is not plain ASCII; set TMPDIR to one that "
                       "is")
    return d


def _is_pythonfmu(md) -> bool:
    return (md.generationTool or "").lower().startswith("pythonfmu")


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


class _Zip:
    """The files of an FMU archive, as :func:`check_archive` reads them."""

    where = "archive"

    def __init__(self, z: zipfile.ZipFile):
        self.z, self.names = z, set(z.namelist())

    def has(self, name: str) -> bool:
        return name in self.names

    def head(self, name: str) -> tuple[bytes, int]:
        info = self.z.getinfo(name)
        with self.z.open(info) as f:
            return f.read(64), info.file_size

    def read(self, name: str) -> bytes:
        return self.z.read(name)


class _Folder:
    """The files of an extracted FMU, read in place."""

    where = "folder"

    def __init__(self, root: Path):
        self.root = root

    def has(self, name: str) -> bool:
        return (self.root / name).is_file()

    def head(self, name: str) -> tuple[bytes, int]:
        with open(self.root / name, "rb") as f:
            return f.read(64), (self.root / name).stat().st_size

    def read(self, name: str) -> bytes:
        return (self.root / name).read_bytes()


def check_archive(path: Path, md) -> None:
    """FmuError (one line) unless ``path`` (an archive, or the folder it was extracted into)
    holds what loading it will need: the binary ``binaries/linux64/<modelIdentifier>.so`` as
    an x86-64 shared library, and for a pythonfmu FMU ``resources/slavemodule.txt`` and the
    slave script it names (without it pythonfmu 0.7.0 crashes the host process: measured, a
    segfault)."""
    kind = "folder" if path.is_dir() else "archive"
    try:
        if kind == "folder":
            _check_files(path, md, _Folder(path))
        else:
            with zipfile.ZipFile(path) as z:
                _check_files(path, md, _Zip(z))
    except (zipfile.BadZipFile, OSError, KeyError) as exc:
        raise FmuError(f"{path}: not a readable FMU {kind} ({exc})") from exc


def _check_files(path: Path, md, files) -> None:
    lib = f"binaries/{PLATFORM}/{md.coSimulation.modelIdentifier}.so"
    if not files.has(lib):
        raise FmuError(f"{path}: no {lib} in the {files.where} (the FMU was not built for "
                       f"{PLATFORM}; rebuild it here)")
    problem = _elf_problem(*files.head(lib))
    if problem:
        raise FmuError(f"{path}: {lib} is {problem}; rebuild the FMU")
    if _is_pythonfmu(md):
        if not files.has("resources/slavemodule.txt"):
            raise FmuError(f"{path}: pythonfmu FMU without resources/slavemodule.txt")
        module = files.read("resources/slavemodule.txt").decode(errors="replace").strip()
        if not files.has(f"resources/{module}.py"):
            raise FmuError(f"{path}: pythonfmu FMU without its slave script "
                           f"resources/{module}.py (named in slavemodule.txt)")


class FmuFile:
    """An FMU on disk, read once (several instances may share it): an ``.fmu`` archive,
    extracted once per process, or a folder it was extracted into (a rebuilt variant, say),
    used in place. Its instances share one loaded library (:meth:`load`)."""

    def __init__(self, path):
        self.path = Path(path)
        folder = self.path.is_dir()
        if not folder and not self.path.is_file():
            raise FmuError(f"FMU file {self.path} does not exist (run `make fmus`?)")
        if folder and not (self.path / "modelDescription.xml").is_file():
            raise FmuError(f"{self.path}: a folder without modelDescription.xml (not an "
                           "extracted FMU)")
        try:
            self.md = read_model_description(str(self.path), validate=False)
        except Exception as exc:  # fmpy raises several kinds for a broken zip / XML
            raise FmuError(f"{self.path}: not a readable FMU ({exc})") from exc
        if self.md.coSimulation is None:
            raise FmuError(f"{self.path}: not a Co-Simulation FMU")
        check_archive(self.path, self.md)
        self.variables = {v.name: v for v in self.md.modelVariables}
        by: dict[str, list[str]] = {}
        for v in self.md.modelVariables:
            by.setdefault(v.causality, []).append(v.name)
        #: the names of the inputs, outputs and parameters, in modelDescription order
        self.inputs, self.outputs, self.parameters = (
            tuple(by.get(c, ())) for c in ("input", "output", "parameter"))
        self._dir = self._folder() if folder else None
        self._feedthrough: bool | None = None
        self._library: FMU2Slave | None = None
        #: instances of this file not freed (those left after fmi2Fatal included)
        self.live = 0

    def _folder(self) -> Path:
        d = self.path.resolve()  # the resources URI must be absolute
        if _is_pythonfmu(self.md) and not _plain(d):
            raise FmuError(f"{self.path}: pythonfmu FMUs load only from plain ASCII folders "
                           "without '+', '#', '%' or spaces; extract it into one")
        return d

    @property
    def unzipdir(self) -> Path:
        if self._dir is None:
            st = self.path.stat()
            key = (str(self.path.resolve()), st.st_mtime_ns, st.st_size)
            d = _EXTRACTED.get(key)
            if d is None or not d.is_dir():
                d = _ascii_dir("quadtrack_fmu_")
                extract(str(self.path), str(d))
                _remember(key, d)
            self._dir = d
        return self._dir

    def load(self) -> FMU2Slave:
        """fmpy's FMU2Slave over this FMU's shared library, loaded (dlopen) at the first call
        and kept until :meth:`unload`: every instance runs on a copy of it (its own component,
        name and call logger over the same library and function table). FmuError (one line)
        if the library cannot be loaded."""
        if self._library is None:
            md = self.md
            ident = md.coSimulation.modelIdentifier
            try:
                self._library = FMU2Slave(guid=md.guid, unzipDirectory=str(self.unzipdir),
                                          modelIdentifier=ident)
            except Exception as exc:  # noqa: BLE001 - fmpy wraps dlopen's OSError in Exception
                raise FmuError(f"{self.path}: binaries/{PLATFORM}/{ident}.so cannot be "
                               f"loaded: {exc}") from exc
        return self._library

    @property
    def loaded(self) -> bool:
        """True while this file holds its library loaded (:meth:`load` until :meth:`unload`)."""
        return self._library is not None

    def unload(self) -> bool:
        """Drop the loaded library, so that the next instance loads it anew; FmuError while
        an instance of it is alive (or was left after fmi2Fatal). It is dlclosed (True)
        unless it is a pythonfmu FMU's (False): the process keeps those loaded (see
        ``_EXTRACTED``; our front is linked with ``-z nodelete`` anyway)."""
        if self.live:
            raise FmuError(f"{self.path}: {self.live} instance(s) still use its library; "
                           "free them first")
        library, self._library = self._library, None
        if library is None or _is_pythonfmu(self.md):
            return False
        library.freeLibrary()
        return True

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
    """True for FMUs whose raw calls are made without releasing the GIL: pythonfmu FMUs, which
    take it back at once for their Python code (releasing and retaking it cost about 2.7k
    instructions per call, measured with callgrind). Every other FMU gets the GIL released
    as ctypes does by default: a native FMU may then run beside the host's other threads,
    and fmpy's container may step its components in threads that need the GIL. (For our
    native twins holding it made no difference that could be measured: 20 s of the all-native
    system took 0.24-0.28 s either way.)"""
    return _is_pythonfmu(md)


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
    master's inner loop; ``feedthrough`` comes from the modelDescription. Instances of one
    :class:`FmuFile` share its loaded library; :meth:`status_of` gives a call's FMI status
    instead of its exception.
    """

    def __init__(self, name: str, fmu: FmuFile | str | Path, logbook: LogBook | None = None,
                 fmi_logger=None, *, logging_on: bool = True):
        """``fmu``: an :class:`FmuFile`, or the path of an ``.fmu`` archive or of a folder it
        was extracted into; ``logbook``: where the FMU's log messages go (default: a book of
        this instance's own, closed by :meth:`free`); ``fmi_logger(message)``: called with
        every FMI call made on this instance, its arguments and status (fmpy's format), raw
        calls of the master's loop included; ``logging_on``: fmi2Instantiate's loggingOn (off:
        the FMU logs only what it must; ours, messages at Discard or worse)."""
        fmu = fmu if isinstance(fmu, FmuFile) else FmuFile(fmu)
        library = fmu.load()
        self._own_book = logbook is None
        logbook = LogBook() if logbook is None else logbook
        self.name, self.file, self.logbook = name, fmu, logbook
        md = fmu.md
        self.slave = copy.copy(library)  # the shared library and functions, our own component
        self.slave.instanceName, self.slave.fmiCallLogger = name, fmi_logger
        try:
            self.slave.instantiate(loggingOn=logging_on, callbacks=logbook.callbacks)
        except Exception as exc:
            log = "\n  ".join(logbook.of(name)) or "(no log lines)"
            if self._own_book:
                logbook.close()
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
        self._worst = 0  # the worst status checked since status_of began
        fmu.live += 1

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
        if status > self._worst:
            self._worst = status
        if status > 1:
            self.fail(what, status, t)
        return status

    def status_of(self, call, *args, **kwargs) -> int:
        """The FMI status of ``call(*args, **kwargs)`` instead of its exception: the worst
        status checked during the call (OK or Warning) if it returned, its FmuError's
        (Discard, Error, Fatal) if it raised. ``call`` is a method of this instance, or a
        function that calls them; an FmuError without a status (an unknown name, a value of
        the wrong type: no FMI call was made) is raised as it is."""
        self._worst = 0
        try:
            call(*args, **kwargs)
        except FmuError as exc:
            if exc.status is None:
                raise
            return exc.status
        return self._worst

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
            result = getattr(self.slave, what)(*args)
        except FMICallException as exc:
            self.fail(what, exc.status, t)
        if type(result) is int:  # a status fmpy let pass (OK, Warning): for status_of
            self.check(result, what, t)
        return result

    # -- the FMI life cycle -----------------------------------------------------------------------
    def setup(self, start_time: float = 0.0, values: dict | None = None) -> None:
        """fmi2SetupExperiment at ``start_time`` (s) and the start ``values`` by name."""
        self.call("setupExperiment", start_time, None, start_time)
        self.set_start(values or {})

    def initialize(self, start_time: float = 0.0, values: dict | None = None, *,
                   inputs=None) -> None:
        """:meth:`setup` at ``start_time`` (s) with ``values`` (parameters and start values by
        name), enter initialization mode, set ``inputs`` (a value per input, in
        :attr:`inputs` order, their units) if given, exit initialization mode."""
        self.setup(start_time, values)
        self.enter_initialization_mode(start_time)
        if inputs is not None:
            self.set_inputs(inputs, start_time)
        self.exit_initialization_mode(start_time)

    def enter_initialization_mode(self, t: float = 0.0) -> None:
        """fmi2EnterInitializationMode (``t``, s: the time its messages name)."""
        self.call("enterInitializationMode", t)

    def exit_initialization_mode(self, t: float = 0.0) -> None:
        """fmi2ExitInitializationMode (``t``, s: the time its messages name)."""
        self.call("exitInitializationMode", t)

    def terminate(self, t: float = 0.0) -> None:
        """fmi2Terminate (``t``, s: the time its messages name)."""
        self.call("terminate", t)

    def reset(self, t: float = 0.0) -> None:
        """fmi2Reset: the instance as just instantiated (``t``, s: for messages)."""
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

    def serialize(self, state, t: float = 0.0) -> bytes:
        """FMU state ``state`` (:meth:`get_state`) as bytes (fmi2SerializeFMUstate)."""
        self._can_serialize()
        return self.call("serializeFMUstate", t, state)

    def deserialize(self, blob: bytes, t: float = 0.0):
        """A new FMU state from the bytes of :meth:`serialize` (fmi2DeSerializeFMUstate), for
        :meth:`set_state` of this or another instance of the FMU; free it with
        :meth:`free_state`."""
        self._can_serialize()
        return self.call("deSerializeFMUstate", t, blob)

    def _can_serialize(self) -> None:
        if not self.file.md.coSimulation.canSerializeFMUstate:
            raise FmuError(f"{self.name} cannot serialize its state "
                           "(canSerializeFMUstate=false)")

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

    def _by_type(self, names: list[str]) -> dict[str, list[tuple[int, object]]]:
        """``{FMI type: [(position in names, variable), ...]}``, FmuError for an unknown name."""
        groups: dict[str, list[tuple[int, object]]] = {}
        for i, name in enumerate(names):
            v = self.variable(name)
            groups.setdefault(v.type, []).append((i, v))
        return groups

    def set_values(self, values: dict, t: float = 0.0) -> None:
        """Set variables by name (values in their units), each converted by its type
        (:func:`to_fmi`, all before any call): one fmi2SetReal, fmi2SetInteger or
        fmi2SetBoolean per type, so that the values of one type arrive together (our FMUs
        apply a call whole or not at all). ``t`` (s): the time messages name."""
        names, given = list(values), list(values.values())
        calls = []
        for kind, members in self._by_type(names).items():
            xs = [to_fmi(v, given[i], f"{self.name}.") for i, v in members]
            ctype, setter, _ = _TYPES[kind]
            calls.append((setter, members, (ctype * len(xs))(*xs)))
        for setter, members, buf in calls:
            vrs = (ctypes.c_uint * len(members))(*[v.valueReference for _, v in members])
            what = "setting " + ", ".join(f"{names[i]}={given[i]!r}" for i, _ in members)
            self.check(self._f[setter](self.c, vrs, len(members), buf), what, t)

    def get_values(self, names, t: float = 0.0) -> list:
        """The values of ``names`` (float, int or bool by their FMI type; in their units):
        one fmi2GetReal, fmi2GetInteger or fmi2GetBoolean per type. ``t`` (s): for messages."""
        names = list(names)
        groups = self._by_type(names)
        for kind, members in groups.items():
            if kind not in _TYPES:
                raise FmuError(f"{self.name}.{names[members[0][0]]} has type {kind}; only Real,"
                               " Integer and Boolean are read")
        out: list = [None] * len(names)
        for kind, members in groups.items():
            ctype, _, getter = _TYPES[kind]
            vrs = (ctypes.c_uint * len(members))(*[v.valueReference for _, v in members])
            buf = (ctype * len(members))()
            what = "reading " + ", ".join(names[i] for i, _ in members)
            self.check(self._f[getter](self.c, vrs, len(members), buf), what, t)
            for (i, _), x in zip(members, buf, strict=True):
                out[i] = bool(x) if kind == "Boolean" else x
        return out

    @property
    def inputs(self) -> tuple[str, ...]:
        """The input names, in modelDescription order (the order of :meth:`set_inputs`)."""
        return self.file.inputs

    @property
    def outputs(self) -> tuple[str, ...]:
        """The output names, in modelDescription order (the order of :meth:`get_outputs`)."""
        return self.file.outputs

    @property
    def parameters(self) -> tuple[str, ...]:
        return self.file.parameters

    def set_inputs(self, u, t: float = 0.0) -> None:
        """Set every input by position: ``u`` holds one value per :attr:`inputs` name, in
        their units (:meth:`set_values`; ``t``, s, for messages)."""
        u = list(u)
        if len(u) != len(self.inputs):
            raise FmuError(f"{self.name} has {len(self.inputs)} inputs; {len(u)} values given")
        if u:
            self.set_values(dict(zip(self.inputs, u, strict=True)), t)

    def get_outputs(self, t: float = 0.0) -> list:
        """The values of every output, in :attr:`outputs` order (``t``, s, for messages)."""
        return self.get_values(self.outputs, t)

    def messages(self, status: int | None = None) -> list[str]:
        """The texts this instance logged (of one FMI ``status`` only, if given), oldest first;
        the last ``logbook.keep`` of them."""
        return self.logbook.messages(self.name, status)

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

    def free(self, *, unload: bool = False) -> None:
        """fmi2Terminate (a refusal ignored) and fmi2FreeInstance; an instance that answered
        fmi2Fatal is left as it is (see below). The library stays loaded for the next
        instance of the FmuFile; ``unload``: unload it (:meth:`FmuFile.unload`) if no other
        instance of the file is alive and none was left after fmi2Fatal."""
        if self.alive:
            self.alive = False
            self._free()
            if self._own_book:
                self.logbook.close()
        if unload and not self.file.live:
            self.file.unload()

    def _free(self) -> None:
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
        self.file.live -= 1

    def __enter__(self) -> FmuInstance:
        return self

    def __exit__(self, *exc) -> None:
        self.free()
