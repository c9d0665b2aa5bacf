"""The shared signal names (contract/signals.py): one spelling per signal, each with a unit and
a description, and every block's inputs and outputs taken from them with those units."""

from __future__ import annotations

import pytest

from quadtrack.contract import signals
from quadtrack.fmus.blocks import entries

GROUPS = ("STATE", "TARGET", "THRUST_TORQUES", "ATTITUDE_REFERENCE", "MEASUREMENT",
          "ESTIMATE_VARIANCE", "DISTURBANCE")


def test_every_signal_has_a_unit_and_a_description():
    for name, s in signals.SIGNALS.items():
        assert s.name == name and s.unit and s.description, s


@pytest.mark.parametrize("group", GROUPS)
def test_groups_name_only_contract_signals_once(group):
    names = getattr(signals, group)
    assert len(set(names)) == len(names)
    assert signals.take(*names) == tuple(signals.SIGNALS[n] for n in names)


def test_the_state_halves_and_units():
    assert signals.POSITION_STATE + signals.ATTITUDE_STATE == signals.STATE
    units = {n: signals.SIGNALS[n].unit for n in signals.STATE}
    assert units["x"] == "m" and units["vz"] == "m/s" and units["phi"] == "rad"
    assert units["psi_dot"] == "rad/s"


def test_unknown_names_are_refused():
    with pytest.raises(KeyError):
        signals.take("x", "not_a_signal")


def test_every_block_signal_is_the_contracts_with_its_unit():
    """A connection joins an output and an input of the same name: a block that spelled a
    signal of the contract otherwise, or gave it another unit, would not connect."""
    seen = 0
    for spec in entries():
        for s in (*spec.block.inputs, *spec.block.outputs):
            if s.name in signals.SIGNALS:
                assert s.unit == signals.SIGNALS[s.name].unit, (spec.name, s)
                seen += 1
    assert seen > 50
