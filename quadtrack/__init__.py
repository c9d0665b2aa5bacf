"""quadtrack: FMI 2.0 co-simulation components for quadrotor moving-target tracking.

The public Python API (docstrings give units; SI throughout)::

    import quadtrack
    quadtrack.systems()                       # the shipped systems' short names
    res = quadtrack.simulate("pcstsm", stop_time=2.0)
    res.to_pandas().tail()                    # or res.to_structured(), res["rho"] ...

* :func:`simulate` (``system``, ``stop_time``, ``step``, ``output_interval``, ``parameters``,
  ``start_values``, ``input``, ``mode``, ...) returns :class:`Results`;
* :func:`systems` lists the shipped systems, :func:`parameter_sets` the shipped parameter sets;
* :func:`plot` draws a run's signals (or writes them to a PNG, SVG or PDF file);
* :func:`swap` writes a system file with one block swapped for another FMU (``mapping=``: its
  own names to ours);
* :func:`fmpy_parameter_set`: what fmpy's ``simulate_ssp`` needs to apply an exported
  package's parameter values;
* :func:`batch` runs one system on every row of a DataFrame of parameter sets at once (the
  batched runner of the native models) and gives a DataFrame of their figures and
  requirement robustness;
* :func:`campaign` runs a Monte-Carlo campaign (:func:`campaign_specs` lists the shipped
  specs), :func:`campaign_runs` reads its runs as a pandas DataFrame;
* :class:`System`, a checked system (:func:`load` of a short name or a path, with parameter
  sets and start values; ``System.load(path, parameter_sets, start_values)``);
* :class:`Results`, named columns over time (``to_pandas``, ``to_structured``, ``write_csv``);
* the errors: :class:`QuadtrackError`, the root, with :class:`UsageError` (the input is wrong,
  nothing ran) and :class:`RunError` (a run failed; ``.results`` holds the rows so far).

The package's layers keep their folders at the top of the repository (pyproject.toml maps them):
:mod:`quadtrack.contract` (the shared vocabulary and the error root), :mod:`quadtrack.plant` and
:mod:`quadtrack.controllers` (the models), :mod:`quadtrack.fmus` (the FMUs and their build),
:mod:`quadtrack.orchestration` (systems, masters, analysis, the CLI) and
:mod:`quadtrack.paths` (every folder). The API is loaded on first use, so that importing a
model does not import the FMI stack.
"""

from __future__ import annotations

#: public name -> the module that defines it
_API = {
    "simulate": "quadtrack.api", "systems": "quadtrack.api",
    "parameter_sets": "quadtrack.api", "plot": "quadtrack.api", "campaign": "quadtrack.api",
    "campaign_runs": "quadtrack.api", "campaign_specs": "quadtrack.api", "swap": "quadtrack.api",
    "load": "quadtrack.api", "fmpy_parameter_set": "quadtrack.api", "batch": "quadtrack.api",
    "System": "quadtrack.orchestration.cosim", "Results": "quadtrack.orchestration.cosim",
    "QuadtrackError": "quadtrack.contract.errors", "UsageError": "quadtrack.contract.errors",
    "RunError": "quadtrack.contract.errors",
}

__all__ = ["QuadtrackError", "Results", "RunError", "System", "UsageError", "__version__",
           "batch", "campaign", "campaign_runs", "campaign_specs", "fmpy_parameter_set",
           "parameter_sets", "plot", "simulate", "load", "swap", "systems"]


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("quadtrack")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "0+unknown"


def _version() -> str:
    # on first use: importlib.metadata reads the installed distributions (70 ms), and every
    # import of a quadtrack module imports this package first
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("quadtrack")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "0+unknown"


def __getattr__(name: str):
    # everything is looked up on first use: importing the package (the first thing the
    # ``quadtrack`` command does, before it installs its signal handlers) costs no metadata
    # scan and no FMI stack
    if name == "__version__":
        value = globals()["__version__"] = _version()
        return value
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'quadtrack' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
