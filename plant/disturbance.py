"""The paper's external disturbances d1(t), d2(t) (docs/model.md §6, recovered from the text).

d1 = [0.1 sin(0.1πt), 0.1 cos(0.1πt), 0.1 cos(0.1πt)] N and
d2 = [0.3 sin(0.1πt) + 0.1, 0.4 cos(0.1πt) + 0.1, 0.5 sin(0.1πt) + 0.2] rad/s², all times
``scale``.
"""

from __future__ import annotations

import math

from ..contract.protocol import Stateless
from ..contract.signals import DISTURBANCE, take
from ..contract.variables import Block, Parameter

SCALE = Parameter("scale", 1.0, "", "multiplies d1 and d2: 1 = the paper's disturbance, 0 = none",
                  min=0.0, tag="X", tunable=True)

PAPER_DISTURBANCE = Block(
    name="PaperDisturbance",
    description="The paper's disturbances d1(t) (force) and d2(t) (angular acceleration)",
    inputs=(),
    outputs=take(*DISTURBANCE),
    parameters=(SCALE,),
)

_W = 0.1 * math.pi


def paper_disturbance(t: float, scale: float = 1.0) -> list[float]:
    """``d1_x d1_y d1_z d2_phi d2_theta d2_psi`` at time ``t`` (s)."""
    s, c = math.sin(_W * t), math.cos(_W * t)
    return [scale * 0.1 * s, scale * 0.1 * c, scale * 0.1 * c,
            scale * (0.3 * s + 0.1), scale * (0.4 * c + 0.1), scale * (0.5 * s + 0.2)]


class Disturbance(Stateless):
    """The disturbance block (:class:`~quadtrack.contract.Model`): a pure function of time; no
    state."""

    block = PAPER_DISTURBANCE

    def __init__(self, **params: float) -> None:
        self.params = self.block.resolve(params)
        self.scale = self.params["scale"]

    def outputs(self, t: float, u=()) -> list[float]:
        """``d1_x d1_y d1_z d2_phi d2_theta d2_psi`` at time ``t`` (s); no inputs."""
        return paper_disturbance(t, self.scale)
