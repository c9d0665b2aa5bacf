"""Building the FMUs: ``quadtrack build`` (:mod:`.pipeline`), the assembled FMUs
(:mod:`.container`, :mod:`.native`)."""

from .container import build_container
from .native import build_native_container
from .pipeline import BuildError, build, ensure_fmus, expected_fmus, fmus_stale, kernel_stale

__all__ = ["BuildError", "build", "build_container", "build_native_container", "ensure_fmus",
           "expected_fmus", "fmus_stale", "kernel_stale"]
