"""The generic slave (:mod:`.runtime`) as an FMI 2.0 Co-Simulation slave of pythonfmu 0.7.0:
only pythonfmu's variable objects, status enum and the FMI 2.0 names."""

from __future__ import annotations

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from .runtime import FMI2, BlockSlave

_CAUSALITY = {"parameter": Fmi2Causality.parameter,
              "calculated": Fmi2Causality.calculatedParameter,
              "input": Fmi2Causality.input, "output": Fmi2Causality.output}
# pythonfmu writes start values only for these; calculated ones are computed at initialization
_INITIAL = {"calculated": Fmi2Initial.calculated, "output": Fmi2Initial.exact}


class Fmi2BlockSlave(BlockSlave, Fmi2Slave):
    """A block's FMI 2.0 slave: pythonfmu calls get_real/set_real/get_integer/set_integer,
    which are the generic slave's own."""

    fmi = FMI2
    Status = Fmi2Status

    def variable(self, name, role, variability, integer, description):
        kwargs = {"causality": _CAUSALITY[role],
                  "variability": getattr(Fmi2Variability, variability)}
        if role in _INITIAL:
            kwargs["initial"] = _INITIAL[role]
        if description is not None:
            kwargs["description"] = description
        return (Integer if integer else Real)(name, **kwargs)
