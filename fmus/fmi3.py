"""The generic slave (:mod:`.runtime`) as an FMI 3.0 Co-Simulation slave of pythonfmu3 0.3.4:
pythonfmu3's variable objects, status enum and the FMI 3.0 names, the independent variable
``time`` FMI 3.0 requires, and the start time, which pythonfmu3 does not pass on.

pythonfmu3 drops the start time of ``fmi3EnterInitializationMode`` (its slave's
``enter_initialization_mode`` takes no arguments), and FMI 3.0 has no ``fmi3SetupExperiment``.
The quadtrack front (fmus/shim/pythonfmu3_shim.c) therefore sets it, right before it forwards
``fmi3EnterInitializationMode``, as one ``fmi3SetFloat64`` of :data:`START_TIME_VR`, a value
reference no FMU declares, which the slave takes as the start time in Instantiated and ignores
elsewhere (the fmi3EnterInitializationMode that follows is then refused, with its own message).
The front refuses that value reference from the importer.
"""

from __future__ import annotations

from pythonfmu3 import Float64, Fmi3Causality, Fmi3Slave, Fmi3Status, Fmi3Variability, Int32
from pythonfmu3.enums import Fmi3Initial

from .runtime import FMI3, INSTANTIATED, BlockSlave, experiment_problem

#: the value reference of the front's start-time call (the largest that pythonfmu3 passes
#: on intact: it converts value references to a C int)
START_TIME_VR = 0x7FFFFFFF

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
        if len(vrs) == 1 and vrs[0] == START_TIME_VR:  # the front's call, see the docstring
            if self._phase == INSTANTIATED:
                why = experiment_problem(values[0], None, None)
                if why is not None:  # the fmi3EnterInitializationMode that follows is refused
                    self._refuse(f"fmi3EnterInitializationMode: {why}")
                    return
                self.start_time = self.time = float(values[0])
            return
        self.set_real(vrs, values)

    def get_int32(self, vrs):
        return self.get_integer(vrs)

    def set_int32(self, vrs, values):
        self.set_integer(vrs, values)
