"""Our co-simulation master over FMI 2.0 and FMI 3.0 Co-Simulation FMUs, in any mix (fmpy's
low-level API, through the one driver :class:`~quadtrack.orchestration.fmi.FmuInstance`, which
gives an FMI 3.0 FMU's fmi3GetFloat64/fmi3SetFloat64/fmi3DoStep the argument lists of FMI 2.0's
calls named below).

:func:`simulate` runs a :class:`~.system.System` at a fixed communication step in the
Gauss-Seidel or Jacobi scheme of :mod:`.schedule`, on the one time grid of :mod:`.grid`. Values
move with one batched fmi2GetReal/fmi2SetReal per FMU and step through preallocated buffers. A
step answered with fmi2Discard is retried from a checkpoint with halved steps
(:meth:`Cosimulation._retry`); any other status worse than Warning, or an error logged during
initialization, stops the run with a :class:`~.errors.MasterError` that names the FMU, the time
and the FMU's own log, and carries the results recorded up to then. A signal (SIGINT,
SIGTERM, SIGHUP: Ctrl-C, a notebook's stop button) stops it between two steps, never inside an
FMU, with its instances freed (:func:`~.stop.stop_on_signals`, around every run;
:class:`~.errors.Interrupted`).
Bad input and what the user sees: docs/fmus.md.
"""

from __future__ import annotations

import bisect
import ctypes
import logging
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from quadtrack.contract.errors import RunError
from quadtrack.orchestration.fmi import FmuError, FmuInstance, LogBook

from . import clocked, kernel
from .errors import GridError, Interrupted, MasterError
from .grid import check_record_size, time_grid
from .results import Results
from .schedule import check_mode, is_active
from .stop import StopRequest, stop_on_signals
from .system import System
from .validate import DEFAULT_LIMITS, Limits, check_run

_log = logging.getLogger("quadtrack.master")

MAX_RETRIES = 4
"""Default number of retries of a step answered with fmi2Discard (h/2, h/4, h/8, h/16)."""

CHECKPOINT_EVERY = 100
"""Steps between two checkpoints of the whole system while a Discard can be retried: the cost
of one checkpoint (every FMU's fmi2GetFMUstate) spread over this many steps, against at most
this many steps replayed per retry."""


class _Stopped(RunError):
    """A stop request seen inside a Discard retry (caught by :meth:`Cosimulation.run`)."""


class Call(NamedTuple):
    """One FMI call of the exchange, flattened from a :class:`Port` for the inner loop:
    ``fn(c, vrs, n, buf)`` (a raw fmi2GetReal or fmi2SetReal). A set first gathers its values
    from the output vector at ``src`` into ``view``, the numpy view of ``buf``; a read has
    ``src`` None and ``buf`` pointing into the output vector itself."""

    fn: object
    c: object
    vrs: object
    n: int
    buf: object
    src: np.ndarray | None
    view: np.ndarray | None
    inst: FmuInstance
    what: str
    every: int = 1  #: made at the base steps k with k % every == 0 only (its rate)


class Step(NamedTuple):
    """A component's fmi2DoStep for the inner loop: ``fn(c, t, h, 1)``; ``inst`` answers for
    a failed status."""

    fn: object
    c: object
    inst: FmuInstance
    every: int = 1  #: steps over every * h at the base steps k with k % every == 0 only


def _call_all(calls, Yn: np.ndarray, t: float) -> None:
    """Make ``calls`` (:class:`Call`) in order at t; FmuError etc. on a status worse than
    Warning (:meth:`FmuInstance.check`). The only place the exchange's statuses are tested."""
    for fn, c, vrs, n, buf, src, view, inst, what, _ in calls:
        if src is not None:
            view[:] = Yn[src]
        status = fn(c, vrs, n, buf)
        if status > 1:
            inst.check(status, what, t)


class Port:
    """One component's place in the loop: its instance and buffers.

    ``out_vrs``/``n_out``/``out_ptr``: its outputs, read with one fmi2GetReal straight into
    their columns of the system's output vector; ``in_vrs``/``n_in``/``in_buf``/``in_view``:
    its connected inputs, gathered from the output vector at ``sources`` and set with one
    fmi2SetReal. After :meth:`attach`, ``get`` and ``set`` are those two calls as
    :class:`Call` records (None when it has no output / no connected input) and ``step`` its
    :class:`Step`, made at the base steps its rate multiple ``every`` divides.
    """

    __slots__ = ("name", "inst", "feedthrough", "out_vrs", "n_out", "out_ptr", "in_vrs",
                 "n_in", "in_buf", "in_view", "sources", "get", "set", "step", "every")

    def __init__(self, name, out_vrs, out_ptr, in_vrs, sources):
        self.name, self.inst = name, None
        self.out_vrs, self.n_out, self.out_ptr = out_vrs, len(out_vrs), out_ptr
        self.in_vrs, self.n_in, self.sources = in_vrs, len(in_vrs), sources
        self.in_buf = (ctypes.c_double * self.n_in)()
        self.in_view = np.frombuffer(self.in_buf, dtype=np.float64) if self.n_in else None
        self.get = self.set = self.step = None

    def attach(self, inst: FmuInstance, every: int = 1) -> None:
        """Make its :class:`Call` and :class:`Step` records from the instance's component
        pointer and raw calls (the instance owns them); ``every``: its rate multiple."""
        self.inst, self.feedthrough, self.every = inst, inst.feedthrough, every
        get_real, set_real, do_step = inst.raw
        if self.n_out:
            self.get = Call(get_real, inst.c, self.out_vrs, self.n_out, self.out_ptr, None,
                            None, inst, inst.raw_names[0], every)
        if self.n_in:
            self.set = Call(set_real, inst.c, self.in_vrs, self.n_in, self.in_buf,
                            self.sources, self.in_view, inst, inst.raw_names[1], every)
        self.step = Step(do_step, inst.c, inst, every)


