"""The one FMU driver: :class:`FmuInstance`, an instance of an FMI 2.0 or FMI 3.0
Co-Simulation FMU over fmpy's ``FMU2Slave`` or ``FMU3Slave``, with its log messages captured
and its statuses checked in one place.

It exposes the raw ``fmi2GetReal``/``fmi2SetReal``/``fmi2DoStep`` functions for the master's
loop (fmpy's function table, reached through :mod:`.fmpy_private`; FMI 3.0's
``fmi3GetFloat64``/``fmi3SetFloat64``/``fmi3DoStep`` under those names and argument lists) and
converts every value set by name through :func:`to_fmi`. What differs between the versions is
in :mod:`.versions` (the instance's :attr:`~FmuInstance.api`), nowhere here.
"""

from __future__ import annotations

import ctypes
from pathlib import Path
from types import MappingProxyType
from typing import NamedTuple

from fmpy.fmi1 import FMICallException

from quadtrack import process

from . import fmpy_private
from .archive import FmuFile, is_pythonfmu
from .errors import FmuError, status_error
from .logbook import LogBook, drop_sink
from .versions import KINDS, RAW_NAMES


def to_fmi(var, value, owner: str = ""):
    """``value`` as the Python number FMI type ``var.type`` takes (float, int, 0/1); FmuError
    for a non-integral Integer (Int32), a Boolean other than 0/1, or another type."""
    kind = KINDS.get(var.type)
    if kind == "Real":
        return float(value)
    if kind in ("Integer", "Boolean"):
        x = float(value)
        if x != int(x) or (kind == "Boolean" and int(x) not in (0, 1)):
            raise FmuError(f"{owner}{var.name} is "
                           f"{'an ' + var.type if kind == 'Integer' else 'a Boolean'};"
                           f" {value!r} is not")
        return int(x)
    kinds = "Real, Integer and Boolean" if var.type in ("String", "Enumeration") else \
        "Float64, Int32 and Boolean"
    raise FmuError(f"{owner}{var.name} has type {var.type}; only {kinds} are set")


