"""First-order low-pass filter ẏ = (u − y)/τ on one signal, exact over a step with u held.

Written against the vocabulary only (contract/), as any new block would be.
"""

from __future__ import annotations

import math

from quadtrack.contract import Block, Parameter, Signal, check_inputs
from quadtrack.contract.signals import take

TAU = Parameter("tau", 0.5, "s", "τ, time constant of the filter", min=0.0, min_open=True,
                tunable=True)
Y0 = Parameter("y0", 0.0, "m", "y(0), initial filter output")

LOW_PASS = Block(
    name="LowPassFilter",
    description="First-order low-pass filter of the target's x position",
    inputs=take("target_x"),
    outputs=(Signal("target_x_filtered", "m", "target x after the first-order low-pass"),),
    parameters=(TAU, Y0),
)


class LowPass:
    """The low-pass block (quadtrack.contract.Model): state y (m); no direct feedthrough."""

    block = LOW_PASS

    def __init__(self, **params: float) -> None:
        self.params = self.block.resolve(params)
        self.tau = self.params["tau"]
        self.y = self.params["y0"]

    def outputs(self, t: float, u=()) -> list[float]:
        return [self.y]

    def advance(self, t: float, u, h: float) -> None:
        """y(t + h) = u + (y − u)·exp(−h/τ): the exact solution with u held."""
        check_inputs(self.block.input_names, u)
        self.y = u[0] + (self.y - u[0]) * math.exp(-h / self.tau)

    def get_state(self) -> list[float]:
        return [self.y]

    def set_state(self, state) -> None:
        (self.y,) = (float(v) for v in state)
