"""The in-process runner: every block's model class called directly, fixed step, no FMI.

It runs the same schedules as the co-simulation master (:mod:`.schedule`: Gauss-Seidel by
default, Jacobi on request) on the same time grid (:mod:`.grid`), so the two give the same
trajectories at the same times. Inputs are wired by name:
each input takes the output of the same name (docs/interfaces.md), or, where two blocks have
that output, the one the system's links choose (fmus/blocks.py); such outputs are recorded as
``Block.output``, as the master records them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from quadtrack.contract.variables import DivergenceError, InputError
from quadtrack.fmus import blocks as registry

from .errors import Interrupted, SimulationError
from .grid import check_record_size, grid_time, is_recorded, time_grid
from .results import Results
from .schedule import causal_order, check_mode, rate_multiples
from .stop import StopRequest


def build_models(system: str, params: dict[str, dict[str, float]] | None = None) -> list:
    """The model objects of the registered ``system`` (fmus/blocks.py), each built with its
    values in ``params`` (``{block name: {parameter: value}}``; defaults for the rest)."""
    params = params or {}
    return [e.model_class(**params.get(e.name, {})) for e in registry.system(system)]


class Wiring(NamedTuple):
    """The blocks of a run in causal order and where each input comes from.

    ``order``: the models; ``names``: the recorded column names ("time" first);
    ``sources[i][j]``: (block index, output position) feeding input j of block i, or None for
    an unconnected input, which keeps its start value ``starts[i][j]``; ``feedthrough[i]``:
    block i's outputs depend on its inputs."""

    order: list
    names: list[str]
    sources: list[list]
    starts: list[list[float]]
    feedthrough: list[bool]


def wire(blocks, system: str) -> Wiring:
    """The :class:`Wiring` of ``blocks`` (model objects) as the registered ``system``'s
    connections and links join them (fmus/blocks.py), in the causal order of
    orchestration/cosim/schedule.py."""
    by_name = {m.block.name: m for m in blocks}
    links = [(p, r) for p, r in registry.links(system) if p in by_name and r in by_name]
    connections = registry.connections([m.block for m in blocks], links, system=system)
    source = {(r, n): p for p, n, r, _ in connections}
    edges = [(p, r) for p, _, r, _ in connections]
    order = [by_name[n] for n in causal_order(
        list(by_name), {n: m.block.direct_feedthrough for n, m in by_name.items()}, edges)]
    count: dict[str, int] = {}
    for m in blocks:
        for n in m.block.output_names:
            count[n] = count.get(n, 0) + 1
    names = ["time"]
    slots = {}  # (block, output name) -> (block index, position)
    for i, a in enumerate(order):
        for j, n in enumerate(a.block.output_names):
            slots[(a.block.name, n)] = (i, j)
            names.append(n if count[n] == 1 else f"{a.block.name}.{n}")
    sources = [[slots.get((source.get((a.block.name, s.name)), s.name)) for s in a.block.inputs]
               for a in order]
    return Wiring(order, names, sources, [[s.start for s in a.block.inputs] for a in order],
                  [a.block.direct_feedthrough for a in order])


def simulate_models(models, system: str, stop_time: float, step: float = 1e-3,
        output_interval: float | None = None, mode: str = "gauss-seidel",
        name: str | None = None, rates: dict | None = None) -> Results:
    """Simulate the model objects ``models`` (see :func:`build_models`), wired as the
    registered ``system`` (whose links also settle which of two outputs of the same name an
    input reads), from t = 0 to ``stop_time`` (s) at the fixed step ``step`` (s), in the
    co-simulation ``mode`` of :mod:`.schedule`, on the time grid of :mod:`.grid` (a step that
    does not divide the run is refused: GridError). Records every output of every block each
    ``output_interval`` (s, rounded to a multiple of ``step``; default every step) and the
    last point. ``name``: the run's name in messages and ``meta`` (default ``system``).
    ``rates`` (``{block: Hz}``): blocks at their own rate, as the master runs them
    (:mod:`.schedule`: a block takes its inputs and gives new outputs at the steps its rate
    multiple divides, holds them between, and advances over its own step).
    Raises :class:`SimulationError` (with the partial results) if a block rejects an input
    or its state diverges, and :class:`~.errors.Interrupted` between two steps when the
    process received a stop signal (:mod:`quadtrack.process`; a pool worker, whose signals
    do not raise).
    """
    name = name or system
    n_steps, every, n_rows = time_grid(0.0, stop_time, step, output_interval)
    jacobi = check_mode(mode) == "jacobi"
    # every model follows quadtrack.contract.protocol.Model: outputs(t, u) pure, advance(t, u, h)
    order, names, wiring, starts, feed = wire(list(models), system)
    check_record_size(n_rows, len(names))
    multiples = rate_multiples(rates, step, [a.block.name for a in order])
    mult = [multiples.get(a.block.name, 1) for a in order]
    stop = StopRequest()
    outs = [None] * len(order)
    ins = [list(s) for s in starts]
    rows = np.empty((n_rows, len(names)))
    r = 0

    def gather(i):
        u = ins[i]
        for j, src in enumerate(wiring[i]):
            if src is not None:
                u[j] = outs[src[0]][src[1]]
        return u

    k = 0
    indices = range(len(order))
    # where each block's last step ended: (k - 1)·step + step at equal rates, as the master's
    # FMUs are after doStep((k − 1)·step, step), not always k·step to the last bit
    own = [0.0] * len(order)
    now = [True] * len(order)
    try:
        if jacobi:  # initial outputs in causal order at t0, then every block reads old outputs
            for i in indices:
                outs[i] = order[i].outputs(0.0, gather(i) if feed[i] else ins[i])
            for i in indices:
                gather(i)
        for k in range(n_steps + 1):
            t = k * step
            for i, a in enumerate(order):
                now[i] = k % mult[i] == 0  # its step: new outputs; else they hold
                if now[i]:
                    outs[i] = a.outputs(own[i], ins[i] if jacobi or not feed[i] else gather(i))
            if is_recorded(k, every, n_steps):
                row = [grid_time(0.0, step, k, n_steps, stop_time)]
                for o in outs:
                    row.extend(o)
                rows[r] = row
                r += 1
            if k == n_steps:
                break
            if stop.signum:
                signum = stop.acted()
                raise Interrupted(signum, t, Results(names, rows[:r], meta={
                    "scenario": name, "partial": True}))
            if jacobi:  # every block steps with its new inputs
                for i in indices:
                    if now[i]:
                        gather(i)
            for i, a in enumerate(order):
                if now[i]:
                    h = step * mult[i]
                    a.advance(t, ins[i] if jacobi or feed[i] else gather(i), h)
                    own[i] = t + h
    except (DivergenceError, InputError, ZeroDivisionError, ValueError, OverflowError) as exc:
        partial = Results(names, rows[:r], meta={"scenario": name, "partial": True})
        raise SimulationError(f"{name}: stopped at t={k * step:.6g} s: {exc}",
                              partial) from exc
    meta = {"scenario": name, "step": step, "runner": "inprocess", "mode": mode}
    if any(m > 1 for m in mult):
        meta["rates"] = {a.block.name: 1.0 / (m * step) for a, m in zip(order, mult, strict=True)
                         if m > 1}
    return Results(names, rows[:r], meta=meta)


__all__ = ["Wiring", "build_models", "simulate_models", "wire"]
