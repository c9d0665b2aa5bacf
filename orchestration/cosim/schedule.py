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
"""

from __future__ import annotations

from quadtrack.contract.errors import UsageError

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
