"""The one slave class behind every quadtrack Python FMU, of either FMI version: it only moves
values between FMI variables and a model object of ``plant/`` or ``controllers/``.

This module knows no FMI library: ``fmi2.py`` puts it in front of pythonfmu's ``Fmi2Slave``
(FMI 2.0), ``fmi3.py`` in front of pythonfmu3's ``Fmi3Slave`` (FMI 3.0); each supplies the
version's names (:class:`Fmi`), status codes and variable objects, and maps its getters and
setters onto the ones here. The semantics are the same for both (docs/fmus.md); below in FMI 2.0
names (FMI 3.0: fmi3GetFloat64 for fmi2GetReal, StepMode for StepComplete, the start time with
fmi3EnterInitializationMode instead of fmi2SetupExperiment, ...):

* The FMI 2.0 Co-Simulation call sequence is enforced: Instantiated -> (fmi2SetupExperiment)
  -> InitializationMode (fmi2EnterInitializationMode) -> StepComplete
  (fmi2ExitInitializationMode; fmi2DoStep keeps it there) -> Terminated (fmi2Terminate); Error
  after any refused call or model failure; fmi2Reset from any state gives Instantiated
  (pythonfmu constructs a new slave). A call outside its states, or a write the variable does
  not allow, changes nothing, logs one line at fmi2Error (block, instance, call, state) and
  puts the instance in Error: it refuses to step until fmi2Reset.
* Parameters are checked when set (fmi2Error with the parameter, value and bound in the log);
  relations between them when the model is built, at the latest at exit of initialization.
  Fixed parameters can be set before fmi2ExitInitializationMode only; tunable ones also between
  steps, where the model is rebuilt from the new values and keeps its whole state.
* Outputs are valid at every communication point, including t0 after initialization. For a
  feedthrough block (a controller) they are computed lazily from the current inputs when read
  (the model's ``outputs(t, u)`` is pure, contract/protocol.py, so reading never changes it).
* ``doStep(t, h)`` is the model's ``advance(t, u, h)``: [t, t+h] with the inputs held. A note
  it returns (a controller that cannot start yet, e.g. at ρ = 0) is logged at fmi2Warning.
* A NaN/inf input or a model error is logged with status fmi2Error (block, instance, time,
  variable and value) and the instance goes to Error. A state that leaves the model's domain
  answers fmi2Discard and keeps the state as it was before the step, so a master may retry with
  a smaller step.
* Nothing here raises into pythonfmu: pythonfmu 0.7.0 (and pythonfmu3) turn any Python
  exception into fmi2Fatal and free the Python object, after which the instance is unusable. A
  ``doStep`` that returns False is the one non-OK status it can return (fmi2Discard); every
  other refusal is the fmi2Error log line, which the quadtrack front (fmus/shim/) turns into
  the call's status.
* get/set FMU state covers the model's whole internal state and the call-sequence state;
  a serialized state that does not decode is refused by fmi2SetFMUstate, never by a raise.
* A careless host's arguments are refused like any call (logged, Error): the C front
  (fmus/shim/) checks handles, value references, types and arrays before pythonfmu sees them
  and passes its refusal here (:data:`FRONT_VR`); the slave checks what needs its state, a
  step's communication point and size and fmi2SetupExperiment's times.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

from ..contract.variables import DivergenceError, InputError, ParameterError
from . import states
from .states import ERROR, INSTANTIATED, TERMINATED

_STATE_VERSION = 2

# The call sequence is fmus/states.py's table (the twins' glue is generated from it); the
# slave is a Co-Simulation instance, so its states are the table's first five.
INITIALIZATION, STEP_COMPLETE = states.INITIALIZATION, states.STEP
STATE_NAMES = states.NAMES[2][:len(states.CO_SIMULATION)]
_GET = states.allowed_in("GetValues")
_SET_INPUT = states.allowed_in("SetValues")
_SET_FIXED = states.allowed_in("SetFixedParameter")
_ANY_BUT_TERMINATED = states.allowed_in("GetFMUState")
_PARAM, _CALCULATED, _INPUT, _OUTPUT, _INDEPENDENT = range(5)
_ROLE_NAMES = ("a parameter", "a calculated parameter", "an input", "an output",
               "the independent variable")
ROLES = ("parameter", "calculated", "input", "output", "independent")
#: The value reference on which the FMI fronts (fmus/shim/) hand the slave the refusals they
#: make themselves, as one fmi2SetString (fmi3SetString): no variable has it, and the fronts
#: refuse every String access of a host. fmus/build.py writes it into the fronts' header.
#: (Below 2**31: pythonfmu 0.7.0 and pythonfmu3 pass value references to Python as C ints.)
FRONT_VR = 0x7FFFFFFF


@dataclass(frozen=True)
class Fmi:
    """What one FMI version calls the functions and states the slave names in its log lines
    (the only thing about a version the generic slave knows)."""

    prefix: str  #: "fmi2"
    version: int  #: 2
    get_real: str  #: the call that gets floating-point values, "fmi2GetReal"
    set_real: str
    get_integer: str
    set_integer: str
    get_state: str  #: "fmi2GetFMUstate"
    set_state: str

    @property
    def states(self) -> tuple[str, ...]:
        """The names of INSTANTIATED ... ERROR."""
        return states.NAMES[self.version][:len(states.CO_SIMULATION)]

    def call(self, name: str) -> str:
        """The full name of the call ``name`` (``DoStep`` -> ``fmi2DoStep``)."""
        return self.prefix + name


FMI2 = Fmi("fmi2", 2, "fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2SetInteger",
           "fmi2GetFMUstate", "fmi2SetFMUstate")
# FMI 3.0 names the state after a step Step Mode (there is no fmi3SetupExperiment: the start
# time comes with fmi3EnterInitializationMode)
FMI3 = Fmi("fmi3", 3, "fmi3GetFloat64", "fmi3SetFloat64", "fmi3GetInt32", "fmi3SetInt32",
           "fmi3GetFMUState", "fmi3SetFMUState")


def experiment_problem(start: float, stop: float | None, tolerance: float | None) -> str | None:
    """Why fmi2SetupExperiment (FMI 3.0: fmi3EnterInitializationMode) cannot take these start
    and stop times (s, stop None if not defined) and tolerance (None if not defined), or None.
    The twins' glue checks the same, in this order."""
    if not math.isfinite(start):
        return f"start time {start!r} is not finite"
    if stop is not None and not math.isfinite(stop):
        return f"stop time {stop!r} is not finite"
    if stop is not None and stop < start:
        return f"stop time {stop!r} is before the start time {start!r}"
    if tolerance is not None and not (tolerance >= 0.0 and math.isfinite(tolerance)):
        return f"tolerance {tolerance!r} is not a finite number >= 0"
    return None


