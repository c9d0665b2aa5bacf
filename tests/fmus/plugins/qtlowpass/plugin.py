"""Registers the low-pass block with the host's registry (fmus/blocks.py) when imported."""

from quadtrack.fmus.blocks import Entry, register, registered

from .lowpass import LOW_PASS

ENTRY = Entry("qtlowpass.lowpass", "LowPass")
if LOW_PASS.name not in registered():
    register(ENTRY)
