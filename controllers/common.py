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


def distance(x: float, y: float, z: float) -> float:
    """‖(x, y, z)‖ (in the unit of its components, m): √(x² + y² + z²), the same number as
    before wherever that sum is finite; where it overflows (a component past about 1e154), the
    components are first divided by the largest one, so that a representable distance is
    never given as inf. The native twins have the same function, step for step
    (``qt_distance`` in fmus/native/qt_model.h)."""
    s = x * x + y * y + z * z
    if math.isfinite(s):
        return math.sqrt(s)
    big = max(abs(x), abs(y), abs(z))
    if not math.isfinite(big):  # a component that is inf or NaN: so is the distance
        return math.sqrt(s)
    a, b, c = x / big, y / big, z / big
    return big * math.sqrt(a * a + b * b + c * c)


def sgn(x: float) -> float:
    """The sign of ``x``: 1, −1, or 0 at 0."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)
