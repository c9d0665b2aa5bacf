"""Registers the PD attitude block with quadtrack's block registry when imported (the model
package itself never imports the registry: it is copied into its FMU)."""

from quadtrack.fmus.blocks import Entry, register, registered

from .model import PD_ATTITUDE

ENTRY = Entry("pd_attitude.model", "PDAttitude")
if PD_ATTITUDE.name not in registered():
    register(ENTRY)