def keeps_gil(md) -> bool:
    """True for FMUs whose raw calls are made without releasing the GIL: pythonfmu FMUs, which
    take it back at once for their Python code (releasing and retaking it cost about 2.7k
    instructions per call, measured with callgrind). Every other FMU gets the GIL released
    as ctypes does by default: a native FMU may then run beside the host's other threads,
    and fmpy's container may step its components in threads that need the GIL. (For our
    native twins holding it made no difference that could be measured: 20 s of the all-native
    system took 0.24-0.28 s either way.)"""
    return is_pythonfmu(md)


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
        the FMU logs only what it must; ours, messages at Discard or worse).

        From here to :meth:`free` the process is in a held section (:mod:`quadtrack.process`):
        a signal is recorded, never raised, because a KeyboardInterrupt raised while a
        pythonfmu slave's Python code runs in this process would be fmi2Fatal."""
        process.hold_acquire()
        try:
            self._start(name, fmu, logbook, fmi_logger, logging_on)
        except BaseException:
            process.hold_release()
            raise

    def _start(self, name, fmu, logbook, fmi_logger, logging_on) -> None:
        fmu = fmu if isinstance(fmu, FmuFile) else FmuFile(fmu)
        library = fmu.load()
        #: what the FMU's version does differently (:class:`~.versions.Fmi2`, ``Fmi3``)
        self.api = api = fmu.api
        self.sink = None  # FMI 3.0: the key of this instance's log messages
        self.start_time = 0.0  # FMI 3.0: from setup(), for fmi3EnterInitializationMode
        self._own_book = logbook is None
        logbook = LogBook() if logbook is None else logbook
        self.name, self.file, self.logbook = name, fmu, logbook
        md = fmu.md
        # the shared library and functions, our own component
        self.slave = fmpy_private.instance_slave(library, name, fmi_logger)
        try:
            api.instantiate(self, logging_on)
        except Exception as exc:
            log = "\n  ".join(logbook.of(name)) or "(no log lines)"
            if self.sink is not None:
                drop_sink(self.sink)
            if self._own_book:
                logbook.close()
            raise FmuError(f"{name}: failed to instantiate {fmu.path.name}: {exc}\n  {log}") \
                from exc
        f = fmpy_private.functions(self.slave)
        loop = {n: f[n] for n in api.raw_names}
        if keeps_gil(md):
            loop = {n: _holding_gil(fn) for n, fn in loop.items()}
        if fmi_logger is not None:
            loop = {n: fmpy_private.logged(self.slave, n, f[n], loop[n]) for n in api.raw_names}
            f = {n: fmpy_private.logged(self.slave, n, fn) for n, fn in f.items()}
        loop = api.raw(loop)  # by RAW_NAMES, in FMI 2.0's argument lists
        self._f = f
        #: every raw FMI function of this instance (fmpy's table; logged if asked), for callers
        #: that need the status itself, e.g. tests of the call sequence: ``fmi[name](c, ...)``
        self.fmi = MappingProxyType(f)
        self.c = self.slave.component
        self.raw = RawCalls(*(loop[n] for n in RAW_NAMES))
        self.feedthrough = fmu.feedthrough()
        self.can_save = bool(md.coSimulation.canGetAndSetFMUstate)
        #: the version's names of the master's get, set and step calls (for messages)
        self.raw_names = api.raw_names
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
        """True if the FMU's last log message has status Error or Fatal: its Discard then
        reports a failure (our slaves log Error and answer Discard, see docs/fmus.md), not a
        step that was too large, and a retry with smaller steps cannot help."""
        last = self.logbook.since(self.name, self.logbook.mark(self.name) - 1)
        return bool(last) and last[-1][0] >= 3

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
        """fmi2SetupExperiment at ``start_time`` (s) (FMI 3.0 has no such call: the time is
        kept for fmi3EnterInitializationMode) and the start ``values`` by name."""
        self.api.setup(self, start_time)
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
        """fmi2EnterInitializationMode (``t``, s: the time its messages name); FMI 3.0:
        fmi3EnterInitializationMode with the start time of :meth:`setup`."""
        self.api.enter(self, t)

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
        self.check(self.raw.do_step(self.c, t, h, 1), f"{self.raw_names[2]}({t:.9g}, {h:g})",
                   t)

    # -- FMU state ----------------------------------------------------------------------------
    # get, set and free go to the raw functions (logged when asked), not through fmpy's
    # methods: the master's checkpoints make them every CHECKPOINT_EVERY steps, and fmpy's
    # wrappers cost more than the calls (a checkpoint of the five twins: 32 us, now 14 us)
    def get_state(self, t: float = 0.0):
        """A new FMU state (fmi2GetFMUstate, ``t``: s, for messages); free it with
        :meth:`free_state`."""
        if not self.can_save:
            raise FmuError(f"{self.name} cannot save its state (canGetAndSetFMUstate=false)")
        state = ctypes.c_void_p()  # fmi2FMUstate, fmi3FMUState
        name = self.api.raw_state_names[0]
        self.check(self._f[name](self.c, ctypes.byref(state)), self.api.state_calls[0], t)
        return state

    def set_state(self, state, t: float = 0.0) -> None:
        name = self.api.raw_state_names[1]
        self.check(self._f[name](self.c, state), self.api.state_calls[1], t)

    def free_state(self, state) -> None:
        if not self.fatal:
            name = self.api.raw_state_names[2]
            self.check(self._f[name](self.c, ctypes.byref(state)), self.api.state_calls[2], 0.0)

    def serialize(self, state, t: float = 0.0) -> bytes:
        """FMU state ``state`` (:meth:`get_state`) as bytes (fmi2SerializeFMUstate)."""
        self._can_serialize()
        return self.call(self.api.state_calls[3], t, state)

    def deserialize(self, blob: bytes, t: float = 0.0):
        """A new FMU state from the bytes of :meth:`serialize` (fmi2DeSerializeFMUstate), for
        :meth:`set_state` of this or another instance of the FMU; free it with
        :meth:`free_state`."""
        self._can_serialize()
        return self.call(self.api.state_calls[4], t, blob)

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
            groups.setdefault(KINDS.get(v.type, v.type), []).append((i, v))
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
            ctype, setter, _ = self.api.types[kind]
            calls.append((setter, members, (ctype * len(xs))(*xs)))
        for setter, members, buf in calls:
            vrs = (ctypes.c_uint * len(members))(*[v.valueReference for _, v in members])
            what = "setting " + ", ".join(f"{names[i]}={given[i]!r}" for i, _ in members)
            self.check(self._f[setter](self.c, vrs, len(members), buf, *self._count(members)),
                       what, t)

    def get_values(self, names, t: float = 0.0) -> list:
        """The values of ``names`` (float, int or bool by their FMI type; in their units):
        one fmi2GetReal, fmi2GetInteger or fmi2GetBoolean per type. ``t`` (s): for messages."""
        names = list(names)
        groups = self._by_type(names)
        for kind, members in groups.items():
            if kind not in self.api.types:
                raise FmuError(f"{self.name}.{names[members[0][0]]} has type {kind}; only Real "
                               "(Float64), Integer (Int32) and Boolean are read")
        out: list = [None] * len(names)
        for kind, members in groups.items():
            ctype, _, getter = self.api.types[kind]
            vrs = (ctypes.c_uint * len(members))(*[v.valueReference for _, v in members])
            buf = (ctype * len(members))()
            what = "reading " + ", ".join(names[i] for i, _ in members)
            self.check(self._f[getter](self.c, vrs, len(members), buf, *self._count(members)),
                       what, t)
            for (i, _), x in zip(members, buf, strict=True):
                out[i] = bool(x) if kind == "Boolean" else x
        return out

    def _count(self, members) -> tuple:
        """FMI 3.0's trailing nValues of a get or set call (one value per scalar variable)."""
        return (len(members),) if self.api.counts_values else ()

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
        turn a refusal that was only logged into FmuError: built without the FMI front (no C
        compiler, fmus/shim/), pythonfmu answers OK to a value our slave refused and logged
        with status Error, so the logged status is the only sign."""
        for name, value in values.items():
            mark = self.logbook.mark(self.name)
            self.set_values({name: value})
            refused = [text for status, _, text in self.logbook.since(self.name, mark)
                       if status >= 3]
            if refused:
                raise FmuError(f"{self.name}: [Error] {refused[-1]}")

    def get_real(self, vrs, buf, t: float) -> None:
        self.check(self.raw.get_real(self.c, vrs, len(vrs), buf), self.raw_names[0], t)

    def set_real(self, vrs, buf, t: float) -> None:
        self.check(self.raw.set_real(self.c, vrs, len(vrs), buf), self.raw_names[1], t)

    def free(self, *, terminate: bool = True, unload: bool = False) -> None:
        """fmi2Terminate (a refusal ignored; not with ``terminate=False``, for an instance
        that was never initialized) and fmi2FreeInstance; an instance that answered
        fmi2Fatal is left as it is (see below). The library stays loaded for the next
        instance of the FmuFile; ``unload``: unload it (:meth:`FmuFile.unload`) if no other
        instance of the file is alive and none was left after fmi2Fatal."""
        if self.alive:
            self.alive = False
            try:
                self._free(terminate)
                if self._own_book:
                    self.logbook.close()
            finally:
                process.hold_release()
        if unload and not self.file.live:
            self.file.unload()

    def _free(self, terminate: bool) -> None:
        if self.fatal:
            # pythonfmu 0.7.0 has already dropped its Python objects after a Fatal status;
            # fmi2FreeInstance would release them again and corrupt memory: leak instead
            return
        try:
            if terminate:
                self.slave.terminate()
        except Exception:  # noqa: BLE001 - a failed FMU may refuse; we free it anyway
            pass
        self.api.free_instance(self)
        self.file.live -= 1

    def __enter__(self) -> FmuInstance:
        return self

    def __exit__(self, *exc) -> None:
        self.free()
