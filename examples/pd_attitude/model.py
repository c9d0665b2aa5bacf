"""A PD attitude controller: U = J0·(kp·(Θd − Θ) − kd·Θ̇) per axis, the yaw error wrapped to
(−π, π]. Stateless, with direct feedthrough; the inputs and outputs of the
STSMAttitudeController (docs/interfaces.md), so it takes its place in a system file."""

from __future__ import annotations

import math

from quadtrack.contract import Block, Parameter, check_inputs
from quadtrack.contract.signals import take


def _inertia(axis: str, default: float) -> Parameter:
    return Parameter(f"I{axis}", default, "kg.m2", f"I{axis}, nominal moment of inertia",
                     min=0.0, min_open=True)


PD_ATTITUDE = Block(
    name="PDAttitudeController",
    description="PD attitude controller on the Euler angles (an example block)",
    inputs=take("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot",
                "phi_d", "theta_d", "psi_d"),
    outputs=take("U2", "U3", "U4"),
    parameters=(
        _inertia("xx", 0.004), _inertia("yy", 0.004), _inertia("zz", 0.008),
        Parameter("kp", 400.0, "1/s2", "kp, proportional gain (ωn² of each axis)", min=0.0,
                  tunable=True),
        Parameter("kd", 40.0, "1/s", "kd, derivative gain (2ζωn of each axis)", min=0.0,
                  tunable=True),
    ),
    direct_feedthrough=True,
)


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


class PDAttitude:
    """The PD block (quadtrack.contract.Model): no state."""

    block = PD_ATTITUDE

    def __init__(self, **params: float) -> None:
        self.params = self.block.resolve(params)

    def outputs(self, t: float, u) -> list[float]:
        """U2, U3, U4 (N·m) for the attitude, its rates and the references in ``u``."""
        check_inputs(self.block.input_names, u)
        p = self.params
        angles, rates, refs = u[0:3], u[3:6], u[6:9]
        errors = [refs[0] - angles[0], refs[1] - angles[1], _wrap(refs[2] - angles[2])]
        inertia = (p["Ixx"], p["Iyy"], p["Izz"])
        return [j * (p["kp"] * e - p["kd"] * r)
                for j, e, r in zip(inertia, errors, rates, strict=True)]

    def advance(self, t: float, u, h: float) -> None:
        check_inputs(self.block.input_names, u)

    def get_state(self) -> list[float]:
        return []

    def set_state(self, state) -> None:
        if list(state):
            raise ValueError("the PD attitude controller has no state")
