"""The public Python API of quadtrack, re-exported by the ``quadtrack`` package itself:

    import quadtrack
    res = quadtrack.simulate("pcstsm", stop_time=2.0)
    df = res.to_pandas()

Everything here is a thin layer over :mod:`quadtrack.orchestration`; units are SI (s, m, rad).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from quadtrack.contract.errors import RunError, UsageError
from quadtrack.orchestration.catalog import is_shipped, parameter_sets, shipped, swap
from quadtrack.orchestration.catalog import load as _load
from quadtrack.orchestration.cosim import Limits, Results, RunRequest, System
from quadtrack.orchestration.cosim import validate as _check

_log = logging.getLogger("quadtrack.api")


def systems() -> list[str]:
    """The short names of the shipped systems (``"pcstsm"``, ``"smc2-aerial"``,
    ``"pcstsm-native-all"``, ...), for :func:`simulate` and ``quadtrack simulate``.
    ``quadtrack systems`` prints them with one line each."""
    return list(shipped())


def load(system, parameters=(), start_values=None) -> System:
    """The checked :class:`System` of ``system`` (a shipped system's short name, or a path to
    an ``.ssd`` or ``.fmu``) with the parameter sets ``parameters`` (short names or ``.ssv``
    paths, in order) and ``start_values`` (``{"Component.variable": value}``) applied; a
    shipped system's FMUs are built first if they are missing or stale. UsageError for any
    problem, before anything runs."""
    system = _system(system)
    parameters = _check.names(parameters, "parameters")
    start_values = _check.mapping(start_values, "start_values",
                                  "{'QuadrotorPlant.m': 0.65}")
    if is_shipped_name(system):
        from quadtrack.orchestration.build import ensure_fmus
        from quadtrack.orchestration.catalog import parameter_path, system_path

        # what needs no FMU is checked before they are built, as the CLI does
        system_path(system)
        for p in parameters:
            parameter_path(p)

        ensure_fmus()
    return _load(system, parameters, start_values, start_source="start_values")


def _system(system):
    """``system`` as :func:`load` takes it: a :class:`System`, or a name or path (str or
    os.PathLike); UsageError for anything else (``123``)."""
    if isinstance(system, System | str | Path) or hasattr(system, "__fspath__"):
        return system
    raise UsageError(f"system: expected a shipped system's name, a path to an .ssd or .fmu, "
                     f"or a System, not {system!r}")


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
             limits: dict | None = None, qualified_names: bool = False,
             rates: dict | None = None) -> Results:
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
    ``{"archive-ratio": 200}``: every limit of docs/fmus.md, the archive limits included,
    for this call); ``qualified_names``: name every column ``Component.variable``
    (``QuadrotorPlant.x``); ``rates``: ``{"Component": Hz}``, components at their own rate
    (over the system file's rate annotations), each a whole multiple of ``step``: a slower
    component samples its inputs at its steps and holds its outputs between them
    (docs/fmus.md; ``meta["rates"]``). ``Results.meta["units"]`` holds each column's unit from the
    modelDescriptions. Every value goes through the validation layer (finite, in range, the
    limits) before any FMU loads. An input with neither a connection nor a start value is
    logged as a warning (logger ``quadtrack.api``). Raises a
    :class:`~quadtrack.contract.errors.UsageError` for bad input (nothing runs) and a
    :class:`~quadtrack.contract.errors.RunError` for a failed run (with the results so far
    in ``.results``). Ctrl-C (SIGINT; also SIGTERM, SIGHUP, a notebook's stop button) stops
    the run between two steps, never inside an FMU, frees every FMU instance and raises
    :class:`~quadtrack.orchestration.cosim.InterruptedRun`, a KeyboardInterrupt and a
    RunError (an ``Interrupted``), with the rows recorded up to the step it stopped at in
    ``.results``."""
    # the CLI's options take these as text and check them in argparse; here the same rules
    # (validate.positive, ...) check them as Python values before anything loads
    stop_time = _check.positive(stop_time, "stop_time")
    step = _check.positive(step, "step")
    start_time = _check.finite(start_time, "start_time")
    if output_interval is not None:
        output_interval = _check.positive(output_interval, "output_interval")
    if max_retries is not None:
        max_retries = _check.whole(max_retries, "max_retries", 0)
    if output_variables is not None:
        output_variables = list(_check.names(output_variables, "output_variables"))
    qualified_names = _check.choice(qualified_names, "qualified_names")
    lim = Limits(limits, how="limits={{'{name}': N}}")
    from quadtrack.orchestration.fmi.archive import archives_bounded

    # every layer a limit names: the archive limits hold while this call reads its archives
    # (the system's .ssp, its FMUs: all read and extracted by load)
    with archives_bounded(lim.archives()):
        sys_ = load(system, parameters, start_values)
    request = RunRequest.of(sys_, stop_time, output_variables=output_variables,
                            input_table=None if input is None else _input_table(input),
                            max_retries=max_retries, limits=lim, step=step,
                            output_interval=output_interval, mode=mode,
                            start_time=start_time, qualified_names=qualified_names,
                            rates=rates)
    warning = request.unbound_warning()
    if warning:
        _log.warning("%s", warning)
    try:
        res = request.named(request.run())
    except RunError as exc:  # InterruptedRun (a KeyboardInterrupt too), MasterError: the rows
        if exc.results is not None:  # recorded so far, named as a whole run's are
            exc.results.meta["units"] = sys_.units()
            exc.results = request.named(exc.results)
        raise
    res.meta.update(_provenance(system, sys_, parameters, start_values, start_time=start_time,
                                stop_time=stop_time, step=step,
                                output_interval=output_interval, mode=mode))
    return res


