"""Reference results next to each FMU, in the FMI cross-check layout.

``<Name>_in.csv`` (time + inputs, for FMUs with inputs), ``<Name>_ref.csv`` (time + outputs) and
``<Name>_ref.opt``. The outputs come from the in-process model driven by the same inputs with
the sampling fmpy's ``simulate_fmu`` uses for Co-Simulation: t_k = START + k·STEP, inputs
applied at t_k, one ``doStep(t_k, h)`` with h = t_{k+1} − t_k (as fmpy computes it, so not
always STEP to the last bit), outputs read at t_k + h (so a feedthrough block's output at
t_k + h is computed from its state at t_k + h and the inputs of t_k).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

from quadtrack.contract.signals import (
    ATTITUDE_REFERENCE,
    DISTURBANCE,
    MEASUREMENT,
    STATE,
    TARGET,
    THRUST_TORQUES,
)

from . import blocks

START, STOP, STEP = 0.0, 2.0, 1e-3
REL_TOL = 1e-9


def _state(t: float) -> list[float]:
    """A smooth, physically plausible 12-state trajectory near the ground target (SI units)."""
    tx, ty = t, math.sin(t)
    r, w = 1.8, 0.5
    x, y, z = tx + r * math.cos(w * t), ty + r * math.sin(w * t), 1.0 + 0.2 * math.sin(t)
    vx = 1.0 - r * w * math.sin(w * t)
    vy = math.cos(t) + r * w * math.cos(w * t)
    vz = 0.2 * math.cos(t)
    phi, theta, psi = 0.1 * math.sin(2 * t), 0.15 * math.cos(1.5 * t), 0.5 + 0.3 * t
    return [x, y, z, vx, vy, vz, phi, theta, psi,
            0.2 * math.cos(2 * t), -0.225 * math.sin(1.5 * t), 0.3]


def _target(t: float) -> list[float]:
    return [t, math.sin(t), 0.0, 1.0, math.cos(t), 0.0, 0.0, -math.sin(t), 0.0]


def reference_signals(t: float) -> dict[str, float]:
    """Every contract signal's reference value at time ``t`` (s), by name: the state near the
    ground target, the target itself, hover thrust with small torques, slowly moving attitude
    references, the paper's disturbance and a sensor's messages about the target."""
    from quadtrack.plant.disturbance import paper_disturbance

    values = dict(zip(STATE, _state(t), strict=True))
    values.update(zip(TARGET, _target(t), strict=True))
    values.update(zip(THRUST_TORQUES, (0.5 * 9.8 * (1.0 + 0.05 * math.sin(2 * t)),
                                       2e-3 * math.sin(3 * t), -1.5e-3 * math.cos(2 * t),
                                       1e-3 * math.sin(t)), strict=True))
    values.update(zip(ATTITUDE_REFERENCE, (0.05 * math.sin(t), -0.05 * math.cos(t), math.pi / 3),
                      strict=True))
    values.update(zip(DISTURBANCE, paper_disturbance(t), strict=True))
    values.update(zip(MEASUREMENT, _measurement(t), strict=True))
    return values


def _measurement(t: float) -> list[float]:
    """A sensor's message at ``t`` (s): the ground target sampled at 50 Hz, available 10 ms
    later, with a deterministic wobble for noise and every 7th sample lost."""
    period, latency = 0.02, 0.01
    k = math.floor((t - latency) / period + 1e-9)
    if k < 0:
        return [0.0, 0.0, 0.0, 0.0, t]
    taken = k * period
    valid = 0.0 if k % 7 == 3 else 1.0
    src = taken if valid else taken - period  # a lost sample holds the last valid position
    pos = [q + 0.01 * math.sin(37.0 * src + i) for i, q in enumerate(_target(src)[:3])]
    return [*pos, valid, t - taken]


def block_inputs(block, t: float) -> list[float]:
    """The reference input vector of ``block`` at time ``t`` (s), in its input order: the
    contract signal of each input's name, an input outside the contract at its start value."""
    if not block.inputs:
        return []
    values = reference_signals(t)
    return [values.get(s.name, s.start) for s in block.inputs]


def input_signal(name: str, t: float) -> list[float]:
    """The reference input vector of the registered block ``name`` at time ``t`` (s)."""
    return block_inputs(blocks.entry(name).block, t)


def reference_run(spec: blocks.Entry, stop: float = STOP, step: float = STEP):
    """(times, inputs, outputs) of the in-process model under fmpy's Co-Simulation sampling."""
    block = spec.block
    model = spec.model_class()
    n = int(round((stop - START) / step))
    times = [START + k * step for k in range(n + 1)]
    inputs = [block_inputs(block, t) for t in times]
    outputs = [model.outputs(times[0], inputs[0])]
    for k in range(n):
        u = inputs[k]
        h = times[k + 1] - times[k]  # what fmpy passes to doStep (not always `step` exactly)
        model.advance(times[k], u, h)
        outputs.append(model.outputs(times[k] + h, u))  # the inputs are still those of t_k
    return times, inputs, outputs


def _write_csv(path: Path, names, times, rows) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time", *names])
        for t, r in zip(times, rows, strict=True):
            w.writerow([repr(t), *(repr(float(v)) for v in r)])


def write_reference(spec: blocks.Entry, outdir: Path) -> list[Path]:
    """Write the reference files of ``spec`` into ``outdir``; returns their paths."""
    block = spec.block
    times, inputs, outputs = reference_run(spec)
    out = []
    if block.inputs:
        p = outdir / f"{spec.name}_in.csv"
        _write_csv(p, block.input_names, times, inputs)
        out.append(p)
    p = outdir / f"{spec.name}_ref.csv"
    _write_csv(p, block.output_names, times, outputs)
    out.append(p)
    opt = outdir / f"{spec.name}_ref.opt"
    opt.write_text(f"StartTime,    {START}\nStopTime,     {STOP}\nStepSize,     {STEP}\n"
                   f"RelTol,       {REL_TOL}\n")
    out.append(opt)
    return out
