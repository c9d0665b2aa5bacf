"""The vocabulary every layer of quadtrack imports: parameters, signals, block contracts, the
error root and the errors a model raises, and the block protocol every model class follows.

``contract/`` imports nothing of the project and no FMI library; ``plant/``, ``controllers/``,
``fmus/`` and ``orchestration/`` import it, never the other way round. The block registry, which
imports the models, is :mod:`quadtrack.fmus.blocks`.
"""

from .errors import QuadtrackError, RunError, UsageError
from .protocol import Model, step
from .variables import (
    Block,
    DivergenceError,
    InputError,
    Parameter,
    ParameterError,
    Relation,
    Signal,
    check_inputs,
)

__all__ = ["Block", "DivergenceError", "InputError", "Model", "Parameter", "ParameterError",
           "QuadtrackError", "Relation", "RunError", "Signal", "UsageError", "check_inputs",
           "step"]
