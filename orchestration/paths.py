"""Where the project's files are: the one definition of each folder orchestration/ uses.

The FMU build folder is fmus/build.py's ``BUILD_DIR`` (the build writes there; everything
else reads it from here).
"""

from __future__ import annotations

from pathlib import Path

from quadtrack.fmus.build import BUILD_DIR

ROOT = Path(__file__).resolve().parent.parent
SYSTEMS_DIR = ROOT / "orchestration" / "systems"
OUT_DIR = ROOT / "out"

__all__ = ["BUILD_DIR", "OUT_DIR", "ROOT", "SYSTEMS_DIR"]
