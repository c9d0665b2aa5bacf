"""``quadtrack build``, ``systems``, ``variables`` and ``linearize``."""

from __future__ import annotations

from pathlib import Path

from ..build import build
from ..catalog import parameter_sets, shipped


def cmd_build(args) -> int:
    from quadtrack.contract.errors import UsageError

    from ..cosim import folder_problem

    problem = folder_problem(args.dest, "--dest")
    if problem:
        raise UsageError(problem)
    build(Path(args.dest))
    return 0


def cmd_systems(args) -> int:
    """The shipped systems by short name, one line each, then the parameter sets."""
    systems = shipped()
    width = max(map(len, systems))
    for name, line in systems.items():
        print(f"{name:<{width}}  {line}")
    print(f"\nparameter sets (--parameters NAME): {', '.join(parameter_sets())}")
    return 0


def cmd_variables(args) -> int:
    from ..analysis.variables import variables_markdown

    print(variables_markdown())
    return 0


def cmd_linearize(args) -> int:
    """``quadtrack linearize``: the project's FMUs built first when they are the ones used
    (the default --fmu-dir), as ``simulate`` does; another folder must hold them."""
    from quadtrack.paths import BUILD_DIR

    from ..build import ensure_fmus
    from ..linearize.cli import run

    if not args.no_fmu and Path(args.fmu_dir).resolve() == BUILD_DIR.resolve():
        ensure_fmus()
    return run(args)
