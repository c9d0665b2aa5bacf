"""A target position sensor (docs/model.md §10): sampled, noisy, delayed, with dropouts.

At the sample instants k / rate_hz (taken on the communication grid: the first instant t the
block is advanced from at or after each), the sensor measures the true target position,

    z_k = p_d(t_k) + σ·n_k,   n_k ~ N(0, I₃),   lost with probability ``dropout``,

and the measurement becomes available at t_k + latency_s. Between availabilities the outputs
hold the last one; ``meas_valid`` is 0 before the first and after a lost sample (then the
positions keep the last valid values); ``meas_age`` = t − t_k of the held sample, so an
estimator knows when it was taken. The noise comes from a seeded SplitMix64 generator in pure
Python whose 64-bit state is part of :meth:`TargetSensor.get_state`: same seed, same noise, in
process and through the FMU (get/set/serialize state and reset included). The block follows
:mod:`contract.protocol`: ``outputs(t, u)`` shows what a sample due at ``t`` would give without
drawing it; ``advance(t, u, h)`` draws it.

Inputs (3): ``target_x target_y target_z``. Outputs (5): ``meas_x meas_y meas_z meas_valid
meas_age``.
"""

from __future__ import annotations

import math

from ..contract.signals import MEASUREMENT, take
from ..contract.variables import Block, Parameter, ParameterError, check_inputs

#: Time tolerance (s) of "a sample instant has been reached": far below any step, far above the
#: rounding of a time accumulated over 10⁹ steps.
TIME_EPS = 1e-9
#: Largest number of samples in flight (latency_s · rate_hz); bounds the state's size.
MAX_IN_FLIGHT = 10_000

#: Values of the state before the queue: next_k, the generator (2), the held sample (5), the
#: queue's length; then 5 per slot of the queue.
STATE_HEAD = 9

_MASK64 = (1 << 64) - 1
_TWO32 = float(1 << 32)

SENSOR_PARAMETERS = (
    Parameter("rate_hz", 100.0, "Hz", "sample rate of the sensor", min=0.0, min_open=True,
              max=1e6, tag="S"),
    Parameter("sigma_m", 0.01, "m", "standard deviation of the position noise, per axis",
              min=0.0, max=100.0, tag="S", tunable=True),
    Parameter("latency_s", 0.0, "s", "delay from a sample to its availability", min=0.0,
              max=10.0, tag="S"),
    Parameter("dropout", 0.0, "1", "probability that a sample is lost", min=0.0, max=1.0,
              max_open=True, tag="S", tunable=True),
    Parameter("seed", 1, "1", "seed of the noise generator (same seed, same noise)", min=0,
              max=2**31 - 1, kind="Integer", tag="S"),
)

TARGET_SENSOR = Block(
    name="TargetSensor",
    description="Target position sensor: sampled, Gaussian noise, latency, dropouts, seeded",
    inputs=take("target_x", "target_y", "target_z"),
    outputs=take(*MEASUREMENT),
    parameters=SENSOR_PARAMETERS,
    direct_feedthrough=True,  # a sample taken at t with no latency is output at t
)


# -- the generator: SplitMix64 (a 64-bit counter through an invertible mixing function) -------
def splitmix64(state: int) -> tuple[int, int]:
    """(next state, 64-bit output) of one SplitMix64 draw."""
    state = (state + 0x9E3779B97F4A7C15) & _MASK64
    z = state
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
    return state, z ^ (z >> 31)


def uniform(state: int) -> tuple[int, float]:
    """(next state, u) with u uniform in the open interval (0, 1)."""
    state, z = splitmix64(state)
    return state, ((z >> 11) + 0.5) * 2.0**-53


def gaussian(state: int) -> tuple[int, float]:
    """(next state, n) with n ~ N(0, 1) (Box-Muller, cosine branch: two uniforms per draw)."""
    state, u1 = uniform(state)
    state, u2 = uniform(state)
    return state, math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


def draw_sample(state: int, position, sigma: float, dropout: float):
    """(next state, valid, measured position) of one sample. The dropout draw comes first and
    is always made, so the noise sequence does not depend on ``dropout``."""
    state, u = uniform(state)
    noisy = []
    for p in position:
        state, n = gaussian(state)
        noisy.append(p + sigma * n)
    return state, u >= dropout, noisy


