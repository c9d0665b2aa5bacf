"""Co-simulation schedules shared by the in-process runner and the FMU master.

Both run the same two schemes at a fixed communication step h, so their results can be
compared one to one:

Gauss-Seidel (default)
    At t_k, in causal order, each block's outputs are computed; a feedthrough block (a
    controller) first takes its inputs from outputs already computed at t_k. Then the inputs of
    the blocks without feedthrough (the plant) are set, and every block advances over
    [t_k, t_k + h]. Loop delay: none beyond the zero-order hold of the plant's inputs over h.

Jacobi
    At t_k every block's outputs are read as they stand after the last step (a feedthrough
    block computes them from its state at t_k and the inputs it was given at t_{k-1}); then all
    inputs are set from those outputs and every block advances. Loop delay: one step h per
    feedthrough block on the path, so measurement → position controller → attitude controller →
    plant sees 2 h of extra delay (2 ms at the default step). Initial outputs are propagated
    in causal order once, at t0, in both schemes.

Rates (multi-rate systems)
    A component may have its own rate (Hz): its communication step is then a whole multiple
    m of the system's base step h (:func:`rate_multiples`). It takes part in the exchange
    and steps, over [t_k, t_k + m h], only at the base steps k with k % m == 0
    (:func:`is_active`, k counted from the start time); between them its inputs are not set
    (it samples them at its own steps) and its outputs are held at the values last read
    (zero-order hold), in both schemes. At equal rates (every m = 1) nothing changes.
"""

from __future__ import annotations

import math

from quadtrack.contract.errors import UsageError

from .errors import GridError

MODES = ("gauss-seidel", "jacobi")


def check_mode(mode: str) -> str:
    """Normalise a mode name (``gs``/``jacobi`` accepted); UsageError otherwise."""
    m = {"gs": "gauss-seidel", "gauss_seidel": "gauss-seidel"}.get(mode, mode)
    if m not in MODES:
        raise UsageError(f"unknown co-simulation mode {mode!r}; choose from {', '.join(MODES)}")
    return m


def causal_order(names, feedthrough, edges) -> list:
    """Order blocks so that every feedthrough block follows the blocks it reads.

    ``names``: block names in their given order; ``feedthrough``: name -> bool; ``edges``:
    (source, destination) pairs of connections. Blocks without feedthrough come first (their
    outputs depend on state and time only), in their given order. Raises ValueError on an
    algebraic loop (a cycle through feedthrough blocks).
    """
    preds = {n: {s for s, d in edges if d == n and s != n} for n in names}
    order = [n for n in names if not feedthrough[n]]
    done = set(order)
    pending = [n for n in names if feedthrough[n]]
    while pending:
        ready = [n for n in pending if preds[n] <= done]
        if not ready:
            raise ValueError("algebraic loop through the feedthrough blocks " + ", ".join(pending))
        for n in ready:
            order.append(n)
            done.add(n)
            pending.remove(n)
    return order


#: how far from a whole number a rate's step, in base steps, may be (rounding of 1/Hz)
RATE_TOLERANCE = 1e-9


def check_rates(rates: dict, names, where: str = "rates") -> dict[str, float]:
    """``rates`` (``{component: Hz}``) as floats, each of a component of ``names`` and a
    positive finite number; GridError (a UsageError) naming ``where`` otherwise."""
    known = list(names)
    out = {}
    for name, hz in (rates or {}).items():
        if name not in known:
            raise GridError(f"{where}: no component {name!r}; the components: "
                            f"{', '.join(known)}")
        try:
            f = float(hz) if not isinstance(hz, bool) else math.nan
        except (TypeError, ValueError):
            f = math.nan
        if not (f > 0 and math.isfinite(f)):
            raise GridError(f"{where}: the rate of {name} must be a positive number of Hz, "
                            f"got {hz!r}")
        out[name] = f
    return out


def rate_multiples(rates: dict, step: float, names, where: str = "rates") -> dict[str, int]:
    """``{component: m}``: each rate of ``rates`` (``{component: Hz}``) as its communication
    step in base steps ``step`` (s), a whole number m >= 1 (1/Hz = m * step to
    :data:`RATE_TOLERANCE`). ``names``: the system's components; ``where`` names the source
    in errors. GridError (a UsageError) for an unknown component, a rate that is not a
    positive finite number, one faster than the base step (m < 1) or whose step is no
    whole multiple of it, each saying what would do."""
    out = {}
    for name, f in check_rates(rates, names, where).items():
        ratio = 1.0 / (f * step)
        m = round(ratio)
        if m < 1 or ratio < 1 - RATE_TOLERANCE:
            raise GridError(f"{where}: {name} at {f:g} Hz would step faster than the base step "
                            f"of {step:g} s ({1 / step:g} Hz); give it at most {1 / step:g} Hz")
        if abs(ratio - m) > RATE_TOLERANCE * m:
            lo, hi = max(1, math.floor(ratio)), math.ceil(ratio)
            raise GridError(f"{where}: {name}'s step at {f:g} Hz ({1 / f:g} s) is not a whole "
                            f"multiple of the base step {step:g} s ({ratio:.6g} steps); "
                            f"choose e.g. {1 / (lo * step):g} or {1 / (hi * step):g} Hz")
        out[name] = m
    return out


def is_active(k: int, m: int) -> bool:
    """True if a component of rate multiple ``m`` exchanges and steps at base step ``k``."""
    return m == 1 or k % m == 0


def parse_rates(items, option: str = "--rate") -> dict[str, float]:
    """``--rate Component=Hz`` words (repeatable) as ``{component: Hz}``; UsageError for a
    malformed word (the values are checked against the system by :func:`rate_multiples`)."""
    out = {}
    for item in items or ():
        name, sep, value = str(item).partition("=")
        name, value = name.strip(), value.strip()
        if not sep or not name or not value:
            raise UsageError(f"{option} {item!r}: expected Component=Hz, e.g. "
                             "STSMAttitudeController=100")
        try:
            out[name] = float(value)
        except ValueError:
            raise UsageError(f"{option} {item!r}: the rate {value!r} is not a number of Hz") \
                from None
    return out
