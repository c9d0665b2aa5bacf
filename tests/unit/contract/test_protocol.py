"""The model protocol (contract/protocol.py): every registered block's model class is a
:class:`Model` built from its parameters' defaults, ``step`` is advance-then-outputs, and a
stateless source has an empty state and refuses one."""

from __future__ import annotations

import pytest

from quadtrack.contract.protocol import Model, Stateless, step
from quadtrack.fmus.blocks import entries
from quadtrack.plant.target import Target

NAMES = [e.name for e in entries()]


@pytest.mark.parametrize("name", NAMES)
def test_every_block_model_is_a_model_with_its_block(name):
    spec = next(e for e in entries() if e.name == name)
    model = spec.model_class()
    assert isinstance(model, Model)
    assert model.block is spec.block
    state = model.get_state()
    model.set_state(state)  # its own state is accepted as it is
    assert model.get_state() == state


def test_step_is_advance_then_the_outputs_at_the_end():
    a, b = Target(), Target()
    assert step(a, 0.0, [], 0.01) == b.outputs(0.01, [])


def test_a_stateless_source_has_no_state_and_refuses_one():
    target = Target()
    assert isinstance(target, Stateless)
    assert target.get_state() == []
    with pytest.raises(ValueError, match="has no state; got 2 values"):
        target.set_state([1.0, 2.0])
