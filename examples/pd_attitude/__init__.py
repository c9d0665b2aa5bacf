"""An attitude controller of your own, for examples/swap_block.py: a PD law on the Euler
angles, written against quadtrack's block vocabulary (quadtrack.contract) only, so that
quadtrack's FMU build can package it (python -m quadtrack.fmus.build --plugin
pd_attitude.plugin). Hosts register it by importing :mod:`pd_attitude.plugin`."""
