"""Which model backs which FMU: the one table the build, the docs and the tests read."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FmuSpec:
    """``module``/``block``/``model`` name the model code."""

    name: str
    module: str
    block: str
    model: str


FMUS = (
    FmuSpec("QuadrotorPlant", "plant.quadrotor", "QUADROTOR_PLANT", "Quadrotor"),
    FmuSpec("TargetTrajectory", "plant.target", "TARGET_TRAJECTORY", "Target"),
    FmuSpec("PaperDisturbance", "plant.disturbance", "PAPER_DISTURBANCE", "Disturbance"),
    FmuSpec("APFPCPositionController", "controllers.apfpc", "APFPC_POSITION_CONTROLLER", "APFPC"),
    FmuSpec("STSMAttitudeController", "controllers.stsm", "STSM_ATTITUDE_CONTROLLER", "STSM"),
    FmuSpec("SMC2Controller", "controllers.smc2", "SMC2_CONTROLLER", "SMC2"),
)
BY_NAME = {f.name: f for f in FMUS}


def block_of(spec: FmuSpec):
    """The plant.variables.Block of an FMU (imports the model module)."""
    import importlib

    return getattr(importlib.import_module(spec.module), spec.block)


def model_class_of(spec: FmuSpec):
    """The model class of an FMU (imports the model module)."""
    import importlib

    return getattr(importlib.import_module(spec.module), spec.model)
