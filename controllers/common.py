"""What the controllers share, so that no controller imports another: the stand-off distance
ρd and the yaw reference ψd (one definition for APF&PC and 2-SMC), the nominal mass m0, the
sign function of the sliding-mode laws and the words of a start-up fallback.

The nominal plant parameters (g, Ixx, Iyy, Izz) and the nominal model (``lagrange_terms``) are
the plant's own, imported from :mod:`quadtrack.plant.quadrotor`: a controller's model is the
plant's.
"""

from __future__ import annotations

import dataclasses
import math

from ..contract.variables import Parameter
from ..plant.quadrotor import M

NOMINAL_MASS = dataclasses.replace(M, description="m0, nominal mass the controller assumes")
RHO_D = Parameter("rho_d", 2.0, "m", "ρd, desired stand-off distance", min=0.0, min_open=True,
                  tunable=True)
PSI_REF = Parameter("psi_ref", math.pi / 3, "rad", "ψd, yaw reference", min=-math.pi,
                    max=math.pi, tunable=True)

#: Why a controller that has not started falls back to hover although its law is defined at
#: the inputs (APF&PC, 2-SMC: their module docstrings).
NOT_FINITE = "the law's outputs are not finite"


def sgn(x: float) -> float:
    """The sign of ``x``: 1, −1, or 0 at 0."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)
