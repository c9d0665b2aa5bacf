"""Where the tests are: ``ROOT``, the checkout the suite runs in, and ``TESTS``, this folder.
Not a fixture module; tests import it (pyproject puts tests/ on the path). Written once, so
that a test file can move between the tiers without counting its parents."""

from __future__ import annotations

from pathlib import Path

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
