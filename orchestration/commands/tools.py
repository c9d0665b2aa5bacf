"""``quadtrack build``, ``systems``, ``variables`` and ``linearize``."""

from __future__ import annotations

from pathlib import Path

from ..build import build
from ..catalog import parameter_sets, shipped


def cmd_build(args) -> int:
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
    from ..linearize.cli import run

    return run(args)