class _Run:
    """Instantiated FMUs with their ports (buffers); one per Cosimulation."""

    def __init__(self, system: System, echo_level: int | None = None, fmi_logger=None):
        self.system = system
        self.logbook = LogBook(echo_level=echo_level)
        self.fmi_logger = fmi_logger
        # fmi2Instantiate's loggingOn is *debug* logging (FMI 2.0, 2.1.5): errors are logged
        # without it. On only when every message is wanted: fmpy's container, for one, then
        # logs each internal FMI call (20 s of the native container: 21x slower, measured)
        self.logging_on = echo_level == 0
        self.inst: dict[str, FmuInstance] = {}
        # the components out of initialization (StepComplete, or Error after it): fmi2Terminate
        # is theirs alone; the others are freed as they are (terminating one still in
        # Instantiated or InitializationMode is refused, and its refusal would blame an FMU
        # that did nothing wrong)
        self.initialized: set[str] = set()
        cols = system.output_columns()
        self.columns = cols
        out_index = {(c, v): i for i, (_, c, v) in enumerate(cols)}
        self.Y = (ctypes.c_double * len(cols))()
        self.Yn = np.frombuffer(self.Y, dtype=np.float64)
        self.ports: list[Port] = []  # in causal order
        for name in system.order:
            comp = system.components[name]
            first = out_index[(name, comp.outputs[0])] if comp.outputs else 0
            var = comp.fmu.variables
            out_vrs = (ctypes.c_uint * len(comp.outputs))(
                *[var[o].valueReference for o in comp.outputs])
            out_ptr = ctypes.cast(ctypes.byref(self.Y, first * 8), ctypes.POINTER(ctypes.c_double))
            in_vrs = (ctypes.c_uint * len(comp.inputs))(
                *[var[i].valueReference for i, _, _ in comp.inputs])
            src = np.array([out_index[(s, o)] for _, s, o in comp.inputs], dtype=np.intp)
            self.ports.append(Port(name, out_vrs, out_ptr, in_vrs, src))

    def instantiate(self, multiples: dict[str, int] | None = None):
        """fmi2Instantiate every component, in causal order; ``multiples``: each one's rate
        multiple (default 1)."""
        multiples = multiples or {}
        for port in self.ports:
            comp = self.system.components[port.name]
            inst = FmuInstance(port.name, comp.fmu, self.logbook, fmi_logger=self.fmi_logger,
                               logging_on=self.logging_on)
            self.inst[port.name] = inst
            port.attach(inst, multiples.get(port.name, 1))

    def free(self):
        for name, inst in self.inst.items():
            inst.free(terminate=name in self.initialized)
        self.logbook.close()


KERNEL_STRETCH = 1000
"""The most steps the stepping kernel makes without coming back to Python: a signal's Python
handler (:func:`stop_on_signals`) runs only there when every FMU is native, so a stop request
is seen within this many steps (about 1 ms of native stepping)."""


@dataclass
class _Plan:
    """What one :meth:`Cosimulation.run` does besides stepping: ``n_steps`` steps to
    ``stop_time`` (s), a row each ``every`` steps, ``progress`` each ``report`` steps (at a
    recorded row), the ``stop`` request, ``max_retries`` of a Discard and the steps between
    two checkpoints (``retry``; None: no retry)."""

    stop_time: float
    n_steps: int
    every: int
    report: int
    progress: object
    stop: StopRequest | None
    max_retries: int
    retry: int | None


class _At:
    """Where a run is, for its error: the record ``rows``, ``r`` of them written, at t (s)."""

    __slots__ = ("rows", "r", "t")

    def __init__(self, rows: np.ndarray, t: float):
        self.rows, self.r, self.t = rows, 0, t


class _Snapshot(NamedTuple):
    """A :meth:`Cosimulation.snapshot`: the base step ``k``, ``(instance, FMU state)`` pairs,
    the output vector ``held`` and the rate ``multiples`` it was taken at."""

    k: int
    states: list
    held: np.ndarray
    multiples: dict


def _next_pause(here: int, i: int, next_ck: int, drive: bool, marks: list[int]) -> int:
    """The kernel position (step * PHASES + phase) after ``here`` (in step ``i``) where the
    master has something to do: the top of step ``next_ck`` (a checkpoint; -1: none), the top
    of the next step with an input file (``drive``), the next progress mark of ``marks``
    (sorted), or at most :data:`KERNEL_STRETCH` steps on."""
    until = (i + KERNEL_STRETCH) * kernel.PHASES
    if next_ck >= 0:
        until = min(until, next_ck * kernel.PHASES)
    if drive:
        until = min(until, (i + 1) * kernel.PHASES)
    m = bisect.bisect_right(marks, here)
    if m < len(marks):
        until = min(until, marks[m])
    return until


