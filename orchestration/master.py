"""Our co-simulation master over FMI 2.0 Co-Simulation FMUs (fmpy's low-level API).

A :class:`System` is loaded from an SSP file (orchestration/ssp.py) and checked before anything
runs: every FMU file exists and is Co-Simulation, every connection joins an existing output to
an existing input of the same type, no input has two sources, every parameter exists.
:func:`simulate` then runs it at a fixed communication step in the Gauss-Seidel or Jacobi scheme
of orchestration/schedule.py. Values move with one batched fmi2GetReal/fmi2SetReal per FMU and
step through preallocated buffers. An FMU status worse than Warning stops the run with a
:class:`MasterError` that names the FMU, the time and the FMU's own log, and carries the
results recorded up to then.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .fmu import FmuError, FmuFile, FmuInstance, LogBook
from .results import Results
from .schedule import causal_order, check_mode
from .ssp import SystemDesc, SystemFileError, read_ssd


class MasterError(RuntimeError):
    """A run stopped. ``results`` holds what was recorded before the failure (may be None)."""

    def __init__(self, message: str, results: Results | None = None):
        super().__init__(message)
        self.results = results


@dataclass
class Component:
    name: str
    fmu: FmuFile
    parameters: dict = field(default_factory=dict)
    feedthrough: bool = False
    inputs: list = field(default_factory=list)   # [(input name, source component, source output)]
    outputs: list = field(default_factory=list)  # every output name, in modelDescription order


class System:
    """A validated system: components, wiring and parameter values. Raises SystemFileError."""

    def __init__(self, desc: SystemDesc):
        self.desc = desc
        self.name = desc.name
        self.components: dict[str, Component] = {}
        files: dict[Path, FmuFile] = {}
        for c in desc.components:
            try:
                f = files.get(c.source) or FmuFile(c.source)
            except FmuError as exc:
                raise SystemFileError(f"{desc.path}: component {c.name}: {exc}") from exc
            files[c.source] = f
            comp = Component(c.name, f, dict(c.parameters), f.feedthrough())
            comp.outputs = [v.name for v in f.md.modelVariables if v.causality == "output"]
            for p, value in c.parameters.items():
                v = f.variables.get(p)
                if v is None or v.causality not in ("parameter", "input"):
                    raise SystemFileError(f"{desc.path}: {c.name} has no parameter {p!r}")
                if v.type == "Integer" and float(value) != int(float(value)):
                    raise SystemFileError(f"{desc.path}: {c.name}.{p} is an Integer, got {value!r}")
            self.components[c.name] = comp
        seen = {}
        for se, sc, ee, ec in desc.connections:
            src, dst = self.components[se], self.components[ee]
            vs, vd = src.fmu.variables.get(sc), dst.fmu.variables.get(ec)
            text = f"connection {se}.{sc} -> {ee}.{ec}"
            if vs is None:
                raise SystemFileError(f"{desc.path}: {text}: {se} has no variable {sc!r}")
            if vd is None:
                raise SystemFileError(f"{desc.path}: {text}: {ee} has no variable {ec!r}")
            if vs.type != vd.type or vs.type != "Real":
                raise SystemFileError(f"{desc.path}: {text}: type mismatch {vs.type} -> {vd.type}"
                                      " (only Real signals are connected)")
            if vs.causality != "output":
                raise SystemFileError(f"{desc.path}: {text}: {se}.{sc} has causality "
                                      f"{vs.causality}, not output")
            if vd.causality != "input":
                raise SystemFileError(f"{desc.path}: {text}: {ee}.{ec} has causality "
                                      f"{vd.causality}, not input")
            if (ee, ec) in seen:
                raise SystemFileError(f"{desc.path}: input {ee}.{ec} is connected twice "
                                      f"({seen[(ee, ec)]} and {se}.{sc})")
            seen[(ee, ec)] = f"{se}.{sc}"
            dst.inputs.append((ec, se, sc))
        names = list(self.components)
        edges = [(se, ee) for se, _, ee, _ in desc.connections]
        try:
            self.order = causal_order(names, {n: self.components[n].feedthrough for n in names},
                                      edges)
        except ValueError as exc:
            raise SystemFileError(f"{desc.path}: {exc}") from exc

    @classmethod
    def load(cls, path, parameter_sets=(), start_values=None, fmu_dir=None) -> System:
        """Read ``path`` (.ssd), apply ``parameter_sets`` (.ssv files) and ``start_values``
        (``{"Component.parameter": value}``), and validate. ``fmu_dir``: see read_ssd."""
        desc = read_ssd(path, parameter_sets, fmu_dir)
        desc.apply(start_values or {})
        return cls(desc)

    def output_columns(self) -> list[tuple[str, str, str]]:
        """(column name, component, variable) of every recorded output: the contract name, or
        ``Component.variable`` where two components have an output of the same name."""
        counts = {}
        for c in self.components.values():
            for o in c.outputs:
                counts[o] = counts.get(o, 0) + 1
        return [(o if counts[o] == 1 else f"{c.name}.{o}", c.name, o)
                for n in self.order for c in (self.components[n],) for o in c.outputs]


class _Run:
    """Instantiated FMUs with their buffers; one per simulate() call."""

    def __init__(self, system: System):
        self.system = system
        self.logbook = LogBook()
        self.inst: dict[str, FmuInstance] = {}
        cols = system.output_columns()
        self.columns = cols
        out_index = {(c, v): i for i, (_, c, v) in enumerate(cols)}
        n_out = len(cols)
        self.Y = (ctypes.c_double * n_out)()
        self.Yn = np.frombuffer(self.Y, dtype=np.float64)
        self.io = []  # per component in causal order: (inst, out ptr/vrs, in ptr/vrs, gather idx)
        for name in system.order:
            comp = system.components[name]
            first = out_index[(name, comp.outputs[0])] if comp.outputs else 0
            out_vrs = (ctypes.c_uint * len(comp.outputs))(
                *[comp.fmu.variables[o].valueReference for o in comp.outputs])
            out_ptr = ctypes.cast(ctypes.byref(self.Y, first * 8), ctypes.POINTER(ctypes.c_double))
            in_vrs = (ctypes.c_uint * len(comp.inputs))(
                *[comp.fmu.variables[i].valueReference for i, _, _ in comp.inputs])
            in_buf = (ctypes.c_double * len(comp.inputs))()
            src = np.array([out_index[(s, o)] for _, s, o in comp.inputs], dtype=np.intp)
            self.io.append([name, None, out_vrs, out_ptr, in_vrs, in_buf,
                            np.frombuffer(in_buf, dtype=np.float64) if comp.inputs else None, src])

    def instantiate(self, start_time: float):
        for entry in self.io:
            name = entry[0]
            comp = self.system.components[name]
            inst = FmuInstance(name, comp.fmu, self.logbook)
            inst.feedthrough = comp.feedthrough
            self.inst[name] = inst
            entry[1] = inst
            inst.call("setupExperiment", start_time, None, start_time)
            inst.set_start(comp.parameters)

    def free(self):
        for inst in self.inst.values():
            inst.free()
        self.logbook.close()


class Cosimulation:
    """An instantiated, initialized system that steps at a fixed communication step.

    ``with Cosimulation(system, step, mode) as co: co.run(stop_time)``. Between steps the
    whole system state can be saved with :meth:`snapshot` and brought back with
    :meth:`restore` (every FMU's fmi2GetFMUstate/SetFMUstate): the base of rollback and of
    linearization through FMI. Raises MasterError on any FMU failure.
    """

    def __init__(self, system: System, step: float = 1e-3, mode: str = "gauss-seidel",
                 start_time: float = 0.0):
        if not (step > 0 and math.isfinite(step)):
            raise MasterError(f"step must be a positive number of seconds, got {step!r}")
        self.system, self.step, self.mode = system, step, check_mode(mode)
        self.start_time = start_time
        self.k = 0
        self._run = _Run(system)
        self.columns = ["time", *[c for c, _, _ in self._run.columns]]
        io = self._run.io
        try:
            self._run.instantiate(start_time)
            for e in io:
                e[1].call("enterInitializationMode", start_time)
            _propagate(io, self._run.Yn, start_time, everything=True)
            for e in io:
                e[1].call("exitInitializationMode", start_time)
        except (FmuError, OSError) as exc:
            self._run.free()
            raise MasterError(f"{system.name}: initialization failed: {exc}") from exc
        plan = [(e[1], e[1].c, e[1]._get_real, e[2], len(e[2]), e[3], e[1]._set_real, e[4],
                 len(e[4]), e[5], e[6], e[7], e[1]._do_step, e[1].feedthrough) for e in io]
        self._step_plan = [(p[0], p[1], p[12]) for p in plan]
        if self.mode == "jacobi":
            self._first = [p for p in plan if p[4]]  # read every output
            self._late = [p for p in plan if p[8]]   # then set every input
        else:
            self._first = plan                       # causal order: feedthrough set, then get
            self._late = [p for p in plan if p[8] and not p[13]]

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
            progress=None) -> Results:
        """Step from the current time to ``stop_time`` (s), recording every output each
        ``output_interval`` (s, a multiple of the step; default every step), both ends
        included. ``progress(fraction)`` is called about 100 times."""
        if not (stop_time > self.time and math.isfinite(stop_time)):
            raise MasterError(f"stop time {stop_time!r} must be finite and after {self.time!r}")
        step, t0, k0 = self.step, self.start_time, self.k
        n_steps = int(round((stop_time - self.time) / step))
        every = 1 if output_interval is None else max(1, int(round(output_interval / step)))
        rows = np.empty((n_steps // every + 1, len(self.columns)))
        r = 0
        Yn = self._run.Yn
        jacobi = self.mode == "jacobi"
        first, late, step_plan = self._first, self._late, self._step_plan
        report = max(1, n_steps // 100)
        t = self.time
        try:
            for i in range(n_steps + 1):
                k = k0 + i
                t = t0 + k * step
                for inst, c, get, ovr, no, optr, set_, ivr, ni, ibuf, iview, src, _, ft in first:
                    if ni and ft and not jacobi:
                        iview[:] = Yn[src]
                        status = set_(c, ivr, ni, ibuf)
                        if status > 1:
                            inst.fail("fmi2SetReal", status, t)
                    if no:
                        status = get(c, ovr, no, optr)
                        if status > 1:
                            inst.fail("fmi2GetReal", status, t)
                if i % every == 0:
                    rows[r, 0] = t
                    rows[r, 1:] = Yn
                    r += 1
                    if progress is not None and i % report == 0:
                        progress(i / n_steps)
                if i == n_steps:
                    break
                for inst, c, _, _, _, _, set_, ivr, ni, ibuf, iview, src, _, _ in late:
                    iview[:] = Yn[src]
                    status = set_(c, ivr, ni, ibuf)
                    if status > 1:
                        inst.fail("fmi2SetReal", status, t)
                for inst, c, do_step in step_plan:
                    status = do_step(c, t, step, 1)
                    if status > 1:
                        inst.fail(f"fmi2DoStep({t:.9g}, {step:g})", status, t)
                self.k = k + 1
        except (FmuError, OSError) as exc:
            partial = Results(self.columns, rows[:r], meta={"system": self.system.name})
            raise MasterError(f"{self.system.name}: stopped at t={t:.9g} s: {exc}",
                              partial) from exc
        if progress is not None:
            progress(1.0)
        return Results(self.columns, rows[:r],
                       meta={"system": self.system.name, "step": step, "mode": self.mode,
                             "runner": "master"})

    def snapshot(self):
        """The whole system state at the current communication point (opaque)."""
        states = []
        for name, inst in self._run.inst.items():
            if not inst.file.md.coSimulation.canGetAndSetFMUstate:
                raise MasterError(f"{name} cannot save its state (canGetAndSetFMUstate=false)")
            states.append((inst, inst.slave.getFMUstate()))
        return self.k, states

    def restore(self, snap) -> None:
        """Go back to a :meth:`snapshot` of this run (it can be restored more than once)."""
        k, states = snap
        for inst, st in states:
            inst.slave.setFMUstate(st)
        self.k = k

    def release(self, snap) -> None:
        """Free the FMU states of a snapshot no longer needed."""
        for inst, st in snap[1]:
            inst.slave.freeFMUstate(st)

    def reinitialize(self, parameters: dict | None = None) -> None:
        """Start again from ``start_time`` with new parameter values, reusing the instances.

        Every instance gets fmi2Reset (no new fmi2Instantiate), then setupExperiment, the
        system's own values with ``parameters`` (``{"Component.parameter": value}``) on top,
        and initialization as in ``__init__``. Raises MasterError; after one, close this
        object and build a new one (an instance may be half initialized).
        """
        over: dict[str, dict] = {}
        for key, value in (parameters or {}).items():
            comp, sep, name = key.partition(".")
            if not sep or comp not in self.system.components:
                raise MasterError(f"{self.system.name}: parameter {key!r} names no component "
                                  f"({', '.join(self.system.components)})")
            over.setdefault(comp, {})[name] = value
        io, t0, book = self._run.io, self.start_time, self._run.logbook
        try:
            for e in io:
                inst, comp = e[1], self.system.components[e[0]]
                inst.call("reset", t0)
                book.lines.pop(e[0], None)  # so set_start sees this run's messages only
                inst.call("setupExperiment", t0, None, t0)
                inst.set_start({**comp.parameters, **over.get(e[0], {})})
            for e in io:
                e[1].call("enterInitializationMode", t0)
            _propagate(io, self._run.Yn, t0, everything=True)
            for e in io:
                e[1].call("exitInitializationMode", t0)
        except (FmuError, OSError) as exc:
            raise MasterError(f"{self.system.name}: reinitialization failed: {exc}") from exc
        self.k = 0


def simulate(system: System, stop_time: float, step: float = 1e-3,
             output_interval: float | None = None, mode: str = "gauss-seidel",
             start_time: float = 0.0, progress=None) -> Results:
    """Run ``system`` from ``start_time`` to ``stop_time`` (s) at the fixed communication step
    ``step`` (s) in ``mode`` (``gauss-seidel`` | ``jacobi``), recording every output each
    ``output_interval`` (s, rounded to a multiple of ``step``; default every step).

    ``progress(fraction)`` is called about 100 times. Raises MasterError on any failure.
    """
    if not (stop_time > start_time and math.isfinite(stop_time)):
        raise MasterError(f"stop time {stop_time!r} must be finite and after {start_time!r}")
    with Cosimulation(system, step, mode, start_time) as co:
        return co.run(stop_time, output_interval, progress)


def _propagate(io, Yn, t, everything=False):
    """Causal-order pass at t: feedthrough components take their inputs, then report outputs.
    With ``everything`` (initialization) the other components' inputs are set too."""
    for e in io:
        comp_in = e[7]
        inst = e[1]
        if comp_in.size and (everything or inst.feedthrough):
            e[6][:] = Yn[comp_in]
            inst.set_real(e[4], e[5], t)
        if len(e[2]):
            inst.get_real(e[2], e[3], t)
    if everything:
        for e in io:
            if e[7].size and not e[1].feedthrough:
                e[6][:] = Yn[e[7]]
                e[1].set_real(e[4], e[5], t)
