"""The one style of units on every figure's axes: ``quantity (unit)``, the unit written as a
modelDescription declares it (``m/s2``, ``N.m``, ``kg.m2``) shown with a raised power and a
centred dot (``m/s²``, ``N·m``, ``kg·m²``)."""

from __future__ import annotations

import re

_POWER = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")
_FACTOR = re.compile(r"([^\d\-]+)(-?\d+)?")


def unit_text(unit: str | None) -> str:
    """A modelDescription unit for display: ``"m/s2"`` -> ``"m/s²"``, ``"N.m"`` -> ``"N·m"``;
    ``""``, ``None`` and the dimensionless ``"1"`` -> ``""``."""
    if not unit or unit == "1":
        return ""
    out = []
    for part in re.split(r"([./])", unit):
        if part == ".":
            out.append("·")
        elif part == "/" or not part:
            out.append(part)
        else:
            m = _FACTOR.fullmatch(part)
            out.append(m.group(1) + (m.group(2) or "").translate(_POWER) if m else part)
    return "".join(out)


def axis_label(quantity: str, unit: str | None = "") -> str:
    """``"x", "m"`` -> ``"x (m)"``; without a unit the quantity alone."""
    shown = unit_text(unit)
    return f"{quantity} ({shown})" if shown else quantity




def parameter_unit(name: str) -> str:
    """The unit of a ``Component.parameter`` of a registered block (the component named after
    its block, as in every shipped system), from its ``Parameter`` definition: the value the
    modelDescription declares. ``""`` for anything else."""
    from quadtrack.fmus import blocks

    component, _, parameter = name.partition(".")
    if component not in blocks.registered():
        return ""
    for p in blocks.entry(component).block.parameters:
        if p.name == parameter:
            return p.unit or ""
    return ""


__all__ = ["axis_label", "parameter_unit", "unit_text"]
