"""Moving targets (docs/model.md §6): per axis q(t) = offset + rate·t + amp·sin(freq·t + phase).

Velocity and acceleration are the exact derivatives. Defaults give the ground target
[t, sin t, 0]; :data:`AERIAL` gives the helix [cos t, sin t, 0.5 t].
"""

from __future__ import annotations

import math

from ..contract.protocol import Stateless
from ..contract.signals import TARGET, take
from ..contract.variables import Block, Parameter

_AXIS_DEFAULTS = {"x": (0.0, 1.0, 0.0, 0.0, 0.0), "y": (0.0, 0.0, 1.0, 1.0, 0.0),
                  "z": (0.0, 0.0, 0.0, 0.0, 0.0)}


def _axis_parameters(q: str) -> tuple[Parameter, ...]:
    off, rate, amp, freq, phase = _AXIS_DEFAULTS[q]
    return (
        Parameter(f"{q}_offset", off, "m", f"{q} offset of the target path", tag="X",
                  tunable=True),
        Parameter(f"{q}_rate", rate, "m/s", f"{q} constant-rate term of the target path", tag="X",
                  tunable=True),
        Parameter(f"{q}_amp", amp, "m", f"{q} sinusoid amplitude of the target path", tag="X",
                  tunable=True),
        Parameter(f"{q}_freq", freq, "rad/s", f"{q} sinusoid angular frequency", tag="X",
                  tunable=True),
        Parameter(f"{q}_phase", phase, "rad", f"{q} sinusoid phase", tag="X",
                  tunable=True),
    )


TARGET_TRAJECTORY = Block(
    name="TargetTrajectory",
    description="Moving target: offset + rate·t + amp·sin(freq·t + phase) per axis",
    inputs=(),
    outputs=take(*TARGET),
    parameters=(*_axis_parameters("x"), *_axis_parameters("y"), *_axis_parameters("z")),
)

#: Parameter overrides of the two scenario targets (ground = the defaults).
GROUND: dict[str, float] = {}
AERIAL: dict[str, float] = {"x_rate": 0.0, "x_amp": 1.0, "x_freq": 1.0, "x_phase": 0.5 * math.pi,
                            "y_amp": 1.0, "y_freq": 1.0, "z_rate": 0.5}


def axis(t: float, offset: float, rate: float, amp: float, freq: float, phase: float):
    """(q, q̇, q̈) of one axis at time ``t`` (s)."""
    arg = freq * t + phase
    sn, cs = math.sin(arg), math.cos(arg)
    return offset + rate * t + amp * sn, rate + amp * freq * cs, -amp * freq * freq * sn


class Target(Stateless):
    """The target block (:class:`~quadtrack.contract.Model`): a pure function of time; no state."""

    block = TARGET_TRAJECTORY

    def __init__(self, **params: float) -> None:
        p = self.block.resolve(params)
        self.params = p
        self._axes = tuple(
            tuple(p[f"{q}_{k}"] for k in ("offset", "rate", "amp", "freq", "phase"))
            for q in "xyz"
        )

    def outputs(self, t: float, u=()) -> list[float]:
        """``target_x y z vx vy vz ax ay az`` at time ``t`` (s); no inputs."""
        (x, vx, ax), (y, vy, ay), (z, vz, az) = (axis(t, *a) for a in self._axes)
        return [x, y, z, vx, vy, vz, ax, ay, az]