def _provenance(system, loaded: System, parameters, start_values, **grid) -> dict:
    """What made a run, for ``Results.meta``: the system as asked for and as loaded, the
    parameter sets in order, the start values, the grid (s), and the versions that ran it."""
    import platform
    from importlib.metadata import PackageNotFoundError, version

    def installed(name: str) -> str:
        try:
            return version(name)
        except PackageNotFoundError:
            return "not installed"

    import quadtrack

    source = system.name if isinstance(system, System) else str(system)
    return {"source": source,
            "parameters": [str(p) for p in ([parameters] if isinstance(parameters, str | Path)
                                            else parameters or ())],
            "start_values": {str(k): v for k, v in (start_values or {}).items()},
            **grid,
            "versions": {"quadtrack": quadtrack.__version__, "python": platform.python_version(),
                         "fmpy": installed("fmpy"), "numpy": np.__version__}}


def _as_results(results) -> Results:
    """``results`` as :class:`Results`: itself, or a DataFrame with a ``time`` column (one of
    ``Results.to_pandas`` or ``pandas.read_csv`` of a result file)."""
    if isinstance(results, Results):
        return results
    if hasattr(results, "columns") and hasattr(results, "to_numpy"):
        return Results.from_pandas(results)
    raise UsageError("plot takes Results (quadtrack.simulate's) or a pandas DataFrame with a "
                     f"'time' column, not {type(results).__name__}")


def plot(results, file=None, *, title: str = "", signals=None):
    """Plot every recorded signal of ``results`` over time, at most six panels per figure
    (position, attitude, distance, thrust and torques first), each axis with its unit.

    ``results``: :class:`Results` or a pandas DataFrame with a ``time`` column (s), as
    ``res.to_pandas()`` or ``pandas.read_csv("result.csv")`` give; ``signals``: only these
    columns (an unknown name: a KeyError naming the nearest). Without ``file``: the
    matplotlib Figures (a notebook shows them). With ``file`` (``.png``, ``.svg`` or
    ``.pdf``): write them there (more than one figure: ``<stem>-2.png``, ..., or the pages of
    one PDF) and return the paths written."""
    from quadtrack.orchestration.analysis.plots import signal_figures, write_signal_plots

    res = _as_results(results)
    if signals is not None:
        res = res.select([signals] if isinstance(signals, str) else signals)
    if file is None:
        return signal_figures(res, title)
    return write_signal_plots(res, file, title)


