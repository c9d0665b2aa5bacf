"""Which model backs which FMU: the one table the build, the docs and the tests read."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FmuSpec:
    """``module``/``block``/``model`` name the model code; ``kind`` is the slave behaviour
    (``plant``: outputs are the state; ``source``: a function of time; ``controller``:
    feedthrough)."""

    name: str
    module: str
    block: str
    model: str
    kind: str


FMUS = (
    FmuSpec("QuadrotorPlant", "plant.quadrotor", "QUADROTOR_PLANT", "Quadrotor", "plant"),
    FmuSpec("TargetTrajectory", "plant.target", "TARGET_TRAJECTORY", "Target", "source"),
    FmuSpec("PaperDisturbance", "plant.disturbance", "PAPER_DISTURBANCE", "Disturbance", "source"),
    FmuSpec("APFPCPositionController", "controllers.apfpc", "APFPC_POSITION_CONTROLLER", "APFPC",
            "controller"),
    FmuSpec("STSMAttitudeController", "controllers.stsm", "STSM_ATTITUDE_CONTROLLER", "STSM",
            "controller"),
    FmuSpec("SMC2Controller", "controllers.smc2", "SMC2_CONTROLLER", "SMC2", "controller"),
    # sensing (issue 12): feedthrough blocks with state, driven like the controllers
    FmuSpec("TargetSensor", "plant.sensor", "TARGET_SENSOR", "TargetSensor", "controller"),
    FmuSpec("TargetEstimator", "controllers.estimator", "TARGET_ESTIMATOR", "TargetEstimator",
            "controller"),
)
BY_NAME = {f.name: f for f in FMUS}


def block_of(spec: FmuSpec):
    """The plant.variables.Block of an FMU (imports the model module)."""
    import importlib

    return getattr(importlib.import_module(spec.module), spec.block)
