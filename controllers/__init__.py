"""Controllers of quadtrack, FMI-free: APF&PC (position), STSM (attitude), 2-SMC (baseline).

Each is a small class that owns its state and follows the block protocol of
:mod:`quadtrack.contract.protocol`: pure ``outputs(t, u)`` (the feedthrough at the current sample)
and ``advance(t, u, h)`` (integrate the internal state over the step with ``u`` held).
Equations: docs/model.md.
"""

from .apfpc import APFPC, APFPC_POSITION_CONTROLLER
from .smc2 import SMC2, SMC2_CONTROLLER
from .stsm import STSM, STSM_ATTITUDE_CONTROLLER

__all__ = ["APFPC", "APFPC_POSITION_CONTROLLER", "SMC2", "SMC2_CONTROLLER", "STSM",
           "STSM_ATTITUDE_CONTROLLER"]
