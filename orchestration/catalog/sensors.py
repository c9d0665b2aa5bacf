"""The sensed systems' named data: the sensor grades, and which registered system senses the
target for each controller.

A sensed system (``pcstsm-sensed``, ``smc2-sensed`` in fmus/blocks.py) feeds the target to a
TargetSensor, the sensor to a TargetEstimator, and the estimator's ``target_x … target_az`` to
the controller; the true target is still recorded (as ``TargetTrajectory.target_x`` …), so the
metrics use the true distance. Each grade of :data:`GRADES` is a sensor with the estimator tuned
to it (its measurement noise is the sensor's σ, floored at 0.1 mm for the noise-free grade).
Every controller of :data:`~.scenarios.CONTROLLERS` has a sensed system.
"""

from __future__ import annotations

from quadtrack.contract.errors import UsageError
from quadtrack.contract.signals import TARGET

from .scenarios import CONTROLLERS

#: grade -> (sensor parameters, estimator parameters). The estimator's jerk density was chosen
#: per grade as the value that minimises the ground target's RMS position error (docs/model.md §11).
GRADES: dict[str, tuple[dict[str, float], dict[str, float]]] = {
    "ideal": ({"rate_hz": 1000.0, "sigma_m": 0.0, "latency_s": 0.0, "dropout": 0.0},
              {"sigma_meas": 1e-4, "jerk_psd": 1e8}),
    "good": ({"rate_hz": 100.0, "sigma_m": 0.01, "latency_s": 0.0, "dropout": 0.0},
             {"sigma_meas": 0.01, "jerk_psd": 0.1}),
    "typical": ({"rate_hz": 30.0, "sigma_m": 0.05, "latency_s": 0.05, "dropout": 0.0},
                {"sigma_meas": 0.05, "jerk_psd": 0.1}),
    "poor": ({"rate_hz": 10.0, "sigma_m": 0.1, "latency_s": 0.1, "dropout": 0.1},
             {"sigma_meas": 0.1, "jerk_psd": 0.3}),
}


#: the blocks of a sensed system that see the target, and the true target's block
SENSOR, ESTIMATOR, TRUE_SOURCE = "TargetSensor", "TargetEstimator", "TargetTrajectory"
#: The true target's columns in a sensed system's record (two blocks output target_*).
TRUE_TARGET = tuple(f"{TRUE_SOURCE}.{n}" for n in TARGET)


def sensed_system(controller: str) -> str:
    """The registered sensed system of ``controller`` (pcstsm | smc2)."""
    if controller not in CONTROLLERS:
        raise UsageError(f"unknown controller {controller!r}; choose from "
                         f"{', '.join(CONTROLLERS)}")
    return f"{controller}-sensed"


def sensed_name(controller: str, case: str) -> str:
    return f"{sensed_system(controller)}{'' if case == 'ground' else '-aerial'}"
