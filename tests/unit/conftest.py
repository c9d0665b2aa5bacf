"""The unit tier: models and pure functions in process. What makes it the fast tier is
checked, not hoped for: a unit test that starts a process fails (tests/conftest.py refuses one
that asks for an FMU fixture at collection)."""

from __future__ import annotations

import subprocess

import pytest


@pytest.fixture(autouse=True)
def no_subprocess(monkeypatch):
    """Starting a process inside a unit test is an error of the suite: the test belongs in
    tests/fmus/, tests/cli/ or tests/e2e/."""

    def refuse(self, args, *rest, **kwargs):
        raise AssertionError(f"a unit test started a process ({args!r}): move it to "
                             "tests/fmus/, tests/cli/ or tests/e2e/")

    monkeypatch.setattr(subprocess.Popen, "__init__", refuse)
