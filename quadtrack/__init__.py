"""quadtrack: FMI 2.0 co-simulation components for quadrotor moving-target tracking.

The one top-level package the project installs. Its subpackages keep their folders at the top of
the repository (pyproject.toml maps them): :mod:`quadtrack.contract` (the shared vocabulary),
:mod:`quadtrack.plant` and :mod:`quadtrack.controllers` (the models), :mod:`quadtrack.fmus`
(the FMUs and their build) and :mod:`quadtrack.orchestration` (the master, systems and CLI).
"""
