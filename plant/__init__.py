"""Plant-side models of quadtrack, FMI-free: the quadrotor, the moving target, the disturbance.

Units are SI, angles in rad. Equations: docs/model.md. The vocabulary they are written in
(``Parameter``, ``Block``, the signals, the errors) is :mod:`contract`.
"""

from .disturbance import PAPER_DISTURBANCE, Disturbance, paper_disturbance
from .quadrotor import QUADROTOR_PLANT, Quadrotor
from .target import AERIAL, GROUND, TARGET_TRAJECTORY, Target

__all__ = [
    "AERIAL", "GROUND", "PAPER_DISTURBANCE", "QUADROTOR_PLANT", "TARGET_TRAJECTORY",
    "Disturbance", "Quadrotor", "Target", "paper_disturbance",
]
