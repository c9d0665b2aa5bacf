"""The vocabulary every block is described in: parameters, signals and block contracts.

A parameter's default, unit, description and valid range are written once, here or next to the
model that owns it, as a :class:`Parameter`. The model classes validate against it, the FMU build
turns it into ``modelDescription.xml`` variables, and the docs and the CLI print it. Nothing else
restates a default.

This module imports nothing of the project and no FMI library.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property

from .errors import RunError, UsageError


class ParameterError(UsageError):
    """A parameter value is outside its documented range, or not finite (a ValueError too)."""


class InputError(RunError, ValueError):
    """An input value is not finite (NaN or infinite): the run cannot go on."""


def check_inputs(names: tuple[str, ...], values) -> None:
    """Raise :class:`InputError` naming the first non-finite input. Cheap on the happy path."""
    isfinite = math.isfinite
    if isfinite(sum(values)):  # one test for the common case; a sum overflow falls through
        return
    for name, v in zip(names, values, strict=True):
        if not isfinite(v):
            raise InputError(f"input {name}={v!r} is not finite")


class DivergenceError(RunError, ArithmeticError):
    """A model state left the region where the model is defined (non-finite, |theta| >= pi/2...)."""


@dataclass(frozen=True, slots=True)
class Parameter:
    """One block parameter.

    ``min``/``max`` are bounds of the valid range; ``min_open``/``max_open`` make them strict.
    ``kind`` is ``"Real"`` or ``"Integer"`` (FMI type). ``tag`` is the provenance of the default in
    docs/model.md: R recovered from the paper, X reconstructed, S standard literature form.
    ``choices`` lists the meaning of each value of an Integer switch. ``tunable``: the value may
    change between communication steps (FMI variability ``tunable``; the block keeps its state);
    otherwise it is fixed at the end of initialization.
    """

    name: str
    default: float
    unit: str
    description: str
    min: float | None = None
    max: float | None = None
    min_open: bool = False
    max_open: bool = False
    kind: str = "Real"
    tag: str = "R"
    choices: Mapping[int, str] | None = None
    tunable: bool = False

    def bounds_text(self) -> str:
        """The valid range in words, e.g. ``> 0`` or ``in [0, 1]``."""
        parts = []
        if self.min is not None:
            parts.append(("> " if self.min_open else ">= ") + _fmt(self.min))
        if self.max is not None:
            parts.append(("< " if self.max_open else "<= ") + _fmt(self.max))
        if self.choices:
            return "one of " + ", ".join(str(k) for k in self.choices)
        return " and ".join(parts) if parts else "finite"

    def check(self, value: float) -> float:
        """Return ``value`` as float (or int) if valid, else raise :class:`ParameterError`."""
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ParameterError(f"parameter {self.name}={value!r} is not a number") from None
        if not math.isfinite(v):
            raise ParameterError(f"parameter {self.name}={value!r} must be finite")
        if self.kind == "Integer":
            if v != int(v):
                raise ParameterError(f"parameter {self.name}={value!r} must be an integer")
            if self.choices is not None and int(v) not in self.choices:
                raise ParameterError(
                    f"parameter {self.name}={value!r} must be {self.bounds_text()}"
                )
        lo, hi = self.min, self.max
        if lo is not None and (v < lo or (self.min_open and v == lo)):
            raise ParameterError(f"parameter {self.name}={value!r} must be {self.bounds_text()}")
        if hi is not None and (v > hi or (self.max_open and v == hi)):
            raise ParameterError(f"parameter {self.name}={value!r} must be {self.bounds_text()}")
        return int(v) if self.kind == "Integer" else v


@dataclass(frozen=True, slots=True)
class Signal:
    """An input or output signal: contract name, unit, description and start value."""

    name: str
    unit: str
    description: str
    start: float = 0.0


@dataclass(frozen=True, slots=True)
class Relation:
    """A constraint between two parameters, ``left op right`` with op one of ``<``, ``<=``."""

    left: str
    op: str
    right: str

    def holds(self, values: Mapping[str, float]) -> bool:
        a, b = values[self.left], values[self.right]
        return a < b if self.op == "<" else a <= b

    def __str__(self) -> str:
        return f"{self.left} {self.op} {self.right}"


@dataclass(frozen=True)
class Block:
    """The contract of one swappable block (docs/interfaces.md): what an FMU of it exposes.

    ``inputs`` and ``outputs`` are in the order the model's ``outputs``/``advance`` methods
    (:mod:`quadtrack.contract.protocol`) take and return them. ``calculated`` are derived parameters
    (FMI causality calculatedParameter), given as ``(Signal, function(params) -> value)``.
    """

    name: str
    description: str
    inputs: tuple[Signal, ...]
    outputs: tuple[Signal, ...]
    parameters: tuple[Parameter, ...]
    relations: tuple[Relation, ...] = ()
    calculated: tuple = field(default=())
    #: True when outputs depend on the inputs of the same instant (controllers); False when
    #: they depend on state and time only (plant, target, disturbance).
    direct_feedthrough: bool = False

    def __post_init__(self):
        names = [v.name for v in (*self.inputs, *self.outputs, *self.parameters)]
        names += [s.name for s, _ in self.calculated]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"block {self.name}: duplicate variable names {sorted(dup)}")

    @property
    def kind(self) -> str:
        """``"controller"`` (direct feedthrough), ``"source"`` (no inputs: a function of time)
        or ``"plant"`` (inputs, outputs from the state only): derived, never declared."""
        if self.direct_feedthrough:
            return "controller"
        return "plant" if self.inputs else "source"

    @cached_property
    def input_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.inputs)

    @cached_property
    def output_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.outputs)

    @cached_property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    def defaults(self) -> dict[str, float]:
        """Every parameter's default, by name."""
        return {p.name: p.default for p in self.parameters}

    def resolve(self, overrides: Mapping[str, float] | None = None) -> dict[str, float]:
        """Defaults updated by ``overrides``, every value and relation checked.

        Raises :class:`ParameterError` naming the parameter (and its bound) for an unknown name,
        a non-finite or out-of-range value, or a broken relation such as ``rho_min < rho_d``.
        """
        values = self.defaults()
        by_name = {p.name: p for p in self.parameters}
        for name, value in (overrides or {}).items():
            if name not in by_name:
                raise ParameterError(
                    f"{self.name} has no parameter {name!r}; it has {', '.join(by_name)}"
                )
            values[name] = value
        for name, value in values.items():
            values[name] = by_name[name].check(value)
        for rel in self.relations:
            if not rel.holds(values):
                raise ParameterError(
                    f"parameter {rel.left}={values[rel.left]!r} must be {rel.op} "
                    f"{rel.right}={values[rel.right]!r} ({self.name})"
                )
        return values


def _fmt(x: float) -> str:
    return f"{x:g}"
