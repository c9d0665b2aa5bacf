"""A target position sensor (docs/model.md §10): sampled, noisy, delayed, with dropouts.

At the sample instants k / rate_hz (taken on the communication grid: the first instant the
block sees at or after each), the sensor measures the true target position,

    z_k = p_d(t_k) + σ·n_k,   n_k ~ N(0, I₃),   lost with probability ``dropout``,

and the measurement becomes available at t_k + latency_s. Between availabilities the outputs
hold the last one; ``meas_valid`` is 0 before the first and after a lost sample (then the
positions keep the last valid values); ``meas_age`` = t − t_k of the held sample, so an
estimator knows when it was taken. The noise comes from a seeded SplitMix64 generator in pure
Python whose 64-bit state is part of :meth:`TargetSensor.get_state`: same seed, same noise, in
process and through the FMU (get/set/serialize state and reset included).

Inputs (3): ``target_x target_y target_z``. Outputs (5): ``meas_x meas_y meas_z meas_valid
meas_age``.
"""

from __future__ import annotations

import math

from .signals import MEASUREMENT, take
from .variables import Block, Parameter, ParameterError, check_inputs

#: Time tolerance (s) of "a sample instant has been reached": far below any step, far above the
#: rounding of a time accumulated over 10⁹ steps.
TIME_EPS = 1e-9
#: Largest number of samples in flight (latency_s · rate_hz); bounds the state's size.
MAX_IN_FLIGHT = 10_000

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
    """The sensor block. State: its clock, the next sample index, the generator, the held
    measurement, the samples in flight (a queue of at most latency·rate + 2) and the inputs of
    the last :meth:`outputs` call (which :meth:`advance` commits)."""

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
        self.t = 0.0                      # time since the start (s)
        self.next_k = 0                   # index of the next sample instant
        self.rng = int(self.params["seed"])
        # held sample: (sample time s, x, y, z, valid); none yet: invalid, "taken" at 0
        self.held = (0.0, 0.0, 0.0, 0.0, 0.0)
        self.queue: list[tuple[float, float, float, float, float]] = []
        self._u = None

    # -- the pure part: what the state becomes at self.t with inputs u ------------------------
    def _evaluate(self, u):
        """(rng, next_k, queue, held) at time self.t after the sample due now (if any) and the
        releases; changes nothing."""
        t, rng, next_k, queue = self.t, self.rng, self.next_k, self.queue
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

    def outputs(self, u) -> list[float]:
        """``meas_x meas_y meas_z meas_valid meas_age`` at the block's time for the true target
        position ``u`` (m). Calling it again at the same time gives the same values."""
        check_inputs(self.block.input_names, u)
        self._u = (float(u[0]), float(u[1]), float(u[2]))
        _, _, _, held = self._evaluate(self._u)
        return [held[1], held[2], held[3], held[4], self.t - held[0]]

    def advance(self, dt: float) -> None:
        """Commit the sample of the last :meth:`outputs` call and move the clock by ``dt`` (s)."""
        if self._u is not None:
            self.rng, self.next_k, self.queue, self.held = self._evaluate(self._u)
            if len(self.queue) > self.capacity:  # cannot happen: one sample per step at most
                raise ValueError(f"{len(self.queue)} samples in flight > {self.capacity}")
        self._u = None
        self.t += dt

    def step(self, u, dt: float) -> list[float]:
        y = self.outputs(u)
        self.advance(dt)
        return y

    # -- state: fixed length for a given latency·rate --------------------------------------------
    def get_state(self) -> list[float]:
        pad = [0.0] * (5 * (self.capacity - len(self.queue)))
        u = self._u or (0.0, 0.0, 0.0)
        return [self.t, float(self.next_k), float(self.rng >> 32), float(self.rng & 0xFFFFFFFF),
                *self.held, float(self._u is not None), *u, float(len(self.queue)),
                *(v for e in self.queue for v in e), *pad]

    def set_state(self, state) -> None:
        s = [float(v) for v in state]
        if len(s) != 14 + 5 * self.capacity:
            raise ValueError(f"a TargetSensor state has {14 + 5 * self.capacity} values, "
                             f"not {len(s)}")
        n = int(s[13])
        if not 0 <= n <= self.capacity:
            raise ValueError(f"{n} samples in flight is not in [0, {self.capacity}]")
        self.t, self.next_k = s[0], int(s[1])
        self.rng = (int(s[2]) << 32) | int(s[3])
        self.held = tuple(s[4:9])
        self._u = tuple(s[10:13]) if s[9] else None
        self.queue = [tuple(s[14 + 5 * i: 19 + 5 * i]) for i in range(n)]
