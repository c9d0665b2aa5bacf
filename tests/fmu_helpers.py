"""Drive the quadtrack FMUs through fmpy's low-level API with their log messages captured.

Not a fixture module: tests import it. Loading an FMU runs its packaged Python code inside the
calling process, so only load FMUs that were built in another process (``fmu_dir`` fixture).

    md = fmpy.read_model_description(unzipdir)
    inst = Instance(unzipdir, md, "plant")         # loads the library, fmi2Instantiate
    inst.initialize(params={"m": 0.6}, inputs=[4.9, 0, ...])
    inst.step(0.0, 1e-3)                            # FMICallException on a non-OK status
    inst.get_outputs(); inst.messages(ERROR)        # values; the fmi2Error log messages
    inst.free()

Logging: fmpy's native logger proxy (``fmpy.logging.addLoggerProxy``, which formats the
variadic message) keeps ONE Python logger per process, the one of the last call; a logger that
is garbage-collected while an FMU still logs crashes the process. So every instance here logs
through the project's one process-wide logger (``quadtrack.orchestration.fmu.log_callbacks``), which
routes each message by the ``componentEnvironment`` of its instance.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import fmpy
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from quadtrack.orchestration.fmu import drop_sink, log_callbacks, to_fmi

OK, WARNING, DISCARD, ERROR, FATAL = range(5)

__all__ = ["DISCARD", "ERROR", "FATAL", "OK", "WARNING", "FMICallException",
           "Instance", "InstantiationError", "LogRecord", "status_of"]


@dataclass(frozen=True)
class LogRecord:
    instance: str
    status: int
    category: str
    message: str


def _text(b) -> str:
    return b.decode("utf-8", "replace") if isinstance(b, bytes) else str(b)


def _sink_into(logs: list[LogRecord]):
    def sink(instance, status, category, message) -> None:
        logs.append(LogRecord(_text(instance), int(status), _text(category), _text(message)))
    return sink


def status_of(call, *args, **kwargs) -> int:
    """The FMI status of ``call(*args)``: 0 if it returned, else the FMICallException's."""
    try:
        call(*args, **kwargs)
    except FMICallException as exc:
        return exc.status
    return OK


class InstantiationError(Exception):
    """fmi2Instantiate returned NULL; ``logs`` holds what the FMU logged while trying."""

    def __init__(self, name: str, logs: list[LogRecord]):
        super().__init__(f"fmi2Instantiate of {name!r} failed: "
                         + " | ".join(r.message for r in logs))
        self.logs = logs


class Instance:
    """One Co-Simulation instance: the FMU2Slave, value references by name, captured logs.

    ``fmu=`` reuses an FMU2Slave whose library is loaded already (another instance's
    ``.fmu``) for one more fmi2Instantiate; free such an instance with ``free(library=False)``.
    """

    def __init__(self, unzipdir, md=None, name: str = "inst", *, fmu: FMU2Slave | None = None,
                 logging_on: bool = True):
        self.md = md if md is not None else fmpy.read_model_description(unzipdir)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.var = {v.name: v for v in self.md.modelVariables}
        by: dict[str, list[str]] = {}
        for v in self.md.modelVariables:
            by.setdefault(v.causality, []).append(v.name)
        self.inputs: list[str] = by.get("input", [])
        self.outputs: list[str] = by.get("output", [])
        self.parameters: list[str] = by.get("parameter", [])
        self.name = name
        self.logs: list[LogRecord] = []
        # the project's one process-wide logger (orchestration/fmu.py), routed to self.logs
        self._cb, self._key = log_callbacks(_sink_into(self.logs))
        self.alive = False
        self.fmu = fmu if fmu is not None else FMU2Slave(
            guid=self.md.guid, unzipDirectory=str(unzipdir),
            modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instanceName = name
        try:
            self.fmu.instantiate(callbacks=self._cb, loggingOn=logging_on)
        except Exception:
            drop_sink(self._key)
            if fmu is None:
                self.fmu.freeLibrary()
            raise InstantiationError(name, self.logs) from None
        self.component = self.fmu.component
        self.alive = True

    # -- values ----------------------------------------------------------------------------------
    def _use(self) -> FMU2Slave:
        self.fmu.component = self.component  # several instances may share one FMU2Slave
        return self.fmu

    def set(self, values: Mapping[str, float]) -> None:
        """Set variables by name, converted by their type as the master does
        (``quadtrack.orchestration.fmu.to_fmi``): one fmi2SetReal / fmi2SetInteger / fmi2SetBoolean
        per type present."""
        by_type: dict[str, tuple[list, list]] = {}
        for n, v in values.items():
            refs, vals = by_type.setdefault(self.var[n].type, ([], []))
            refs.append(self.vr[n])
            vals.append(to_fmi(self.var[n], v))
        fmu = self._use()
        setters = {"Real": fmu.setReal, "Integer": fmu.setInteger, "Boolean": fmu.setBoolean}
        for kind, (refs, vals) in by_type.items():
            setters[kind](refs, vals)

    def set_inputs(self, u: Sequence[float]) -> None:
        if self.inputs:
            self._use().setReal([self.vr[n] for n in self.inputs], [float(x) for x in u])

    def get(self, names: Iterable[str]) -> list[float]:
        names = list(names)
        return self._use().getReal([self.vr[n] for n in names]) if names else []

    def get_int(self, names: Iterable[str]) -> list[int]:
        names = list(names)
        return self._use().getInteger([self.vr[n] for n in names]) if names else []

    def get_outputs(self) -> list[float]:
        return self.get(self.outputs)

    # -- calls -----------------------------------------------------------------------------------
    def initialize(self, params: Mapping[str, float] | None = None,
                   inputs: Sequence[float] | None = None, start: float = 0.0,
                   stop: float | None = None) -> None:
        """setupExperiment, enterInitializationMode, set ``params`` and ``inputs``,
        exitInitializationMode."""
        fmu = self._use()
        fmu.setupExperiment(startTime=start, stopTime=stop)
        fmu.enterInitializationMode()
        if params:
            self.set(params)
        if inputs is not None:
            self.set_inputs(inputs)
        self._use().exitInitializationMode()

    def step(self, t: float, h: float) -> None:
        self._use().doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def reset(self) -> None:
        self._use().reset()

    def get_state(self):
        return self._use().getFMUstate()

    def set_state(self, state) -> None:
        self._use().setFMUstate(state)

    def free_state(self, state) -> None:
        self._use().freeFMUstate(state)

    def serialize(self, state) -> bytes:
        return self._use().serializeFMUstate(state)

    def deserialize(self, blob: bytes):
        return self._use().deSerializeFMUstate(blob)

    def messages(self, status: int | None = None) -> list[str]:
        """The logged messages (of one status)."""
        return [r.message for r in self.logs if status is None or r.status == status]

    @property
    def fatal(self) -> bool:
        return any(r.status == FATAL for r in self.logs)

    def free(self, library: bool = True) -> None:
        """fmi2FreeInstance, and unload the library unless ``library=False``.

        An instance that answered fmi2Fatal is leaked instead: pythonfmu 0.7.0 has released
        its Python objects already and would release them again in fmi2FreeInstance, which
        corrupts the interpreter (a crash at the next garbage collection)."""
        if self.alive:
            self.alive = False
            fmu = self._use()
            if not self.fatal:
                fmu.fmi2FreeInstance(self.component)
                if library:
                    fmu.freeLibrary()
            fmu.component = None
            drop_sink(self._key)

    def __enter__(self) -> Instance:
        return self

    def __exit__(self, *exc) -> None:
        self.free()