class BlockSlave:
    """Generic slave, of no FMI version: a mixin in front of the FMI library's slave class
    (``fmi2.Fmi2BlockSlave``: pythonfmu's ``Fmi2Slave``; ``fmi3.Fmi3BlockSlave``: pythonfmu3's
    ``Fmi3Slave``), which supplies ``fmi`` (the version's names), ``Status`` (its status enum),
    ``variable`` (its variable objects) and the setters and getters by its names. Subclasses
    set ``block`` (quadtrack.contract.variables.Block) and ``model_class`` (a
    :class:`quadtrack.contract.protocol.Model`); how the slave treats the block follows from
    ``block.direct_feedthrough`` alone."""

    block = None
    model_class = None
    fmi = FMI2
    Status = None  #: the FMI library's status enum (``ok`` ... ``fatal``)
    description = None
    author = "quadtrack"
    license = "MIT"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        b = self.block
        self.description = b.description
        self._vr = {}  # name -> value reference
        self._real = []  # current Real values, indexed by value reference
        self._int_vr = set()
        self._param_by_vr = {}
        self._role = []  # role of each value reference (_PARAM, _CALCULATED, ...)
        self._in_vr = []
        self._out_vr = []
        for p in b.parameters:
            self._add(p.name, p.default, "parameter", p, p.kind == "Integer")
        for s, _ in b.calculated:
            self._add(s.name, 0.0, "calculated", None, False)
        for s in b.inputs:
            self._in_vr.append(self._add(s.name, s.start, "input", None, False))
        for s in b.outputs:
            self._out_vr.append(self._add(s.name, 0.0, "output", None, False))
        self._add_extra()
        self._out_slice = (self._out_vr[0], self._out_vr[-1] + 1) if self._out_vr else (0, 0)
        self._in_slice = (self._in_vr[0], self._in_vr[-1] + 1) if self._in_vr else (0, 0)
        self.feedthrough = b.direct_feedthrough
        self.model = None
        self.time = 0.0
        self.start_time = 0.0
        self.stepped = False
        self.cache_valid = False
        self.failed = None  # the first error's log line, once in Error
        self.outputs_stale = False
        self._phase = INSTANTIATED
        self._refresh_outputs(quiet=True)

    # -- registration ------------------------------------------------------------------------
    def _add(self, name, start, role, param, integer):
        # Values live in self._real (the getters and setters are overridden), so the FMI
        # library's variables carry no getter/setter of their own.
        vr = len(self._real)
        self._real.append(float(start))
        self._vr[name] = vr
        self._role.append(ROLES.index(role))
        if role == "parameter":
            self._param_by_vr[vr] = param
            if integer:
                self._int_vr.add(vr)
            variability = "tunable" if param.tunable else "fixed"
        elif role == "calculated":
            # derived from tunable parameters it follows them (APF&PC's b from k, c, rho_d)
            any_tunable = any(p.tunable for p in self.block.parameters)
            variability = "tunable" if any_tunable else "fixed"
        else:
            variability = "continuous"
        var = self.variable(name, role, variability, integer,
                            param.description if param is not None else None)
        self.register_variable(var, nested=False)
        if var.value_reference != vr:
            raise RuntimeError(f"{name}: value reference {var.value_reference} != {vr}")
        return vr

    def _add_extra(self):
        """Variables a version adds after the block's own (FMI 3.0: ``time``)."""

    def variable(self, name, role, variability, integer, description):
        """The FMI library's variable object for ``name`` (role and variability as words)."""
        raise NotImplementedError

    # -- logging and the call sequence ------------------------------------------------------
    def _error(self, text: str) -> None:
        """Log ``text`` at Error and put the instance in Error (first error kept)."""
        self.log(text, self.Status.error)
        self._phase = ERROR
        if self.failed is None:
            self.failed = text

    def _fail(self, msg) -> None:
        """A model failure at self.time: logged with the time, the instance goes to Error."""
        self._error(f"{self.block.name} '{self.instance_name}' at t={self.time:.9g} s: {msg}")

    def _refuse(self, msg) -> None:
        """A refused call or write: nothing was changed; logged, the instance goes to Error."""
        self._error(f"{self.block.name} '{self.instance_name}': {msg}")

    def _allowed(self, call: str, allowed: frozenset[int]) -> bool:
        """True if ``call`` may be made in the current state, else refuse it (logged)."""
        phase = self._phase
        if phase in allowed:
            return True
        self._refuse(states.REFUSAL.format(call=call, state=self.fmi.states[phase],
                                           hint=states.hint(phase, allowed, self.fmi.version)))
        return False

    def _may(self, call: str) -> bool:
        """:meth:`_allowed` for the call ``call`` of the state table (``"DoStep"``)."""
        return self._allowed(self.fmi.call(call), states.allowed_in(call))

    def _made(self, call: str) -> None:
        """The call ``call`` of the state table was made: into the state it leads to."""
        self._phase = states.CALLS[call].leads_to(self._phase)

    # -- setters (FMI -> model) --------------------------------------------------------------
    def set_real(self, vrs, values):
        if vrs == self._in_vr and self._phase < TERMINATED:  # the master's batched inputs
            a, b = self._in_slice
            self._real[a:b] = values
            self.cache_valid = False
            return
        self._set(vrs, values, self.fmi.set_real)

    def set_integer(self, vrs, values):
        for vr in vrs:
            if vr not in self._int_vr:
                self._refuse(f"{self.fmi.set_integer}: value reference {vr} is not an Integer "
                             "parameter")
                return
        self._set(vrs, values, self.fmi.set_integer)

    def _set(self, vrs, values, call) -> None:
        """Check every write of one set call against the state, the variable and its range;
        apply all of them or none."""
        if not self._allowed(call, _SET_INPUT):
            return
        phase, role, n = self._phase, self._role, len(self._role)
        params, inputs = {}, []
        for vr, v in zip(vrs, values):  # noqa: B905 - pythonfmu passes equal lengths
            r = role[vr] if 0 <= vr < n else None
            if r == _INPUT:
                inputs.append((vr, v))
                continue
            if r != _PARAM:
                what = (f"value reference {vr} does not exist" if r is None else
                        f"{self._name_of(vr)} is {_ROLE_NAMES[r]}")
                self._refuse(f"{call}: {what}; it cannot be set")
                return
            p = self._param_by_vr[vr]
            if phase not in _SET_FIXED and not p.tunable:
                self._refuse(states.FIXED_WORDS.format(name=p.name, fmi=self.fmi.prefix))
                return
            try:
                params[vr] = p.check(v)
            except ParameterError as exc:
                self._fail(f"{exc}; the value was not applied")
                return
        if params:
            if phase == STEP_COMPLETE:
                if not self._retune(params):
                    return
            else:
                for vr, v in params.items():
                    self._real[vr] = float(v)
                self.model = None  # built from the new values when next needed
                self.outputs_stale = True
        for vr, v in inputs:
            self._real[vr] = v
        self.cache_valid = False

    def set_string(self, vrs, values):
        if len(vrs) == 1 and vrs[0] == FRONT_VR:  # a refusal of the front (fmus/shim/)
            self._refuse(str(values[0]))
            return
        # only without the front (an FMU built without a C compiler)
        self._refuse(f"{self.fmi.call('SetString')}: the FMU has no String variables")

    def _name_of(self, vr) -> str:
        """The variable name of value reference ``vr``."""
        return next(name for name, r in self._vr.items() if r == vr)

    def _retune(self, params) -> bool:
        """Tunable parameters changed between steps: a model built from the new values takes
        over the old model's whole state. False (logged, nothing changed) if the values do not
        give a model together."""
        real = list(self._real)
        for vr, v in params.items():
            real[vr] = float(v)
        built = self._build(real)
        if built is None:
            return False
        model, calculated = built
        old = self.model
        if old is not None:
            model.set_state(old.get_state())
        self._real = real
        self._commit(model, calculated)
        self.outputs_stale = True
        return True

    # -- getters (model -> FMI) --------------------------------------------------------------
    def get_real(self, vrs):
        batched = vrs == self._out_vr  # a host's batched outputs (the master's): one slice
        if not batched and self._unknown(vrs, self.fmi.get_real):
            return [0.0] * len(vrs)
        phase = self._phase
        if phase == INSTANTIATED:
            self._allowed(self.fmi.get_real, _GET)
        elif phase < TERMINATED and (self.outputs_stale or
                                     (not self.cache_valid and self.feedthrough)):
            self._refresh_outputs()
        if batched:
            a, b = self._out_slice
            return self._real[a:b]
        real = self._real
        return [real[vr] for vr in vrs]

    def get_integer(self, vrs):
        if self._unknown(vrs, self.fmi.get_integer):
            return [0] * len(vrs)
        if self._phase == INSTANTIATED:
            self._allowed(self.fmi.get_integer, _GET)
        return [int(self._real[vr]) for vr in vrs]

    def _unknown(self, vrs, call) -> bool:
        """True (refused, logged) if a value reference of ``vrs`` does not exist: an index
        error here would be the library's fmi2Fatal (the native twins answer the same)."""
        n = len(self._real)
        for vr in vrs:
            if not 0 <= vr < n:
                # pythonfmu3 passes value references as C ints: show the unsigned one asked for
                self._refuse(f"{call}: value reference {vr & 0xFFFFFFFF} does not exist")
                return True
        return False

    # -- model plumbing ----------------------------------------------------------------------
    def _params(self, real=None):
        real = self._real if real is None else real
        return {p.name: real[self._vr[p.name]] for p in self.block.parameters}

    def _build(self, real=None):
        """(model, calculated parameter values) from the parameter values in ``real`` (default
        the current ones), or None (logged) if they are invalid together."""
        try:
            model = self.model_class(**self._params(real))
            calculated = [float(fn(model.params)) for _, fn in self.block.calculated]
        except ParameterError as exc:
            self._fail(f"{exc}; the value was not applied" if real is not None else str(exc))
            return None
        except (ArithmeticError, ValueError) as exc:  # e.g. exp() overflow in APF&PC's b
            self._fail(f"the parameters give no usable model ({type(exc).__name__}: {exc})")
            return None
        return model, calculated

    def _commit(self, model, calculated) -> None:
        self.model = model
        for (s, _), v in zip(self.block.calculated, calculated, strict=True):
            self._real[self._vr[s.name]] = v

    def _ensure_model(self):
        """The model built from the current parameter values, or None (logged) if they are
        invalid together."""
        if self.model is None:
            built = self._build()
            if built is None:
                return None
            self._commit(*built)
        return self.model

    def _inputs(self):
        a, b = self._in_slice
        return self._real[a:b]

    def _store(self, y) -> bool:
        """Copy finite outputs into the variables; log and refuse non-finite ones."""
        if not math.isfinite(sum(y)):  # one test on the happy path
            names = [n for n, q in zip(self.block.output_names, y, strict=True)
                     if not math.isfinite(q)]
            if names:  # (a finite sum overflow alone is fine)
                self._fail(f"outputs {', '.join(names)} are not finite; kept the last values")
                return False
        a, b = self._out_slice
        self._real[a:b] = y
        return True

    def _refresh_outputs(self, quiet=False):
        """Compute the outputs at self.time from the current inputs (``outputs(t, u)`` is
        pure: the model's state does not change)."""
        model = self.model or self._ensure_model()
        if model is None:
            return
        self.outputs_stale = False
        try:
            y = model.outputs(self.time, self._inputs())
        except (InputError, DivergenceError, ZeroDivisionError, OverflowError, ValueError) as exc:
            if quiet or not self.stepped:
                # Inputs not propagated yet (an importer may read outputs before it sets any):
                # keep the last outputs and say nothing now; the first doStep computes them
                # for real and reports a failure then. (Silence also matters: fmpy 0.3.32's
                # container hands its components a logger that crashes if used at this point.)
                return
            self._fail(str(exc))
            return
        if self._store(y):
            self.cache_valid = True

    # -- FMI calls ---------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        if not self._may("SetupExperiment"):
            return
        why = experiment_problem(start_time, stop_time, tolerance)
        if why is not None:
            self._refuse(f"{self.fmi.call('SetupExperiment')}: {why}")
            return
        self.start_time = self.time = float(start_time)

    def enter_initialization_mode(self):
        # no model check here: relations may still be repaired during initialization
        if self._may("EnterInitializationMode"):
            self._made("EnterInitializationMode")

    def exit_initialization_mode(self):
        if not self._may("ExitInitializationMode"):
            return
        if self._ensure_model() is None:
            return  # logged; in Error
        self._refresh_outputs()
        if self._phase == INITIALIZATION:  # still (a model failure put it in Error)
            self._made("ExitInitializationMode")

    def terminate(self):
        if self._may("Terminate"):
            self._made("Terminate")

    def do_step(self, current_time, step_size):
        if self._phase != STEP_COMPLETE:
            self._refuse_step()
            return False
        if not (step_size > 0.0 and math.isfinite(step_size)):
            self._fail(f"communication step size {step_size!r} must be positive and finite")
            return False
        t0 = self.time  # a step starts where the last one ended (to rounding; NaN never does)
        if current_time != t0 and not abs(current_time - t0) <= 1e-9 * step_size + 1e-14 * abs(t0):
            self._refuse(f"{self.fmi.call('DoStep')}: communication point {current_time!r} s "
                         f"is not the FMU's time {t0!r} s (the end of its last step)")
            return False
        model = self.model or self._ensure_model()
        if model is None:
            return False  # logged; in Error
        u = self._inputs()
        try:
            if self.feedthrough and not self.cache_valid:
                # the outputs this step holds: computed (and checked) now if nobody read them
                if not self._store(model.outputs(current_time, u)):
                    return False
            note = model.advance(current_time, u, step_size)
            if not self.feedthrough:  # state (and time) only: known right after the step
                y = model.outputs(current_time + step_size, u)  # e.g. sin(inf): ValueError
        except DivergenceError as exc:
            self.log(f"{self.block.name} '{self.instance_name}' step t={current_time:.9g} s, "
                     f"h={step_size:.3g} s discarded: {exc}", self.Status.discard)
            return False
        except (InputError, ZeroDivisionError, OverflowError, ValueError) as exc:
            self.time = current_time
            self._fail(str(exc))
            return False
        if note:  # completed, with a warning (a controller that has not started yet)
            self.log(f"{self.block.name} '{self.instance_name}' at t={current_time:.9g} s: "
                     f"{note}", self.Status.warning)
        self.stepped = True
        self.time = current_time + step_size
        self.cache_valid = False
        if not self.feedthrough:
            return self._store(y)
        return True

    def _refuse_step(self) -> None:
        phase = self._phase
        if phase == ERROR:
            # one line, and it names the error the instance is stuck on
            step, reset = self.fmi.call("DoStep"), self.fmi.call("Reset")
            self.log(f"{self.block.name} '{self.instance_name}': {step} is not allowed in "
                     f"state Error (no step after the error \"{self.failed}\"; {reset} clears "
                     f"it)", self.Status.error)
        else:
            self._may("DoStep")

    # fmi2Reset (fmi3Reset): pythonfmu 0.7.0 (pythonfmu3 0.3.4) constructs a new instance of this
    # class, which is exactly "back to the state right after instantiation" (Instantiated);
    # nothing to do here.

    # -- FMU state ---------------------------------------------------------------------------
    def _get_fmu_state(self):
        self._allowed(self.fmi.get_state, _ANY_BUT_TERMINATED)  # the state is returned anyway
        model = self.model
        return {"version": _STATE_VERSION, "real": list(self._real), "time": self.time,
                "start_time": self.start_time, "stepped": self.stepped,
                "cache_valid": self.cache_valid, "failed": self.failed, "phase": self._phase,
                "outputs_stale": self.outputs_stale,
                "model": None if model is None else model.get_state()}

    @staticmethod
    def _fmu_state_from_bytes(state):
        """Decode a serialized state; never raises (pythonfmu calls this on the class, so there
        is no instance to log to): bytes that do not decode give ``{"invalid": why}``, which
        fmi2SetFMUstate then refuses."""
        try:
            decoded = json.loads(bytes(state).rstrip(b"\0").decode("utf-8"))
        except (TypeError, ValueError, RecursionError) as exc:  # e.g. JSONDecodeError
            return {"invalid": f"the bytes do not decode ({type(exc).__name__}: {exc})"}
        if not isinstance(decoded, dict):
            return {"invalid": f"the bytes decode to a {type(decoded).__name__}, not an object"}
        return decoded

    def _set_fmu_state(self, state):
        if not self._allowed(self.fmi.set_state, _ANY_BUT_TERMINATED):
            return
        why = self._invalid_state(state)
        if why is None:
            try:
                restored = self._restore(state)
            except (TypeError, ValueError, IndexError, ArithmeticError) as exc:
                restored, why = None, f"{type(exc).__name__}: {exc}"
            if restored is None and why is None:
                why = "its parameter values give no model"
        if why is not None:
            self._refuse(f"{self.fmi.set_state}: not a valid {self.block.name} FMU state of "
                         f"version {_STATE_VERSION} ({why}); nothing was changed")
            return
        self.__dict__.update(restored)

    def _invalid_state(self, state):
        """Why ``state`` is not one of ours (shape and types), or None."""
        if not isinstance(state, dict):
            return f"a {type(state).__name__}"
        if "invalid" in state:
            return str(state["invalid"])
        if state.get("version") != _STATE_VERSION:
            return f"version {state.get('version')!r}"
        real, model = state.get("real"), state.get("model")
        if not isinstance(real, list) or len(real) != len(self._real):
            return f"'real' is not a list of {len(self._real)} numbers"
        if not all(isinstance(v, (int, float)) for v in real):
            return "'real' holds something that is not a number"
        for key in ("time", "start_time"):
            v = state.get(key)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                return f"{key!r} is not a finite number"
        for key in ("stepped", "cache_valid", "outputs_stale"):
            if not isinstance(state.get(key), bool):
                return f"{key!r} is not a boolean"
        if state.get("phase") not in range(len(STATE_NAMES)):
            return "'phase' is not a call-sequence state"
        if not (state.get("failed") is None or isinstance(state.get("failed"), str)):
            return "'failed' is not a text"
        if model is not None and not (isinstance(model, list)
                                      and all(isinstance(v, (int, float)) for v in model)):
            return "'model' is not a list of numbers"
        return None

    def _restore(self, state):
        """The attributes ``state`` restores, or None if its parameters give no model; checks
        the model state's length. Changes nothing itself."""
        real = [float(v) for v in state["real"]]
        model = None
        if state["model"] is not None or state["phase"] in states.BUILT:
            try:
                built = self.model_class(**self._params(real))
                calculated = [float(fn(built.params)) for _, fn in self.block.calculated]
            except (ParameterError, ArithmeticError, ValueError):
                return None
            if state["model"] is not None:
                if len(state["model"]) != len(built.get_state()):
                    raise ValueError(f"'model' has {len(state['model'])} values, not "
                                     f"{len(built.get_state())}")
                built.set_state(state["model"])
            model = built
            for (s, _), v in zip(self.block.calculated, calculated, strict=True):
                real[self._vr[s.name]] = v
        return {"_real": real, "model": model, "time": float(state["time"]),
                "start_time": float(state["start_time"]), "stepped": state["stepped"],
                "cache_valid": state["cache_valid"], "failed": state["failed"],
                "_phase": state["phase"], "outputs_stale": state["outputs_stale"]}
