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
import importlib
import math
from pathlib import Path

from .blocks import FmuSpec, block_of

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


def input_signal(name: str, t: float) -> list[float]:
    """The reference input vector of FMU ``name`` at time ``t`` (s), in contract order."""
    if name == "QuadrotorPlant":
        from plant.disturbance import paper_disturbance

        return [0.5 * 9.8 * (1.0 + 0.05 * math.sin(2 * t)), 2e-3 * math.sin(3 * t),
                -1.5e-3 * math.cos(2 * t), 1e-3 * math.sin(t), *paper_disturbance(t)]
    if name == "APFPCPositionController":
        return _state(t)[:6] + _target(t)
    if name == "STSMAttitudeController":
        return _state(t)[6:] + [0.05 * math.sin(t), -0.05 * math.cos(t), math.pi / 3]
    if name == "SMC2Controller":
        return _state(t) + _target(t)
    if name == "TargetSensor":
        return _target(t)[:3]
    if name == "TargetEstimator":
        return _measurement(t)
    return []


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


def reference_run(spec: FmuSpec, stop: float = STOP, step: float = STEP):
    """(times, inputs, outputs) of the in-process model under fmpy's Co-Simulation sampling."""
    module = importlib.import_module(spec.module)
    model = getattr(module, spec.model)()
    n = int(round((stop - START) / step))
    times = [START + k * step for k in range(n + 1)]
    inputs = [input_signal(spec.name, t) for t in times]
    outputs = []

    def sample(t, u, provisional=False):
        if spec.kind == "plant":
            return model.outputs()
        if spec.kind == "source":
            return model.outputs(t)
        if provisional:
            saved = model.get_state()
            y = model.outputs(u)
            model.set_state(saved)
            return y
        return model.outputs(u)

    outputs.append(sample(times[0], inputs[0], provisional=True))
    for k in range(n):
        u = inputs[k]
        h = times[k + 1] - times[k]  # what fmpy passes to doStep (not always `step` exactly)
        if spec.kind == "plant":
            model.step(u, h)
        elif spec.kind == "controller":
            model.outputs(u)
            model.advance(h)
        outputs.append(sample(times[k] + h, u))  # a source's time after doStep(t_k, h)
    return times, inputs, outputs


def _write_csv(path: Path, names, times, rows) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time", *names])
        for t, r in zip(times, rows, strict=True):
            w.writerow([repr(t), *(repr(float(v)) for v in r)])


def write_reference(spec: FmuSpec, outdir: Path) -> list[Path]:
    """Write the reference files of ``spec`` into ``outdir``; returns their paths."""
    block = block_of(spec)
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
