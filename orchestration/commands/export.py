"""``quadtrack export-ssp SYSTEM OUT.ssp``: a system as a self-contained SSP package."""

from __future__ import annotations

from quadtrack.contract.errors import UsageError

from ..build import ensure_fmus
from ..catalog import is_shipped, load, parameter_path, system_path
from ..cosim import export_ssp, file_problem
from ..cosim.schedule import check_rates, parse_rates
from .simulate import start_value_pairs


def cmd_export_ssp(args) -> int:
    """Load the system as ``quadtrack simulate`` does (short name, .ssd, .ssp or .fmu; the
    parameter sets and start values applied), then write it with its FMUs and parameter sets
    into ``args.out`` (:func:`~quadtrack.orchestration.cosim.package.export_ssp`)."""
    path = system_path(args.system)
    sets = [parameter_path(p) for p in args.parameters or []]
    start = start_value_pairs(args.start_values)
    rates = parse_rates(args.rate)
    out = args.out
    if out.suffix.lower() != ".ssp":
        raise UsageError(f"{out}: the package must be a .ssp file")
    # the one writer's checks (exit 2 before anything loads): a folder, a missing or
    # unwritable folder, the package it is written from, a FIFO or device passes
    problem = file_problem(out, "OUT", [path, *sets], input_suffixes=())
    if problem:
        raise UsageError(problem)
    if is_shipped(path):
        ensure_fmus()
    system = load(path, sets, start)
    out = export_ssp(system, out, start_time=args.start_time, stop_time=args.stop_time,
                     rates=check_rates(rates, system.components, "--rate"))
    n_fmus = len({c.fmu.path for c in system.components.values()})
    n_values = sum(len(c.parameters) for c in system.components.values())
    n_comps = len(system.components)
    print(f"wrote {out}: {system.name}, {n_comps} component{'s' * (n_comps != 1)}, {n_fmus} "
          f"FMU{'s' * (n_fmus != 1)}, {n_values} parameter value{'s' * (n_values != 1)}, "
          f"default experiment {args.start_time:g} to {args.stop_time:g} s")
    if n_values:  # fmpy 0.3.32 reads no binding of the file: say it where it matters
        print(f"note: fmpy's simulate_ssp ignores these parameter values (it reads no binding "
              f"of the file); apply them with simulate_ssp('{out}', "
              f"parameter_set=quadtrack.fmpy_parameter_set('{out}'))")
    return 0