class Cosimulation:
    """An instantiated, initialized system that steps at a fixed communication step.

    ``with Cosimulation(system, step, mode) as co: co.run(stop_time)``. Between steps the
    whole system state can be saved with :meth:`snapshot` and brought back with
    :meth:`restore` (every FMU's fmi2GetFMUstate/SetFMUstate): the base of rollback and of
    linearization through FMI (orchestration/linearize/), which steps it from outside with
    :meth:`exchange` (unconnected inputs by name, then the exchange of :meth:`run`),
    :meth:`values` and :meth:`advance`. Raises MasterError on any FMU failure.

    Options (all default off): ``outputs``, the column names to record (see
    :meth:`System.columns_for`; default all); ``inputs``, an object whose
    ``setter(instances)`` returns ``apply(t)`` that sets the unconnected inputs it drives at t
    (orchestration/cosim/inputs.py), called in initialization and at the start of every step;
    ``echo_level``, FMU log messages of this status or worse go to stderr as they come (0:
    every message, and the FMUs are instantiated with debug logging on, loggingOn; otherwise
    off, and an FMU logs its warnings and errors only);
    ``fmi_logger(message)``, called with every FMI call the master makes; ``rates``
    (``{component: Hz}``, over the .ssd's rate annotations): a multi-rate system, each such
    component exchanging and stepping at its own rate, a whole multiple of ``step``, its
    outputs held between its steps (:mod:`.schedule`; GridError for a bad rate, before any
    FMU loads). A multi-rate system does not retry a Discard.
    """

    def __init__(self, system: System, step: float = 1e-3, mode: str = "gauss-seidel",
                 start_time: float = 0.0, *, outputs=None, inputs=None,
                 echo_level: int | None = None, fmi_logger=None, rates=None):
        if not (step > 0 and math.isfinite(step)):
            raise GridError(f"step must be a positive number of seconds, got {step!r}")
        self.system, self.step, self.mode = system, step, check_mode(mode)
        self.multiples = system.rate_multiples(step, rates)
        #: the components given a rate (the .ssd's or ``rates``): a clocked one's must agree
        self._rated = set(system.rates()) | set(rates or {})
        self._clocks: dict = {}  # component -> ClockDriver, for the FMUs with clocks
        self._multirate = any(m > 1 for m in self.multiples.values())
        #: the exchange's lists at a base step, by which rate multiples divide it
        self._patterns: dict[tuple, tuple] = {}
        self.start_time = start_time
        self.k = 0
        self._ck = None        # the checkpoint of a run that may retry a Discard
        self._no_retry = None  # why a Discard cannot be retried, if it cannot
        self._stepper = "python"  # what steps the current run: kernel | python
        self._run = _Run(system, echo_level, fmi_logger)
        all_cols = [c for c, _, _ in self._run.columns]
        recorded = all_cols if outputs is None else list(outputs)
        # None: every output, copied as a whole (no gather per recorded step)
        self._record = (None if outputs is None else
                        np.array([all_cols.index(c) for c in recorded], dtype=np.intp))
        self.columns = ["time", *recorded]
        self._drive = None
        ports = self._run.ports
        try:
            self._run.instantiate(self.multiples)
            self._clocks = clocked.attach_drivers(ports)
            if inputs is not None:
                self._drive = inputs.setter(self._run.inst)
            self._initialize()
        except (FmuError, OSError) as exc:
            self._run.free()
            raise MasterError(f"{system.name}: initialization failed: {exc}") from exc
        except GridError:  # a clock's interval the base step cannot serve
            self._run.free()
            raise
        # the exchange as two flat lists of FMI calls (cosim/schedule.py): Gauss-Seidel
        # sets a feedthrough port's inputs just before reading its outputs, in causal order;
        # Jacobi reads everything first. The inputs not set early are set after the record.
        jacobi = self.mode == "jacobi"
        early = [bool(p.set and p.feedthrough and not jacobi) for p in ports]
        self._read_calls = [c for p, e in zip(ports, early, strict=True)
                            for c in ((p.set, p.get) if e else (p.get,)) if c is not None]
        self._set_calls = [p.set for p, e in zip(ports, early, strict=True)
                           if p.set and not e]
        self._steps = [p.step for p in ports]
        self._use_clocks()
        self._periods = sorted({m for m in self.multiples.values() if m > 1})

    def _use_clocks(self) -> None:
        """Put the ticks of the clocked components (:mod:`.clocked`) in their places in the
        exchange's lists and their event-aware steps in the step list."""
        for port in self._run.ports:
            driver = self._clocks.get(port.name)
            if driver is None:
                continue
            put, get, step = clocked.clocked_records(port, driver, self.mode == "jacobi")
            for records, old, new in ((self._read_calls, port.set, put),
                                      (self._read_calls, port.get, get),
                                      (self._set_calls, port.set, put),
                                      (self._steps, port.step, step)):
                if old is not None:  # new None: the call leaves the list
                    records[:] = [new if r is old else r for r in records
                                  if r is not old or new is not None]

    def _calls_at(self, k: int):
        """``(reads, sets, steps)`` at base step ``k``: the whole lists at equal rates; in a
        multi-rate system those of the components whose rate multiple divides k (the rest
        hold their outputs: :mod:`.schedule`). The same filter as kernel.c's."""
        if not self._multirate:
            return self._read_calls, self._set_calls, self._steps
        key = tuple(k % m == 0 for m in self._periods)
        got = self._patterns.get(key)
        if got is None:
            got = tuple([r for r in records if is_active(k, r.every)] for records in
                        (self._read_calls, self._set_calls, self._steps))
            self._patterns[key] = got
        return got

    def rates(self) -> dict[str, float]:
        """``{component: Hz}`` of the components stepping slower than the base step."""
        return {n: 1.0 / (m * self.step) for n, m in self.multiples.items() if m > 1}

    @property
    def time(self) -> float:
        return self.start_time + self.k * self.step

    def __enter__(self) -> Cosimulation:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._run.free()

    def run(self, stop_time: float, output_interval: float | None = None,
            progress=None, *, max_retries: int = MAX_RETRIES,
            stop: StopRequest | None = None, limits: Limits | None = None) -> Results:
        """Step from the current time to ``stop_time`` (s), recording every output each
        ``output_interval`` (s, rounded to a multiple of the step; default every step), both
        ends included; the last row is at ``stop_time`` exactly (see :func:`time_grid`).
        ``progress(fraction)`` is called about 100 times.

        Each communication point t_k: drive the input-file inputs, read the outputs
        (:meth:`_outputs_at`), record them, set the remaining inputs (:meth:`_inputs_at`),
        then fmi2DoStep every FMU over [t_k, t_k + h] (:meth:`_advance`). A step answered
        with fmi2Discard is retried in 2, 4, ... substeps up to ``max_retries`` times (see
        :meth:`_retry`). ``stop`` (default: the process's signals, :mod:`quadtrack.process`):
        when it is set, the run stops between two steps, or between two substeps of a retry,
        with :class:`Interrupted`, holding every row up to the time it stopped at (the loop
        runs inside :func:`~.stop.stop_on_signals`, so that holds in a script or a notebook
        too). ``limits``:
        the record's size limit (:mod:`.validate`). Raises MasterError.

        The steps are made by the compiled stepping kernel (cosim/kernel.c,
        :meth:`_loop_kernel`) where it is built and every call of the exchange is an FMU's
        own C function, else by the Python loop (:meth:`_loop`): the same FMI calls with the
        same values in the same order, so the same records bit for bit. ``meta["stepper"]``
        of the results says which (``kernel`` | ``python``)."""
        with stop_on_signals() as default:  # a signal stops the loop between two steps
            return self._run_loop(stop_time, output_interval, progress, max_retries,
                                  stop if stop is not None else default, limits)

    def _run_loop(self, stop_time, output_interval, progress, max_retries, stop,
                  limits) -> Results:
        n_steps, every, n_rows = time_grid(self.time, stop_time, self.step, output_interval)
        check_record_size(n_rows, len(self.columns),
                          int((limits or DEFAULT_LIMITS)["record-mib"] * 2**20))
        plan = _Plan(stop_time, n_steps, every, max(1, n_steps // 100), progress, stop,
                     max_retries, self._retry_plan(max_retries))
        at = _At(np.empty((n_rows, len(self.columns))), self.time)
        stepper = self._kernel_run(at.rows, plan)
        self._stepper = "python" if stepper is None else "kernel"
        try:
            if stepper is None:
                self._loop(at, plan)
            else:
                self._loop_kernel(stepper, at, plan)
        except (FmuError, OSError) as exc:
            raise MasterError(f"{self.system.name}: stopped at t={at.t:.9g} s: {exc}",
                              self._partial(at.rows[:at.r])) from exc
        finally:
            self._drop_checkpoint()
        if progress is not None:
            progress(1.0)
        meta = {"system": self.system.name, "step": self.step, "mode": self.mode,
                "runner": "master", "stepper": self._stepper}
        if self._multirate:
            meta["rates"] = self.rates()
        return Results(self.columns, at.rows[:at.r], meta=meta)

    def _loop(self, at: _At, plan: _Plan) -> None:
        """The Python loop of :meth:`run`: every step's calls made from Python."""
        step, t0, k0 = self.step, self.start_time, self.k
        n_steps, every, report = plan.n_steps, plan.every, plan.report
        progress, stop, max_retries, retry = plan.progress, plan.stop, plan.max_retries, \
            plan.retry
        rows, r = at.rows, 0
        Yn, rec, drive = self._run.Yn, self._record, self._drive
        read_calls, set_calls, steps = self._read_calls, self._set_calls, self._steps
        multirate = self._multirate
        next_ck = 0 if retry is not None else -1  # the step of the next checkpoint
        t = at.t
        try:
            for i in range(n_steps + 1):
                k = k0 + i
                t = t0 + k * step if i < n_steps else plan.stop_time
                if multirate:
                    read_calls, set_calls, steps = self._calls_at(k)
                if i == next_ck and i < n_steps:
                    self._checkpoint(k)
                    next_ck += retry
                if drive is not None:
                    drive(t)  # input-file hook: unconnected inputs at t, before any output
                _call_all(read_calls, Yn, t)  # the outputs at t (:meth:`_outputs_at`)
                if i % every == 0 or i == n_steps:
                    rows[r, 0] = t
                    rows[r, 1:] = Yn if rec is None else Yn[rec]
                    r += 1
                    if progress is not None and i % report == 0:
                        progress(i / n_steps)
                if i == n_steps:
                    break
                if stop.signum:  # between steps, never inside an FMU call
                    if i % every:  # the row at t, where the run stops, was not recorded yet
                        rows[r, 0] = t
                        rows[r, 1:] = Yn if rec is None else Yn[rec]
                        r += 1
                    signum = stop.acted()
                    raise Interrupted(signum, t, self._partial(rows[:r]))
                _call_all(set_calls, Yn, t)  # the other inputs (:meth:`_inputs_at`)
                bad = self._advance(t, step, steps)
                if bad is not None:
                    inst, status = bad
                    if status == 2 and max_retries > 0:
                        y_t = Yn.copy()  # the outputs at t, for a stop inside the retry
                        try:
                            self._retry(inst, k, t, step, max_retries, stop)
                        except _Stopped:
                            if i % every:
                                rows[r, 0] = t
                                rows[r, 1:] = y_t if rec is None else y_t[rec]
                                r += 1
                            signum = stop.acted()
                            raise Interrupted(signum, t, self._partial(rows[:r])) \
                                from None
                    else:
                        inst.fail(f"{inst.raw_names[2]}({t:.9g}, {step:g})", status, t)
                self.k = k + 1
        finally:
            at.r, at.t = r, t

    # -- the compiled kernel -----------------------------------------------------------------
    def _kernel_run(self, rows: np.ndarray, plan: _Plan):
        """The kernel's run of this exchange into ``rows`` (:class:`kernel.KernelRun`), or
        None for the Python loop: the kernel is not built, or turned off (QUADTRACK_KERNEL=0),
        or a call of the exchange is Python (an FMI call logger, a test's stand-in)."""
        kern = kernel.load()
        if kern is None:
            return None
        tables = kernel.Tables.from_records(self._read_calls, self._set_calls, self._steps)
        if tables is None:
            return None
        return kernel.KernelRun(kern, tables, self._run.Y, rows, t0=self.start_time,
                                h=self.step, stop_time=plan.stop_time, k0=self.k,
                                n=plan.n_steps, every=plan.every, rec=self._record,
                                stop=None if plan.stop is None else plan.stop.flag)

    def _loop_kernel(self, kr, at: _At, plan: _Plan) -> None:
        """:meth:`run` through the kernel ``kr``: it makes the steps' calls and records in C,
        and comes back here at the points of a step where :meth:`_loop` does something
        else: at the top of a step for a checkpoint or an input file, after the record for
        progress, at a status other than OK (a Warning passes; a Discard is retried; anything
        else raises), at a stop request, and at least every :data:`KERNEL_STRETCH` steps."""
        t0, k0, h, n = self.start_time, self.k, self.step, plan.n_steps
        drive, Yn, rec, retry = self._drive, self._run.Yn, self._record, plan.retry
        next_ck = 0 if retry is not None else -1
        marks = [] if plan.progress is None else [
            i * kernel.PHASES + kernel.CHECK for i in range(0, n + 1, plan.report)
            if i % plan.every == 0 or i == n]
        while True:
            i, phase, j = kr.i, kr.phase, kr.j
            self.k = k = k0 + i
            at.t = t = t0 + k * h if i < n else plan.stop_time
            if phase == kernel.READ and j == 0:  # the top of step i, as in _loop
                if i == next_ck and i < n:
                    self._checkpoint(k)
                    next_ck += retry
                if drive is not None:
                    drive(t)
            event = kr.go(_next_pause(i * kernel.PHASES + phase, i, next_ck if next_ck < n
                                      else -1, drive is not None, marks))
            at.r = kr.r
            i, phase, j = kr.i, kr.phase, kr.j
            self.k = k = k0 + i
            at.t = t = t0 + k * h if i < n else plan.stop_time
            if event == kernel.DONE:
                return
            if event == kernel.PAUSE:
                if phase == kernel.CHECK:  # a progress mark: after the row at t
                    plan.progress(i / n)
                continue
            if event == kernel.STOP:
                if i % plan.every:  # the row at t, where the run stops, was not recorded yet
                    kr.add_row(t, Yn if rec is None else Yn[rec])
                    at.r = kr.r
                signum = plan.stop.acted()  # read before: once acted on, it reads 0
                raise Interrupted(signum, t, self._partial(at.rows[:at.r]))
            status = kr.status  # kernel.STATUS: the call at the cursor did not answer OK
            if phase == kernel.STEP:
                inst = self._steps[j].inst
                if status == 1:  # Warning: the step was made; the next FMU's
                    kr.seek(i, phase, j + 1)
                    continue
                if status == 2 and plan.max_retries > 0:
                    y_t = Yn.copy()  # the outputs at t, for a stop inside the retry
                    try:
                        self._retry(inst, k, t, h, plan.max_retries, plan.stop)
                    except _Stopped:
                        if i % plan.every:
                            kr.add_row(t, y_t if rec is None else y_t[rec])
                            at.r = kr.r
                        signum = plan.stop.acted()
                        raise Interrupted(signum, t, self._partial(at.rows[:at.r])) \
                            from None
                else:
                    inst.fail(f"{inst.raw_names[2]}({t:.9g}, {h:g})", status, t)
                self.k = k + 1
                kr.seek(i + 1)
                continue
            call = (self._read_calls if phase == kernel.READ else self._set_calls)[j]
            if status > 1:
                call.inst.check(status, call.what, t)  # raises
            kr.seek(i, phase, j + 1)  # a Warning passes, as in _call_all

    def _partial(self, rows: np.ndarray) -> Results:
        return Results(self.columns, rows, meta={"system": self.system.name, "partial": True,
                                                 "stepper": self._stepper})

    # -- one communication point: the schedule of orchestration/cosim/schedule.py ----------------
    def _outputs_at(self, t: float) -> None:
        """Every output at t (the current step's), in causal order; in Gauss-Seidel a
        feedthrough FMU first takes its inputs from the outputs already read at t. In a
        multi-rate system only the components whose step it is."""
        _call_all(self._calls_at(self.k)[0], self._run.Yn, t)

    def _inputs_at(self, t: float) -> None:
        """The inputs not yet set at t (all of them in Jacobi), from the outputs at t."""
        _call_all(self._calls_at(self.k)[1], self._run.Yn, t)

    def _exchange(self, t: float) -> None:
        """The outputs at t and every input set from them: the same FMU calls in the same
        order as one pass of the loop in :meth:`run` (so a replay repeats it bit for bit)."""
        self._outputs_at(t)
        self._inputs_at(t)

    def _advance(self, t: float, h: float, steps=None):
        """fmi2DoStep(t, h) of every FMU of ``steps`` (default all), each over its rate
        multiple of h (``h * every``, as kernel.c computes it); the instance that did not
        answer OK/Warning and its status, or None."""
        for do_step, c, inst, every in (self._steps if steps is None else steps):
            status = do_step(c, t, h if every == 1 else h * every, 1)
            if status > 1:
                return inst, status
        return None

    # -- stepping from outside: linearization and other analyses ---------------------------
    def exchange(self, inputs: dict | None = None) -> None:
        """At the current time: set ``inputs`` (``{"Component.variable": value}``, unconnected
        inputs), then the exchange of :meth:`run` (read every output, set every connected
        input). Read the outputs with :meth:`values`. Raises MasterError."""
        t = self.time
        try:
            if inputs:
                self.set_inputs(inputs)
            self._exchange(t)
        except (FmuError, OSError) as exc:
            raise MasterError(f"{self.system.name}: exchange at t={t:.9g} s failed: {exc}") \
                from exc

    def advance(self) -> None:
        """fmi2DoStep of every FMU over one communication step from the current time, after
        an :meth:`exchange` (a Discard is not retried here). Raises MasterError, and
        :class:`Interrupted` (with no results) when the process received a stop signal."""
        t = self.time
        stop = StopRequest()
        if stop.signum:
            signum = stop.acted()
            raise Interrupted(signum, t, None)
        try:
            bad = self._advance(t, self.step, self._calls_at(self.k)[2])
            if bad is not None:
                bad[0].fail(f"{bad[0].raw_names[2]}({t:.9g}, {self.step:g})", bad[1], t)
        except (FmuError, OSError) as exc:
            raise MasterError(f"{self.system.name}: step at t={t:.9g} s failed: {exc}") from exc
        self.k += 1

    def set_inputs(self, values: dict) -> None:
        """Set variables by ``Component.variable`` name (FmuError if one is refused)."""
        for key, value in values.items():
            comp, _, var = key.partition(".")
            inst = self._run.inst.get(comp)
            if inst is None:
                raise MasterError(f"{self.system.name}: {key!r} names no component")
            inst.set_values({var: value}, self.time)

    def column_index(self, names) -> np.ndarray:
        """Where the outputs ``names`` (see :meth:`System.columns_for`) are in :meth:`values`."""
        index = {c: i for i, (c, _, _) in enumerate(self._run.columns)}
        return np.array([index[n] for n in self.system.columns_for(names)], dtype=np.intp)

    def values(self) -> np.ndarray:
        """Every output as of the last exchange (read-only view: copy what you keep), in the
        order of :meth:`System.output_columns`."""
        view = self._run.Yn.view()
        view.flags.writeable = False
        return view

    def outputs(self, names=None) -> np.ndarray:
        """The outputs at the current time (``names``, default all), read afresh from the
        FMUs (no input is set). Raises MasterError."""
        try:
            self._outputs_at(self.time)
        except (FmuError, OSError) as exc:
            raise MasterError(f"{self.system.name}: reading outputs failed: {exc}") from exc
        y = self._run.Yn
        return y.copy() if names is None else y[self.column_index(names)]

    # -- Discard: roll back and substep ------------------------------------------------------
    def _retry_plan(self, max_retries: int) -> int | None:
        """Steps between two checkpoints, or None when no retry is possible (max_retries 0, or
        an FMU that cannot save its state: then a Discard ends the run, saying why)."""
        self._no_retry = None
        if max_retries <= 0:
            return None
        if self._multirate:  # its substeps would cut a slower component's own step
            self._no_retry = "a multi-rate system does not retry a Discard"
            return None
        if self._clocks:  # a substep would cut a clock's interval
            self._no_retry = "a system with clocked FMUs does not retry a Discard"
            return None
        for name, inst in self._run.inst.items():
            if not inst.can_save:
                self._no_retry = f"{name} cannot save its state (canGetAndSetFMUstate=false)"
                return None
        return CHECKPOINT_EVERY

    def _checkpoint(self, k: int) -> None:
        """Save the whole system at the top of step k (before its exchange): every FMU's
        state and the inputs each was last given, and free the previous checkpoint."""
        self._drop_checkpoint()
        states = [(p.inst, p.inst.get_state(), None if p.in_view is None else p.in_view.copy())
                  for p in self._run.ports]
        self._ck = (k, states)

    def _drop_checkpoint(self) -> None:
        ck, self._ck = self._ck, None
        if ck is not None:
            for inst, st, _ in ck[1]:
                inst.free_state(st)

    def _retry(self, inst: FmuInstance, k: int, t: float, h: float, max_retries: int,
               stop: StopRequest | None = None) -> None:
        """Step k, [t, t + h], was answered with fmi2Discard by ``inst``. Go back to the last
        checkpoint, replay the steps up to t (deterministic: the same calls with the same
        values), then cover [t, t + h] in 2, 4, ... 2**max_retries substeps, each with the full
        exchange. Returns when a level succeeds; raises FmuError with the last reason when
        none does, and _Stopped when ``stop`` is set between two steps or substeps (a retry
        of many substeps takes long). Only the communication points of the grid are
        recorded."""
        stop = stop if stop is not None else StopRequest()
        what = f"{inst.raw_names[2]}({t:.9g}, {h:g})"
        if self._no_retry is not None or self._ck is None:
            inst.fail(what, 2, t, note=f"no retry: {self._no_retry or 'no checkpoint'}")
        if inst.last_log_is_error():
            inst.fail(what, 2, t, note="no retry: the FMU reported an error, not a step "
                      "too large")
        k_ck, states = self._ck
        failed = inst
        for level in range(1, max_retries + 1):
            n_sub = 2 ** level
            h_sub = h / n_sub
            _log.warning("%s answered Discard to %s; retry %d/%d: %d substeps of %g s",
                         failed.name, what, level, max_retries, n_sub, h_sub)
            # back to the top of step k_ck: states, then the inputs each FMU had been given
            for port, (ck_inst, st, inputs) in zip(self._run.ports, states, strict=True):
                ck_inst.set_state(st, t)
                if inputs is not None:
                    port.in_view[:] = inputs
                    ck_inst.set_real(port.in_vrs, port.in_buf, t)
            for j in range(k_ck, k):
                if stop.signum:
                    raise _Stopped
                tj = self.start_time + j * self.step
                self._exchange(tj)
                bad = self._advance(tj, self.step)
                if bad is not None:
                    bad[0].fail(f"{bad[0].raw_names[2]}({tj:.9g}, {self.step:g}) while "
                                f"replaying to "
                                f"t={t:.9g} s (not deterministic?)", bad[1], tj)
            bad = None
            for m in range(n_sub):
                if stop.signum:
                    raise _Stopped
                ts = t + m * h_sub
                self._exchange(ts)
                bad = self._advance(ts, h_sub)
                if bad is not None:
                    break
            if bad is None:
                _log.warning("retry %d/%d succeeded: [%.9g, %.9g] s in %d substeps", level,
                             max_retries, t, t + h, n_sub)
                return
            failed, status = bad
            if status != 2 or failed.last_log_is_error():
                failed.fail(f"{failed.raw_names[2]}({ts:.9g}, {h_sub:g}) (retry {level})",
                            status, ts)
        failed.fail(what, 2, t, note=f"still Discard after {max_retries} retries, the last "
                    f"with {2 ** max_retries} substeps of {h / 2 ** max_retries:g} s")

    def snapshot(self):
        """The whole system state at the current communication point (opaque): every FMU's
        state, and what the master itself holds between steps in a multi-rate or clocked
        run: the output vector (a slower component's outputs held since its last step, the
        zero-order hold) and the rate multiples, with which the base step k gives each
        slower component's next step (the first k' >= k that its multiple divides)."""
        states = []
        try:
            for inst in self._run.inst.values():
                states.append((inst, inst.get_state(self.time)))
        except FmuError as exc:
            for inst, st in states:
                inst.free_state(st)
            raise MasterError(str(exc)) from exc
        return _Snapshot(self.k, states, self._run.Yn.copy(), dict(self.multiples))

    def restore(self, snap) -> None:
        """Go back to a :meth:`snapshot` of this run (it can be restored more than once):
        the FMU states, the held outputs and the base step, so that every slower component
        steps next where it would have; MasterError for a snapshot of other rates."""
        if snap.multiples != self.multiples:
            raise MasterError(f"{self.system.name}: the snapshot was taken at the rate "
                              f"multiples {snap.multiples}, this run steps at "
                              f"{self.multiples}; restore it in the run that took it")
        for inst, st in snap.states:
            inst.set_state(st, self.start_time + snap.k * self.step)
        self._run.Yn[:] = snap.held  # in place: the kernel and the calls hold its address
        self.k = snap.k

    def release(self, snap) -> None:
        """Free the FMU states of a snapshot no longer needed."""
        for inst, st in snap.states:
            inst.free_state(st)

    def _initialize(self, values: dict[str, dict] | None = None, *, first: bool = True) -> None:
        """The one initialization sequence, of the first run and of :meth:`reinitialize`:
        fmi2SetupExperiment and every component's values (the system's, ``values[component]``
        on top), fmi2EnterInitializationMode, the input file's inputs at the start time, one
        causal pass of the exchange, fmi2ExitInitializationMode, and an error logged during
        it (even with status OK) raised. FmuError/OSError on a failure."""
        ports, t0 = self._run.ports, self.start_time
        values = values or {}
        intervals = clocked.interval_values(self.system, self.multiples, self.step,
                                            self._rated & set(self._clocks))
        for port in ports:
            comp = self.system.components[port.name]
            port.inst.setup(t0, {**comp.parameters, **intervals.get(port.name, {}),
                                 **values.get(port.name, {})})
        for port in ports:
            port.inst.enter_initialization_mode(t0)
        if self._drive is not None:
            self._drive(t0)
        _propagate(ports, self._run.Yn, t0, everything=True)
        self._clock_multiples(t0, first)
        for port in ports:
            port.inst.exit_initialization_mode(t0)
            self._run.initialized.add(port.name)
        clocked.settle_all(self._clocks, t0)
        for port in ports:
            port.inst.check_log("initialization", t0)

    def _clock_multiples(self, t0: float, first: bool) -> None:
        """The clocked components' rate multiples from their clocks' intervals, read in
        Initialization Mode (:func:`.clocked.read_clocks`), into :attr:`multiples` and the
        records of their ports; not ``first`` (a reinitialization, the exchange's lists made):
        FmuError if one changed."""
        if not self._clocks:
            return
        got = clocked.read_clocks(self._clocks, self.multiples, self.step, t0, self._rated)
        moved = [n for n, m in got.items() if m != self.multiples[n]]
        if moved and not first:
            raise FmuError(f"{', '.join(moved)}: a clock's interval changed in a "
                           "reinitialization; start a new Cosimulation for another rate")
        for port in self._run.ports:
            if port.name in got and got[port.name] != port.every:
                port.attach(port.inst, got[port.name])
        self.multiples.update(got)
        self._multirate = any(m > 1 for m in self.multiples.values())

    def reinitialize(self, parameters: dict | None = None) -> None:
        """Start again from ``start_time`` with new parameter values, reusing the instances.

        Every instance gets fmi2Reset (no new fmi2Instantiate) and its log is cleared, then the
        initialization of the first run (:meth:`_initialize`) with the system's own values and
        ``parameters`` (``{"Component.parameter": value}``) on top. Raises MasterError; after
        one, close this object and build a new one (an instance may be half initialized).
        """
        over: dict[str, dict] = {}
        for key, value in (parameters or {}).items():
            comp, sep, name = key.partition(".")
            if not sep or comp not in self.system.components:
                raise MasterError(f"{self.system.name}: parameter {key!r} names no component "
                                  f"({', '.join(self.system.components)})")
            over.setdefault(comp, {})[name] = value
        t0 = self.start_time
        try:
            for port in self._run.ports:
                self._run.initialized.discard(port.name)  # fmi2Reset: Instantiated again
                port.inst.reset(t0)
                self._run.logbook.clear(port.name)  # later checks see this run's messages only
            self._initialize(over, first=False)
        except (FmuError, OSError) as exc:
            raise MasterError(f"{self.system.name}: reinitialization failed: {exc}") from exc
        self.k = 0


def simulate(system: System, stop_time: float, step: float = 1e-3,
             output_interval: float | None = None, mode: str = "gauss-seidel",
             start_time: float = 0.0, progress=None, *, max_retries: int = MAX_RETRIES,
             stop: StopRequest | None = None, limits: Limits | None = None,
             **options) -> Results:
    """Run ``system`` from ``start_time`` to ``stop_time`` (s) at the fixed communication step
    ``step`` (s) in ``mode`` (``gauss-seidel`` | ``jacobi``), recording every output each
    ``output_interval`` (s, rounded to a multiple of ``step``; default every step); both ends
    are recorded and the step must divide the run (:func:`time_grid`).

    ``progress(fraction)`` is called about 100 times. ``max_retries``, ``stop``: see
    :meth:`Cosimulation.run`; ``options`` go to :class:`Cosimulation` (outputs, inputs,
    echo_level, fmi_logger). Raises MasterError (:class:`Interrupted` on a stop request);
    the grid, the step count, the record size and the retry depth are checked before any
    FMU is instantiated, against ``limits`` (:func:`~.validate.check_run`; default: the
    documented limits).
    """
    columns = options.get("outputs") or system.output_columns()
    check_run(f"{system.name}", start_time, stop_time, step, output_interval,
              1 + len(columns), max_retries, limits, interval_hint="output_interval",
              retries_name="max_retries")
    # from the first fmi2Instantiate to the last fmi2FreeInstance: a signal never lands in an
    # FMU's code, and an interrupted run frees its instances before Interrupted goes on
    with stop_on_signals() as default, Cosimulation(system, step, mode, start_time,
                                                    **options) as co:
        return co.run(stop_time, output_interval, progress, max_retries=max_retries,
                      stop=stop if stop is not None else default, limits=limits)


def _propagate(ports, Yn, t, everything=False):
    """Causal-order pass at t: feedthrough components take their inputs, then report outputs.
    With ``everything`` (initialization) the other components' inputs are set too."""
    calls = [c for p in ports
             for c in ((p.set, p.get) if everything or p.feedthrough else (p.get,))]
    if everything:
        calls += [p.set for p in ports if not p.feedthrough]
    _call_all([c for c in calls if c is not None], Yn, t)
