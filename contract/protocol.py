"""The one protocol every model class follows (plant, source or controller alike).

A model owns its state and is driven at communication points t_k with inputs u held over
[t_k, t_k + h]:

* ``outputs(t, u)`` — the outputs at time ``t`` (s) for the inputs ``u`` (in ``block.inputs``
  order), in ``block.outputs`` order. Pure: it never changes the model's state, so it may be
  called any number of times (an FMU reads its outputs before the inputs are final). A block
  without direct feedthrough ignores ``u``; a block without state may ignore ``t``.
* ``advance(t, u, h)`` — the state over [t, t + h] (s) with ``u`` held: a plant's RK4, a
  controller's integrators, a source's nothing. Raises (and keeps the old state) on failure.
  It returns None, or a warning (a text) about a step it made: a controller that cannot start
  at these inputs yet (APF&PC and 2-SMC at ρ = 0) says so, and an FMU logs it at Warning.
* ``get_state()`` / ``set_state(state)`` — every number :meth:`advance` reads besides the
  parameters, as a flat list of floats (``[]`` for a stateless block).

Which of plant, source or controller a block is follows from its :class:`Block` alone
(``direct_feedthrough``, ``inputs``; see :attr:`Block.kind`); no caller restates it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import ClassVar, Protocol, runtime_checkable

from .variables import Block


@runtime_checkable
class Model(Protocol):
    """A block's model class, ``cls(**parameters)``; see the module docstring."""

    block: ClassVar[Block]
    params: Mapping[str, float]

    def outputs(self, t: float, u: Sequence[float]) -> list[float]: ...

    def advance(self, t: float, u: Sequence[float], h: float) -> str | None: ...

    def get_state(self) -> list[float]: ...

    def set_state(self, state: Sequence[float]) -> None: ...


def step(model: Model, t: float, u: Sequence[float], h: float) -> list[float]:
    """Advance ``model`` over [t, t + h] with ``u`` held and return its outputs at t + h (for a
    feedthrough block: with the same ``u``)."""
    model.advance(t, u, h)
    return model.outputs(t + h, u)


class Stateless:
    """The state half of the protocol for a block whose outputs are a function of time alone
    (a source): nothing to advance, an empty state."""

    def advance(self, t: float, u: Sequence[float], h: float) -> None:
        """Nothing to integrate: the outputs are a function of time."""

    def get_state(self) -> list[float]:
        return []

    def set_state(self, state: Sequence[float]) -> None:
        if len(state):
            raise ValueError(f"{self.block.name} has no state; got {len(state)} values")