def fmpy_parameter_set(package):
    """The ``parameter_set`` that makes fmpy's ``simulate_ssp`` apply the parameter values of
    an SSP package written by ``quadtrack export-ssp`` (fmpy 0.3.32 reads no parameter
    binding of the file, so without it the run is the FMUs' defaults: another scenario).
    ``package``: the ``.ssp`` path; an ``fmpy.ssp.ssd.ParameterSet`` whose parameters are
    named ``Component.parameter``, one per value of the package's ``resources/<Component>.ssv``
    files::

        from fmpy.ssp.simulation import simulate_ssp
        simulate_ssp("heavy.ssp", parameter_set=quadtrack.fmpy_parameter_set("heavy.ssp"))

    UsageError for a file that is not such a package."""
    import zipfile

    from fmpy.ssp.ssd import ParameterSet, read_ssv

    path = Path(package)
    try:
        members = zipfile.ZipFile(path).namelist()
    except (OSError, zipfile.BadZipFile) as exc:
        raise UsageError(f"{path}: not a readable SSP package ({exc})") from None
    values = ParameterSet(name=path.stem)
    for member in members:
        if member.startswith("resources/") and member.endswith(".ssv"):
            component = member.rpartition("/")[2].removesuffix(".ssv")
            for p in read_ssv(str(path), resource=member).parameters:
                p.name = f"{component}.{p.name}"
                values.parameters.append(p)
    return values


def batch(system, table, stop_time: float = 8.0, step: float = 1e-3,
          output_interval: float = 0.01, *, parameters=(), mode: str = "gauss-seidel",
          requirements=None, records: bool = False, engine: str = "batch",
          threads: int | None = None, rho_d: float | None = None, band: float | None = None):
    """Run ``system`` once per row of ``table`` (a pandas DataFrame whose columns are
    ``Component.parameter`` names, one parameter set per row) and return a DataFrame of the
    runs, indexed as ``table``: its parameters, ``status`` (``ok``/``failed``), ``error``,
    the run figures of a campaign (``settle_time_s``, ``overshoot_m``, ...; docs/campaigns.md)
    and, for each requirement, its robustness ``req.NAME``; with ``records`` the pair
    ``(runs, [Results or None per row])``.

    ``system``, ``parameters``: as :func:`simulate` (a short name, a path or a
    :class:`System`; parameter sets applied before each row's values); ``stop_time``,
    ``step``, ``output_interval`` in s (from t = 0); ``requirements``: ``{name: "STL"}``
    (the campaign specs' fragment and signals, docs/campaigns.md); ``rho_d``, ``band`` (m):
    the figures' desired distance and band (default the campaigns'). ``engine``: ``batch``
    steps every row in C at once (the batched runner: each run equals :func:`simulate` bit
    for bit; a system that cannot run batched runs on the FMU path, logged as a warning),
    ``fmu`` runs each through the master; ``threads``: the batch's threads (default: this
    process's cores). ``runs.attrs["engine"]`` says which engine ran. UsageError for bad
    input, before anything runs."""
    import pandas as pd

    from quadtrack.orchestration.analysis import metrics
    from quadtrack.orchestration.campaigns import requirements as stl
    from quadtrack.orchestration.cosim.batch import run_batch

    if not isinstance(table, pd.DataFrame):
        raise UsageError(f"table: expected a pandas DataFrame of parameter sets, got "
                         f"{type(table).__name__}")
    bad = [c for c in table.columns if not isinstance(c, str) or "." not in c]
    if bad:
        raise UsageError(f"table: columns must be Component.parameter names, got {bad}")
    sys_ = system if isinstance(system, System) else load(system, parameters)
    rho_d = metrics.RHO_D if rho_d is None else rho_d
    band = metrics.RHO_BAND if band is None else band
    reqs = stl.parse([{"name": k, "stl": v} for k, v in (requirements or {}).items()],
                     {sys_.name: [c for c, _, _ in sys_.output_columns()]},
                     stop_time=stop_time, period=output_interval, rho_d=rho_d, band=band)
    samples = [{k: (v.item() if hasattr(v, "item") else v) for k, v in row.items()}
               for row in table.to_dict(orient="records")]
    got = run_batch(sys_, samples, stop_time, step, output_interval, mode, engine=engine,
                    threads=threads)
    # every run's requirements at once (arrays over the runs, campaigns/stl.py)
    evaluated, _ = stl.evaluate_many(reqs, [None if isinstance(o, Exception) else o
                                            for o in got.outcomes], rho_d, band, output_interval)
    rows = []
    for sample, outcome, req_values in zip(samples, got.outcomes, evaluated, strict=True):
        row = dict(sample, status="ok", error=None)
        if isinstance(outcome, Exception):
            row.update(status="failed", error=f"{type(outcome).__name__}: {outcome}")
            row.update(dict.fromkeys(metrics.FIGURES, np.nan))
            row.update(dict.fromkeys((r.column for r in reqs), np.nan))
        else:
            row.update(metrics.figures(outcome, rho_d, band))
            row.update(req_values)
        rows.append(row)
    runs = pd.DataFrame(rows, index=table.index)
    runs.attrs["engine"] = got.engine
    if not records:
        return runs
    return runs, [None if isinstance(o, Exception) else o for o in got.outcomes]


