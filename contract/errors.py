"""The one error root of quadtrack and its two branches.

Every exception class of the package derives from :class:`QuadtrackError` through one of:

* :class:`UsageError`: the user's input is wrong (an option, a file, a value, a spec); found
  before anything runs. The CLI prints ``error: ...`` and exits 2.
* :class:`RunError`: a run failed (an FMU refused a call, a state diverged, a worker died).
  ``results`` holds what was recorded up to the failure (None when nothing was). The CLI
  prints ``error: ...``, saves the partial results and exits 1.

They live here, in the lowest layer, because the models raise them too
(:class:`~quadtrack.contract.variables.ParameterError` is a UsageError,
:class:`~quadtrack.contract.variables.InputError` and
:class:`~quadtrack.contract.variables.DivergenceError` are RunErrors). Each also derives from the
built-in exception it used to be (ValueError, RuntimeError, ...), so ``except ValueError`` keeps
working.
"""

from __future__ import annotations


class QuadtrackError(Exception):
    """The root of every exception quadtrack raises on purpose."""


class UsageError(QuadtrackError, ValueError):
    """The user's input is wrong; nothing ran (CLI exit status 2)."""


class RunError(QuadtrackError, RuntimeError):
    """A run failed (CLI exit status 1). ``results``: what was recorded up to the failure, or
    None."""

    def __init__(self, message: str = "", results=None):
        super().__init__(message)
        self.results = results

    def __reduce__(self):
        # pickled (a process pool's worker, a Dask task): the results travel with it
        return type(self), (*self.args[:1], self.results)


__all__ = ["QuadtrackError", "RunError", "UsageError"]
