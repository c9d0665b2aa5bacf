"""Does a foreign FMU fit a block's contract (``quadtrack check``, ``quadtrack swap``): each of
the block's inputs and outputs (docs/interfaces.md) against the FMU's variable of that name, or
of the name a mapping gives (``{"their_name": "our_name"}``): its causality, its type and its
unit. What is missing is listed with the FMU's unmatched variables that could be mapped to it.

Units are compared as the modelDescriptions spell them; an FMU that declares none (pythonfmu
0.7 cannot) is taken at its word, with a note. No unit is converted: a differing unit is a
problem to fix in the FMU, or to accept knowingly (``accept_units``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from quadtrack.contract.errors import UsageError

from ..cosim.results import did_you_mean

#: verdicts that stop a swap: the connection could not carry the signal as it means
PROBLEMS = ("missing", "causality", "type", "unit")


class FitError(UsageError):
    """An FMU that does not fit the block it should replace: the one-line reason, and the
    check's ``table`` (``quadtrack check`` and ``swap`` print it before the error line; the
    message of the exception has both)."""

    def __init__(self, line: str, table: str):
        super().__init__(f"{line}\n{table}" if table else line)
        self.line, self.table = line, table


@dataclass(frozen=True)
class Row:
    """One signal of the block: ``ours`` (its contract name), ``role`` (input or output),
    ``unit``; the FMU's variable ``theirs`` that takes it (None: none) and ``verdict``
    (ok, mapped, missing, causality, type, unit) with a ``note``."""

    ours: str
    role: str
    unit: str
    theirs: str | None
    verdict: str
    note: str = ""


@dataclass
class Fit:
    """The check of ``fmu`` against ``block``: a :class:`Row` per signal, and the FMU's inputs
    and outputs that no signal takes (``unused``, name -> causality)."""

    block: str
    fmu: Path
    rows: list[Row]
    unused: dict[str, str] = field(default_factory=dict)

    def problems(self, only=None) -> list[Row]:
        """The rows that stop a swap (of the signals ``only``, when given)."""
        return [r for r in self.rows if r.verdict in PROBLEMS
                and (only is None or r.ours in only)]

    @property
    def ok(self) -> bool:
        return not self.problems()

    def table(self) -> str:
        """The check as a plain-text table, then the mappings that could fix what is
        missing."""
        head = ("signal", "role", "unit", "FMU variable", "verdict")
        body = [(r.ours, r.role, r.unit or "-", r.theirs or "-",
                 r.verdict + (f": {r.note}" if r.note else "")) for r in self.rows]
        widths = [max(len(str(x[i])) for x in (head, *body)) for i in range(4)]
        lines = ["  ".join(str(c).ljust(w) for c, w in zip(row[:4], widths, strict=True))
                 + "  " + row[4] for row in (head, *body)]
        for role in ("input", "output"):
            missing = [r.ours for r in self.rows if r.verdict == "missing" and r.role == role]
            if not missing:
                continue
            candidates = [n for n, c in self.unused.items() if c == role]
            lines.append(f"missing {role}s: {', '.join(missing)}; the FMU's unmatched "
                         f"{role}s: {', '.join(candidates) or 'none'}"
                         + (f" (map them with --map THEIRS=OURS, e.g. --map "
                            f"{candidates[0]}={missing[0]})" if candidates else ""))
        return "\n".join(lines)


def fmu_variables(fmu) -> dict[str, tuple[str, str, str]]:
    """name -> (causality, type, unit) of every variable of the FMU ``fmu``; UsageError for a
    file that is not an FMU."""
    from ..fmi import FmuError, FmuFile

    if not Path(fmu).is_file():  # the FMU layer's own message hints at `make fmus`: ours
        raise UsageError(f"{fmu}: no such FMU file")
    try:
        md = FmuFile(fmu).md
    except FmuError as exc:
        raise UsageError(str(exc) if str(fmu) in str(exc) else f"{fmu}: {exc}") from exc
    out = {}
    for v in md.modelVariables:
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None) or ""
        out[v.name] = (v.causality, v.type, unit)
    return out


def block_of(name: str):
    """The registered :class:`~quadtrack.contract.Block` ``name``; UsageError naming the
    nearest otherwise."""
    from quadtrack.fmus import blocks as registry

    try:
        return registry.entry(name).block
    except KeyError:
        known = registry.registered()
        raise UsageError(f"no block {name!r}{did_you_mean(name, known)}; the blocks: "
                         f"{', '.join(known)}") from None


def parse_map(items) -> dict[str, str]:
    """``{"theirs": "ours"}`` from ``--map THEIRS=OURS`` words; UsageError for a malformed one
    or one that maps two of theirs to one of ours."""
    mapping: dict[str, str] = {}
    for item in items or ():
        theirs, sep, ours = str(item).partition("=")
        if not sep or not theirs or not ours:
            raise UsageError(f"--map {item!r}: expected THEIRS=OURS (the FMU's name, then the "
                             "block's, e.g. tau_roll=U2)")
        mapping[theirs] = ours
    return check_mapping(mapping)


def check_mapping(mapping) -> dict[str, str]:
    """``mapping`` as a dict of names; UsageError if two of the FMU's names map to one of
    ours."""
    mapping = {str(k): str(v) for k, v in dict(mapping or {}).items()}
    seen: dict[str, str] = {}
    for theirs, ours in mapping.items():
        if ours in seen:
            raise UsageError(f"mapping: {seen[ours]!r} and {theirs!r} both map to {ours!r}")
        seen[ours] = theirs
    return mapping


def check(fmu, block: str, mapping=None) -> Fit:
    """The :class:`Fit` of the FMU ``fmu`` as the block ``block`` (a registered block's name)
    with ``mapping`` (``{"their_name": "our_name"}``). UsageError for an unknown block, a
    mapped name the FMU or the block does not have (with the nearest)."""
    contract = block_of(block)
    variables = fmu_variables(fmu)
    mapping = check_mapping(mapping)
    signals = {s.name: ("input", s) for s in contract.inputs}
    signals.update({s.name: ("output", s) for s in contract.outputs})
    for theirs, ours in mapping.items():
        if theirs not in variables:
            raise UsageError(f"mapping {theirs}={ours}: {Path(fmu).name} has no variable "
                             f"{theirs!r}{did_you_mean(theirs, variables)}")
        if ours not in signals:
            raise UsageError(f"mapping {theirs}={ours}: {block} has no input or output "
                             f"{ours!r}{did_you_mean(ours, signals)}")
    by_ours = {ours: theirs for theirs, ours in mapping.items()}
    rows, taken = [], set()
    for name, (role, signal) in signals.items():
        theirs = by_ours.get(name, name if name in variables and name not in mapping else None)
        if theirs is None:
            rows.append(Row(name, role, signal.unit, None, "missing"))
            continue
        taken.add(theirs)
        causality, typ, unit = variables[theirs]
        verdict, note = ("mapped" if theirs != name else "ok"), ""
        if causality != role:
            verdict, note = "causality", f"the FMU's is {causality}"
        elif typ not in ("Real", "Float64"):
            verdict, note = "type", f"the FMU's is {typ}, ours Real"
        elif unit and unit != signal.unit:
            verdict, note = "unit", f"the FMU's is {unit}, ours {signal.unit} (not converted)"
        elif not unit:
            note = f"the FMU declares no unit; ours is {signal.unit}"
        rows.append(Row(name, role, signal.unit, theirs, verdict, note))
    unused = {n: c for n, (c, _, _) in variables.items()
              if c in ("input", "output") and n not in taken}
    return Fit(block, Path(fmu), rows, unused)


__all__ = ["PROBLEMS", "Fit", "FitError", "Row", "block_of", "check", "check_mapping",
           "fmu_variables", "parse_map"]