def campaign_specs() -> list[str]:
    """The short names of the shipped campaign specs (``"robustness"``, ...), for
    :func:`campaign` and ``quadtrack campaign``."""
    from quadtrack.orchestration.catalog import shipped_specs

    return list(shipped_specs())


def campaign(spec, out=None, *, samples: int | None = None, stop_time: float | None = None,
             workers: int | None = None, save_traces: bool = False,
             recheck_files: bool = False) -> Path:
    """Run the Monte-Carlo campaign ``spec`` (a shipped spec's short name, or a ``.toml``
    path; docs/campaigns.md) into the folder ``out`` and write its report; the folder.

    ``samples`` and ``stop_time`` (s) replace the spec's for a quick try; ``out`` defaults to
    ``out/campaigns/<name>`` (with ``-n<samples>``, ``-t<stop_time>``); ``workers``: local
    Dask worker processes (default one per core; ``0`` runs serially in this process).
    Running again on the same folder resumes; ``recheck_files``: a folder whose recorded files
    changed (an FMU rebuilt, an .ssv edited) is rechecked, a sample of its runs again with the
    current files and every value compared bit for bit, instead of refused (docs/campaigns.md,
    "Rechecking changed files"). :func:`campaign_runs` reads the results."""
    from quadtrack.orchestration.build import ensure_fmus
    from quadtrack.orchestration.campaigns.engine import run_campaign
    from quadtrack.orchestration.campaigns.report import write_campaign_report
    from quadtrack.orchestration.campaigns.spec import load_spec
    from quadtrack.orchestration.catalog import default_out, spec_path

    if samples is not None:
        samples = _check.whole(samples, "samples", 1)
    if stop_time is not None:
        stop_time = _check.positive(stop_time, "stop_time")
    # the CLI's --workers rule (negative refused, capped at the cores), in one place
    workers = Limits().workers(workers, "workers", _log.warning)
    save_traces = _check.choice(save_traces, "save_traces")
    recheck_files = _check.choice(recheck_files, "recheck_files")
    if not isinstance(spec, str | Path):
        raise UsageError(f"spec: expected a shipped spec's name or a path to a .toml, not "
                         f"{spec!r}")
    path = spec_path(spec)
    ensure_fmus()
    loaded = load_spec(path, samples=samples, stop_time=stop_time)
    folder = Path(out) if out is not None else default_out(loaded.name, samples, stop_time)
    run_campaign(loaded, folder, workers=workers, save_traces=save_traces,
                 recheck_files=recheck_files)
    write_campaign_report(folder)
    return folder


def campaign_runs(folder):
    """The stored runs of the campaign in ``folder`` as a pandas DataFrame: one row per
    (sample, system), with ``status``, the sampled parameters and the run figures
    (``settle_time_s``, ``overshoot_m``, ...; docs/campaigns.md lists the columns)."""
    from quadtrack.orchestration.campaigns import store

    return store.read_runs(Path(folder)).to_pandas()


def is_shipped_name(system) -> bool:
    """True if ``system`` names a shipped system (short name or its file)."""
    if isinstance(system, System):
        return False
    name = str(system)
    return name.removesuffix(".ssd") in shipped() or is_shipped(name)


__all__ = ["Results", "System", "campaign", "campaign_runs", "campaign_specs",
           "fmpy_parameter_set", "parameter_sets", "load", "plot", "simulate", "swap", "systems"]
