"""The errors of the FMI layer: an FMU that cannot be loaded or that answered a call with a
status worse than Warning. All are :class:`~quadtrack.contract.errors.RunError`s."""

from __future__ import annotations

from quadtrack.contract.errors import RunError

STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}


class FmuError(RunError):
    """An FMU could not be loaded or answered a call with a status worse than Warning
    (``status``: the FMI status, None when no call failed)."""

    status: int | None = None


class FmuDiscard(FmuError):
    """The FMU answered fmi2Discard: the call (a step) was refused, the instance is usable."""


class FmuFatal(FmuError):
    """The FMU answered fmi2Fatal: the instance is gone and must not be freed again."""


def status_error(name: str, status: int, what: str, t: float, log: str,
                 note: str = "") -> FmuError:
    """The exception for ``status`` (> Warning) answered by instance ``name`` to ``what`` at
    t (s): FmuDiscard, FmuError (Error) or FmuFatal, with ``.status``; ``log``: its log lines."""
    cls = {2: FmuDiscard, 4: FmuFatal}.get(status, FmuError)
    note = f" ({note})" if note else ""
    exc = cls(f"{name} answered {STATUS.get(status, status)} to {what} at t={t:.9g} s{note}; "
              f"its log:\n  {log}")
    exc.status = status
    return exc
