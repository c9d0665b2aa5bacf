"""The assembled native FMU, ``QuadrotorTrackingNative.fmu``: fmpy's container FMU (a C
library) around the native C twins of the PC&STSM blocks, so the whole loop runs without Python
in any FMI 2.0 importer (``quadtrack build`` makes it where gcc is found).
"""

from __future__ import annotations

from pathlib import Path

from ..catalog import native_system_file
from ..cosim import System
from .container import build_container

NAME = "QuadrotorTrackingNative"


def build_native_container(fmu_dir: Path, out: Path | None = None) -> Path:
    """``QuadrotorTrackingNative.fmu`` from the twins in ``fmu_dir`` (PC&STSM, ground case),
    into ``out`` (default ``fmu_dir``)."""
    system = System.load(native_system_file("pcstsm"), fmu_dir=fmu_dir)
    out = Path(out) if out is not None else Path(fmu_dir) / f"{NAME}.fmu"
    return build_container(system, out, name=NAME,
                           description="PC&STSM quadrotor target tracking from the native C "
                                       "twins of every block, in one container (no Python)")
