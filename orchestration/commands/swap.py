"""``quadtrack check`` (does an FMU fit a block's contract) and ``quadtrack swap`` (a system
file with one block's FMU replaced, a foreign FMU's names mapped to ours)."""

from __future__ import annotations

from ..catalog import swap
from ..catalog.fit import FitError, check, parse_map


def _show(error: FitError):
    """The check's table on stdout, then the one-line error (the CLI's boundary prints it)."""
    print(error.table)
    return FitError(error.line, "")


def cmd_check(args) -> int:
    """The table of ``FMU`` as ``--as BLOCK``; exit 0 when it fits, 2 (with the reason)
    when a signal is missing or of another causality, type or unit."""
    fit = check(args.fmu, args.block, parse_map(args.map))
    print(fit.table())
    problems = fit.problems()
    if problems:
        raise FitError(f"{args.fmu.name} does not fit {args.block}: {len(problems)} "
                       f"signal(s) {', '.join(f'{r.ours} ({r.verdict})' for r in problems)}",
                       "")
    mapped = sum(r.verdict == "mapped" for r in fit.rows)
    print(f"{args.fmu.name} fits {args.block}" + (f" with {mapped} mapped name(s)" if mapped
                                                   else ""))
    return 0


def cmd_swap(args) -> int:
    """``SYSTEM`` with ``COMPONENT`` running ``FMU``, written to ``--out`` after the check
    and a load of the result; nothing is written when either fails."""
    try:
        out = swap(args.system, args.component, args.fmu, args.out, parse_map(args.map),
                   accept_units=args.accept_units, block=args.block)
    except FitError as exc:
        raise _show(exc) from None
    print(f"wrote {out}: {args.system} with {args.component} running {args.fmu.name}"
          + (f" ({len(args.map)} name(s) mapped)" if args.map else ""))
    print(f"run it: quadtrack simulate {out}")
    return 0