class TargetSensor:
    """The sensor block (:class:`contract.Model`). State: the next sample index, the generator,
    the held measurement and the samples in flight (a queue of at most latency·rate + 2)."""

    block = TARGET_SENSOR

    def __init__(self, **params: float) -> None:
        p = self.block.resolve(params)
        in_flight = p["latency_s"] * p["rate_hz"]
        if in_flight > MAX_IN_FLIGHT:
            raise ParameterError(f"parameter latency_s={p['latency_s']!r} with rate_hz="
                                 f"{p['rate_hz']!r} puts {in_flight:g} samples in flight; "
                                 f"at most {MAX_IN_FLIGHT} are allowed")
        self.params = p
        self._rate, self._sigma = p["rate_hz"], p["sigma_m"]
        self._latency, self._dropout = p["latency_s"], p["dropout"]
        self.capacity = int(in_flight) + 2
        self.reset()

    def reset(self) -> None:
        self.next_k = 0                   # index of the next sample instant
        self.rng = int(self.params["seed"])
        # held sample: (sample time s, x, y, z, valid); none yet: invalid, "taken" at 0
        self.held = (0.0, 0.0, 0.0, 0.0, 0.0)
        self.queue: list[tuple[float, float, float, float, float]] = []

    # -- the pure part: what the state becomes at t with inputs u ---------------------------
    def _evaluate(self, t: float, u):
        """(rng, next_k, queue, held) at time ``t`` (s) after the sample due then (if any) and
        the releases; changes nothing."""
        rng, next_k, queue = self.rng, self.next_k, self.queue
        if t >= next_k / self._rate - TIME_EPS:
            rng, valid, z = draw_sample(rng, u, self._sigma, self._dropout)
            queue = [*queue, (t, *z, 1.0 if valid else 0.0)]
            next_k = max(next_k + 1, math.floor((t + TIME_EPS) * self._rate) + 1)
        held = self.held
        keep = []
        for e in queue:
            if e[0] + self._latency <= t + TIME_EPS:
                held = e if e[4] else (e[0], held[1], held[2], held[3], 0.0)
            else:
                keep.append(e)
        return rng, next_k, keep, held

    def outputs(self, t: float, u) -> list[float]:
        """``meas_x meas_y meas_z meas_valid meas_age`` at time ``t`` (s) for the true target
        position ``u`` (m). Pure: the sample due at ``t`` is drawn by :meth:`advance`."""
        check_inputs(self.block.input_names, u)
        _, _, _, held = self._evaluate(t, u)
        return [held[1], held[2], held[3], held[4], t - held[0]]

    def advance(self, t: float, u, h: float) -> None:
        """Take the sample due at ``t`` (s) of the position ``u`` (m), if any, and release what
        has arrived; nothing changes over the rest of [t, t + h]."""
        check_inputs(self.block.input_names, u)
        rng, next_k, queue, held = self._evaluate(t, u)
        if len(queue) > self.capacity:  # cannot happen: one sample per step at most
            raise ValueError(f"{len(queue)} samples in flight > {self.capacity}")
        self.rng, self.next_k, self.queue, self.held = rng, next_k, queue, held

    # -- state: fixed length for a given latency·rate --------------------------------------------
    def get_state(self) -> list[float]:
        pad = [0.0] * (5 * (self.capacity - len(self.queue)))
        return [float(self.next_k), float(self.rng >> 32), float(self.rng & 0xFFFFFFFF),
                *self.held, float(len(self.queue)), *(v for e in self.queue for v in e), *pad]

    def set_state(self, state) -> None:
        s = [float(v) for v in state]
        if len(s) != STATE_HEAD + 5 * self.capacity:
            raise ValueError(f"a TargetSensor state has {STATE_HEAD + 5 * self.capacity} "
                             f"values, not {len(s)}")
        n = int(s[STATE_HEAD - 1])
        if not 0 <= n <= self.capacity:
            raise ValueError(f"{n} samples in flight is not in [0, {self.capacity}]")
        self.next_k = int(s[0])
        self.rng = (int(s[1]) << 32) | int(s[2])
        self.held = tuple(s[3:8])
        self.queue = [tuple(s[STATE_HEAD + 5 * i: STATE_HEAD + 5 + 5 * i]) for i in range(n)]
