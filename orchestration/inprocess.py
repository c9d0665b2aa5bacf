"""The in-process runner: every block's model class called directly, fixed step, no FMI.

It runs the same schedules as the co-simulation master (orchestration/schedule.py: Gauss-Seidel
by default, Jacobi on request), so the two give the same trajectories. Inputs are wired by name:
each input takes the output of the same name (docs/interfaces.md).
"""

from __future__ import annotations

import numpy as np

from controllers import APFPC, SMC2, STSM
from controllers.estimator import TargetEstimator
from plant import Disturbance, Quadrotor, Target
from plant.sensor import TargetSensor
from plant.variables import DivergenceError, InputError

from .results import Results
from .scenarios import Scenario
from .schedule import causal_order, check_mode

MODEL_CLASSES = {cls.block.name: cls for cls in (Quadrotor, Target, Disturbance, APFPC, STSM, SMC2,
                                                 TargetSensor, TargetEstimator)}
SYSTEM_BLOCKS = {
    "pcstsm": ("TargetTrajectory", "PaperDisturbance", "QuadrotorPlant",
               "APFPCPositionController", "STSMAttitudeController"),
    "smc2": ("TargetTrajectory", "PaperDisturbance", "QuadrotorPlant", "SMC2Controller"),
}

class SimulationError(RuntimeError):
    """A block failed during a run. ``results`` holds everything recorded before it."""

    def __init__(self, message: str, results: Results | None = None):
        super().__init__(message)
        self.results = results

class _Adapter:
    """Gives every model the same three calls: ``out(t, u)``, ``advance(dt, u)``."""

    __slots__ = ("name", "model", "block", "out", "advance")

    def __init__(self, name, model):
        self.name, self.model, self.block = name, model, model.block
        if isinstance(model, Quadrotor):
            self.out = lambda t, u: model.outputs()
            self.advance = model.step
        elif isinstance(model, (Target, Disturbance)):
            self.out = lambda t, u: model.outputs(t)
            self.advance = lambda u, dt: None
        else:
            self.out = lambda t, u: model.outputs(u)
            self.advance = lambda u, dt: model.advance(dt)

def build_models(scenario: Scenario) -> list:
    """The model objects of ``scenario``'s system, with its parameter values."""
    return [MODEL_CLASSES[name](**scenario.params.get(name, {}))
            for name in SYSTEM_BLOCKS[scenario.controller]]

def run(scenario: Scenario, step: float = 1e-3, output_interval: float | None = None,
        stop_time: float | None = None, models=None, mode: str = "gauss-seidel") -> Results:
    """Simulate ``scenario`` from t = 0 to ``stop_time`` (s) at the fixed step ``step`` (s),
    with the co-simulation ``mode`` of orchestration/schedule.py.

    Records every output of every block each ``output_interval`` (s, a multiple of ``step``;
    default: every step). Raises :class:`SimulationError` (with the partial results) if a
    block rejects an input or its state diverges.
    """
    stop = scenario.stop_time if stop_time is None else stop_time
    n_steps = int(round(stop / step))
    every = 1 if output_interval is None else max(1, int(round(output_interval / step)))
    jacobi = check_mode(mode) == "jacobi"
    adapters = [_Adapter(m.block.name, m) for m in (models or build_models(scenario))]
    by_name = {a.name: a for a in adapters}
    producer = {n: a.name for a in adapters for n in a.block.output_names}
    edges = [(producer[n], a.name) for a in adapters for n in a.block.input_names if n in producer]
    order = [by_name[n] for n in causal_order(
        [a.name for a in adapters], {a.name: a.block.direct_feedthrough for a in adapters}, edges)]
    names = ["time"]
    slots = {}  # output name -> (adapter index, position)
    for i, a in enumerate(order):
        for j, n in enumerate(a.block.output_names):
            if n in slots:
                raise ValueError(f"output {n} is produced by two blocks")
            slots[n] = (i, j)
            names.append(n)
    # inputs wired by name; an unconnected input keeps its start value
    wiring = [[slots.get(s.name) for s in a.block.inputs] for a in order]
    starts = [[s.start for s in a.block.inputs] for a in order]
    feed = [a.block.direct_feedthrough for a in order]
    outs = [None] * len(order)
    ins = [list(s) for s in starts]
    rows = np.empty((n_steps // every + 1, len(names)))
    r = 0

    def gather(i):
        u = ins[i]
        for j, src in enumerate(wiring[i]):
            if src is not None:
                u[j] = outs[src[0]][src[1]]
        return u

    k = 0
    blocks = range(len(order))
    try:
        if jacobi:  # initial outputs in causal order at t0, then every block reads old outputs
            for i in blocks:
                outs[i] = order[i].out(0.0, gather(i) if feed[i] else ins[i])
            for i in blocks:
                gather(i)
        for k in range(n_steps + 1):
            t = k * step
            for i, a in enumerate(order):
                outs[i] = a.out(t, ins[i] if jacobi or not feed[i] else gather(i))
            if k % every == 0:
                row = [t]
                for o in outs:
                    row.extend(o)
                rows[r] = row
                r += 1
            if k == n_steps:
                break
            if jacobi:
                for i in blocks:
                    gather(i)
                for i, a in enumerate(order):
                    if feed[i]:
                        a.out(t, ins[i])  # a feedthrough block steps with its new inputs
                    a.advance(ins[i], step)
            else:
                for i, a in enumerate(order):
                    a.advance(ins[i] if feed[i] else gather(i), step)
    except (DivergenceError, InputError, ZeroDivisionError, ValueError, OverflowError) as exc:
        partial = Results(names, rows[:r], meta={"scenario": scenario.name})
        raise SimulationError(f"{scenario.name}: stopped at t={k * step:.6g} s: {exc}",
                              partial) from exc
    meta = {"scenario": scenario.name, "step": step, "runner": "inprocess", "mode": mode}
    return Results(names, rows[:r], meta=meta)


__all__ = ["SimulationError", "build_models", "run"]
