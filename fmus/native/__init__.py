"""Native (C) implementations of quadtrack blocks, built with gcc against fmpy's FMI 2.0 headers.

``python -m quadtrack.fmus.native.build`` writes ``fmus/build/QuadrotorPlantC.fmu``: the
QuadrotorPlant block of docs/interfaces.md as a C FMU; ``python -m
quadtrack.orchestration.bench.native`` compares it with the Python plant FMU. See docs/native.md.
"""
