"""The public Python API of quadtrack, re-exported by the ``quadtrack`` package itself:

    import quadtrack
    res = quadtrack.simulate("pcstsm", stop_time=2.0)
    df = res.to_pandas()

Everything here is a thin layer over :mod:`quadtrack.orchestration`; units are SI (s, m, rad).
"""

from __future__ import annotations

import logging

import numpy as np

from quadtrack.contract.errors import UsageError
from quadtrack.orchestration.catalog import is_shipped, load, parameter_sets, shipped
from quadtrack.orchestration.cosim import InputFile, Limits, Results, System
from quadtrack.orchestration.cosim import simulate as _simulate

_log = logging.getLogger("quadtrack.api")


def systems() -> list[str]:
    """The short names of the shipped systems (``"pcstsm"``, ``"smc2-aerial"``,
    ``"pcstsm-native-all"``, ...), for :func:`simulate` and ``quadtrack simulate``.
    ``quadtrack systems`` prints them with one line each."""
    return list(shipped())


def _input_table(data):
    """``(names, table)`` of an input given as a pandas DataFrame or a numpy structured array
    with a ``time`` column (s) first."""
    if hasattr(data, "columns") and hasattr(data, "to_numpy"):  # a pandas DataFrame
        names = [str(c) for c in data.columns]
        table = data.to_numpy(dtype=float)
    elif isinstance(data, np.ndarray) and data.dtype.names:
        names = list(data.dtype.names)
        table = np.column_stack([np.asarray(data[n], dtype=float) for n in names])
    else:
        raise UsageError("input must be a pandas DataFrame or a numpy structured array with "
                         f"a 'time' column, not {type(data).__name__}")
    if "time" not in names:
        raise UsageError(f"input: needs a 'time' column (s), got {names[:4]}")
    return names, table


def simulate(system, stop_time: float = 20.0, step: float = 1e-3,
             output_interval: float | None = None, parameters=(), start_values=None,
             input=None, mode: str = "gauss-seidel", *, start_time: float = 0.0,
             output_variables=None, max_retries: int | None = None,
             limits: dict | None = None) -> Results:
    """Simulate ``system`` with our master and return its :class:`Results`.

    ``system``: a shipped system's short name (:func:`systems`), a path to an ``.ssd`` or an
    ``.fmu``, or a :class:`System`. ``stop_time``, ``step`` (the fixed communication step,
    which must divide the run) and ``output_interval`` (default: every step) in s;
    ``parameters``: parameter sets applied in order (shipped short names such as ``"heavy"``,
    or ``.ssv`` paths); ``start_values``: ``{"Component.variable": value}`` on top;
    ``input``: a pandas DataFrame or numpy structured array with a ``time`` column (s) driving
    unconnected inputs by name, as fmpy's ``input=``; ``mode``: ``"gauss-seidel"`` or
    ``"jacobi"``; ``output_variables``: record only these (contract names or
    ``Component.variable``); ``limits``: documented limits raised (``{"steps": 1e8}``,
    docs/fmus.md). Every value goes through the validation layer (finite, in range, the
    limits) before any FMU loads. An input with neither a connection nor a start value is
    logged as a warning (logger ``quadtrack.api``). Raises a
    :class:`~quadtrack.contract.errors.UsageError` for bad input (nothing runs) and a
    :class:`~quadtrack.contract.errors.RunError` for a failed run (with the results so far
    in ``.results``)."""
    lim = Limits(limits, how="limits={{'{name}': N}}")
    if is_shipped_name(system):
        from quadtrack.orchestration.build import ensure_fmus

        ensure_fmus()
    sys_ = load(system, parameters, start_values, start_source="start_values")
    options = {}
    if output_variables is not None:
        options["outputs"] = sys_.columns_for(output_variables)
    if input is not None:
        names, table = _input_table(input)
        options["inputs"] = InputFile.from_table(names, table, sys_)
    if max_retries is not None:
        options["max_retries"] = max_retries
    warning = sys_.unbound_warning(options["inputs"].targets if "inputs" in options else ())
    if warning:
        _log.warning("%s", warning)
    return _simulate(sys_, stop_time, step, output_interval, mode, start_time, limits=lim,
                     **options)


def is_shipped_name(system) -> bool:
    """True if ``system`` names a shipped system (short name or its file)."""
    if isinstance(system, System):
        return False
    name = str(system)
    return name.removesuffix(".ssd") in shipped() or is_shipped(name)


__all__ = ["Results", "System", "parameter_sets", "simulate", "systems"]
