"""The generic slave (:mod:`.runtime`) as an FMI 3.0 Co-Simulation slave of pythonfmu3 0.3.4:
pythonfmu3's variable objects, status enum and the FMI 3.0 names, the independent variable
``time`` FMI 3.0 requires, and the start time, which pythonfmu3 does not pass on.

pythonfmu3 drops the start time of ``fmi3EnterInitializationMode`` (its slave's
``enter_initialization_mode`` takes no arguments), and FMI 3.0 has no ``fmi3SetupExperiment``.
The quadtrack front (fmus/shim/pythonfmu3_shim.c) therefore passes it, with the stop time and
tolerance of the same call (:data:`EXPERIMENT`), right before it forwards
``fmi3EnterInitializationMode``, as one ``fmi3SetFloat64`` of :data:`START_TIME_VR` (a value
reference no FMU declares) per value; the slave checks them as fmi2SetupExperiment's and takes
the start time in Instantiated, and ignores the call elsewhere (the
fmi3EnterInitializationMode that follows is then refused, with its own message). The front
refuses that value reference from the importer, like any value reference the FMU lacks.
"""

from __future__ import annotations

from pythonfmu3 import Float64, Fmi3Causality, Fmi3Slave, Fmi3Status, Fmi3Variability, Int32
from pythonfmu3.enums import Fmi3Initial

from .runtime import FMI3, INSTANTIATED, BlockSlave, experiment_problem

#: the value reference of the front's start-time call (the largest that pythonfmu3 passes
#: on intact: it converts value references to a C int)
START_TIME_VR = 0x7FFFFFFF
#: what the front's start-time call carries, one value each, in this order (a flag is 0 or 1:
#: whether the value after it is defined)
EXPERIMENT = ("startTime", "stopTimeDefined", "stopTime", "toleranceDefined", "tolerance")

_CAUSALITY = {"parameter": Fmi3Causality.parameter,
              "calculated": Fmi3Causality.calculatedParameter,
              "input": Fmi3Causality.input, "output": Fmi3Causality.output,
              "independent": Fmi3Causality.independent}
_INITIAL = {"calculated": Fmi3Initial.calculated, "output": Fmi3Initial.calculated}


class Fmi3BlockSlave(BlockSlave, Fmi3Slave):
    """A block's FMI 3.0 slave: the same value references as its FMI 2.0 slave, and ``time``
    (causality independent) after them."""

    fmi = FMI3
    Status = Fmi3Status

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # pythonfmu3 writes the instance's attributes (its __init__ sets them to None),
        # pythonfmu the class's
        self.author, self.license = BlockSlave.author, BlockSlave.license

    def _add_extra(self):
        self._time_vr = self._add("time", 0.0, "independent", None, False)

    def variable(self, name, role, variability, integer, description):
        kwargs = {"causality": _CAUSALITY[role],
                  "variability": getattr(Fmi3Variability, variability)}
        if role in _INITIAL:
            kwargs["initial"] = _INITIAL[role]
        if description is not None:
            kwargs["description"] = description
        return (Int32 if integer else Float64)(name, **kwargs)

    # -- pythonfmu3's getters and setters: the generic slave's, by their FMI 3.0 names -------
    def get_float64(self, vrs):
        values = self.get_real(vrs)
        t = self._time_vr
        if t in vrs:  # not kept in the values: the model's time is self.time
            values = [self.time if vr == t else v for vr, v in zip(vrs, values, strict=True)]
        return values

    def set_float64(self, vrs, values):
        if vrs and vrs[0] == START_TIME_VR:  # the front's call, see the docstring
            if self._phase == INSTANTIATED:
                self._experiment(values)
            return
        self.set_real(vrs, values)

    def _experiment(self, values):
        """The times of fmi3EnterInitializationMode (:data:`EXPERIMENT`), checked as
        fmi2SetupExperiment's; a refusal puts the instance in Error, so that the
        fmi3EnterInitializationMode that follows is not made."""
        if len(values) != len(EXPERIMENT):  # a front of another build: never silently
            self._refuse(f"fmi3EnterInitializationMode: the front passed {len(values)} values "
                         f"for the {len(EXPERIMENT)} of {', '.join(EXPERIMENT)}")
            return
        start, stop_defined, stop, tolerance_defined, tolerance = values
        why = experiment_problem(start, stop if stop_defined else None,
                                 tolerance if tolerance_defined else None)
        if why is not None:
            self._refuse(f"fmi3EnterInitializationMode: {why}")
            return
        self.start_time = self.time = float(start)

    def get_int32(self, vrs):
        return self.get_integer(vrs)

    def set_int32(self, vrs, values):
        self.set_integer(vrs, values)
