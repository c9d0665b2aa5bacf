"""The linearization's default folders (kept apart so the CLI can import them cheaply)."""

from __future__ import annotations

from quadtrack.paths import BUILD_DIR, OUT_DIR

DEFAULT_OUTDIR = OUT_DIR / "linearize"
DEFAULT_FMU_DIR = BUILD_DIR
