"""A plug-in block for tests/fmus/test_registry.py: a first-order low-pass filter on target_x.

The model package imports the vocabulary only (it is copied into its FMU); hosts register the
block by importing :mod:`qtlowpass.plugin`. Nothing in the project names it.
"""
