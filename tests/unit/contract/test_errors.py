"""The one error root (contract/errors.py): what each kind of error means to a caller (the CLI's
exit status, the partial results a failed run keeps), and that every error of the project is
one of them."""

from __future__ import annotations

import pytest

from quadtrack.contract.errors import QuadtrackError, RunError, UsageError
from quadtrack.contract.variables import DivergenceError, InputError, ParameterError


def test_the_two_kinds_are_quadtrack_errors_and_the_builtin_a_caller_expects():
    assert issubclass(UsageError, QuadtrackError) and issubclass(UsageError, ValueError)
    assert issubclass(RunError, QuadtrackError) and issubclass(RunError, RuntimeError)
    assert not issubclass(UsageError, RunError) and not issubclass(RunError, UsageError)


@pytest.mark.parametrize("cls", [DivergenceError, InputError, ParameterError])
def test_the_models_errors_derive_from_the_root(cls):
    assert issubclass(cls, QuadtrackError)


def test_a_run_error_keeps_what_was_recorded():
    partial = {"time": [0.0, 0.001]}
    err = RunError("the plant left its domain", results=partial)
    assert err.results is partial and "left its domain" in str(err)
    assert RunError("no results").results is None
