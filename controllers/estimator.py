"""Target estimator (docs/model.md §11): a constant-acceleration Kalman filter per axis.

Per axis the state is X = (p, v, a) with white jerk of spectral density q (m²/s⁵):

    X(t+d) = F(d)·X(t),  F(d) = [[1, d, d²/2], [0, 1, d], [0, 0, 1]]
    P(t+d) = F P Fᵀ + q·Q(d),  Q(d) = [[d⁵/20, d⁴/8, d³/6], [d⁴/8, d³/3, d²/2], [d³/6, d²/2, d]]

and a measurement z = p + r, r ~ N(0, σ²), updates it (Joseph form, which keeps P symmetric
and positive). The filter's state is kept at the instant of the last measurement; the outputs
are its prediction to now, so between measurements (and through a dropout, ``meas_valid`` = 0)
the estimate is a prediction without an update. A new measurement is recognised by
``meas_valid`` rising or its sample instant (now − ``meas_age``) moving on. With
``predict_to_now`` = 1 it is placed at that instant, which compensates the sensor's latency;
with 0 it counts as taken when it arrives. The filter starts at the first instant it is
advanced from (before that, :meth:`TargetEstimator.outputs` answers as if it started then).
It follows :mod:`contract.protocol`: ``outputs(t, u)`` is the update it would make, and
``advance(t, u, h)`` makes it.

Inputs (5): ``meas_x meas_y meas_z meas_valid meas_age``. Outputs (18): the contract's
``target_x … target_az`` (so the controllers cannot tell it from the true target) and the
variances ``est_var_x … est_var_az`` (diagonal of P predicted to now).
"""

from __future__ import annotations

from ..contract.signals import ESTIMATE_VARIANCE, MEASUREMENT, TARGET, take
from ..contract.variables import Block, Parameter, check_inputs

#: Tolerance (s) on "the sample instant moved on": a held sample's age grows with the clock, so
#: its instant is the same to rounding.
AGE_EPS = 1e-7

PARAMETERS = (
    Parameter("jerk_psd", 0.1, "m2/s5", "q, spectral density of the white jerk (process "
              "noise)", min=0.0, tag="S", tunable=True),
    Parameter("sigma_meas", 0.01, "m", "σ, standard deviation of the measurement noise",
              min=0.0, min_open=True, tag="S", tunable=True),
    Parameter("sigma0_pos", 10.0, "m", "initial standard deviation of the position", min=0.0,
              min_open=True, tag="S"),
    Parameter("sigma0_vel", 1.0, "m/s", "initial standard deviation of the velocity", min=0.0,
              min_open=True, tag="S"),
    Parameter("sigma0_acc", 0.5, "m/s2", "initial standard deviation of the acceleration",
              min=0.0, min_open=True, tag="S"),
    *(Parameter(f"v0_{q}", 0.0, "m/s", f"prior mean of the target's {q} velocity", tag="S")
      for q in "xyz"),
    *(Parameter(f"a0_{q}", 0.0, "m/s2", f"prior mean of the target's {q} acceleration", tag="S")
      for q in "xyz"),
    Parameter("predict_to_now", 1, "1", "latency compensation", kind="Integer", tag="S",
              choices={0: "a measurement counts as taken on arrival",
                       1: "placed at now − meas_age, predicted to now"}),
)

TARGET_ESTIMATOR = Block(
    name="TargetEstimator",
    description="Constant-acceleration Kalman filter per axis: target position, velocity and "
                "acceleration from position measurements",
    inputs=take(*MEASUREMENT),
    outputs=take(*TARGET, *ESTIMATE_VARIANCE),
    parameters=PARAMETERS,
    direct_feedthrough=True,
)


def predict(x, P, d: float, q: float):
    """(X, P) of one axis predicted by ``d`` (s) ≥ 0. ``x``: (p, v, a); ``P``: symmetric 3×3
    as the 6 values (P00, P01, P02, P11, P12, P22)."""
    p, v, a = x
    h = 0.5 * d * d
    x1 = (p + d * v + h * a, v + d * a, a)
    p00, p01, p02, p11, p12, p22 = P
    # F P: rows of F applied to P's columns
    r0 = (p00 + d * p01 + h * p02, p01 + d * p11 + h * p12, p02 + d * p12 + h * p22)
    r1 = (p01 + d * p02, p11 + d * p12, p12 + d * p22)
    r2 = (p02, p12, p22)
    d2 = d * d
    d3 = d2 * d
    # (F P) Fᵀ + q Q
    n00 = r0[0] + d * r0[1] + h * r0[2] + q * d3 * d2 / 20.0
    n01 = r0[1] + d * r0[2] + q * d2 * d2 / 8.0
    n02 = r0[2] + q * d3 / 6.0
    n11 = r1[1] + d * r1[2] + q * d3 / 3.0
    n12 = r1[2] + q * d2 / 2.0
    n22 = r2[2] + q * d
    return x1, (n00, n01, n02, n11, n12, n22)


def update(x, P, z: float, r2: float):
    """(X, P) of one axis after the position measurement ``z`` (m) of variance ``r2`` (m²),
    Joseph form: P⁺ = (I − K H) P (I − K H)ᵀ + K r² Kᵀ with H = (1, 0, 0)."""
    p00, p01, p02, p11, p12, p22 = P
    full = ((p00, p01, p02), (p01, p11, p12), (p02, p12, p22))
    s = p00 + r2
    k = (p00 / s, p01 / s, p02 / s)
    e = z - x[0]
    x1 = (x[0] + k[0] * e, x[1] + k[1] * e, x[2] + k[2] * e)
    # A = I − K H has A_ij = δ_ij − K_i δ_j0, so (A P)_ij = P_ij − K_i P_0j and
    # (A P Aᵀ)_ij = (A P)_ij − (A P)_i0 K_j.
    ap = [[full[i][j] - k[i] * full[0][j] for j in range(3)] for i in range(3)]

    def n(i, j):
        return ap[i][j] - ap[i][0] * k[j] + k[i] * k[j] * r2

    return x1, (n(0, 0), n(0, 1), n(0, 2), n(1, 1), n(1, 2), n(2, 2))


class TargetEstimator:
    """The estimator block (:class:`contract.Model`). State: whether it has started, the
    filter's instant (s), per axis X and P there, and the validity and sample instant of the
    last message seen."""

    block = TARGET_ESTIMATOR

    def __init__(self, **params: float) -> None:
        p = self.block.resolve(params)
        self.params = p
        self._q, self._r2 = p["jerk_psd"], p["sigma_meas"] ** 2
        self._compensate = bool(p["predict_to_now"])
        self._P0 = (p["sigma0_pos"] ** 2, 0.0, 0.0, p["sigma0_vel"] ** 2, 0.0,
                    p["sigma0_acc"] ** 2)
        self._x0 = [(0.0, p[f"v0_{q}"], p[f"a0_{q}"]) for q in "xyz"]
        self.reset()

    def reset(self) -> None:
        self.started = False
        self.t_filter = 0.0     # the instant x and P refer to (s)
        self.x = list(self._x0)  # the prior; the first measurement sets the position
        self.P = [self._P0] * 3
        self.prev_valid = 0.0   # meas_valid of the last message seen
        self.prev_taken = 0.0   # its sample instant, now − meas_age (s)

    def _evaluate(self, t: float, u):
        """(t_filter, x, P) at time ``t`` (s) after processing the message ``u`` if it is new;
        changes nothing."""
        mx, my, mz, valid, age = u
        t_f = self.t_filter if self.started else t
        x, P = self.x, self.P
        if valid >= 0.5 and (self.prev_valid < 0.5 or t - age > self.prev_taken + AGE_EPS):
            a = max(age, 0.0) if self._compensate else 0.0
            d = max(t - a - t_f, 0.0)  # from the last measurement's instant to this one's
            new_x, new_P = [], []
            for xi, Pi, z in zip(x, P, (mx, my, mz), strict=True):
                xi, Pi = predict(xi, Pi, d, self._q)
                xi, Pi = update(xi, Pi, z, self._r2)
                new_x.append(xi)
                new_P.append(Pi)
            x, P, t_f = new_x, new_P, t - a
        return t_f, x, P

    def outputs(self, t: float, u) -> list[float]:
        """``target_x … target_az`` (m, m/s, m/s²) and ``est_var_x … est_var_az`` (m², m²/s²,
        m²/s⁴) at time ``t`` (s), for the message ``u`` = (meas_x, meas_y, meas_z, meas_valid,
        meas_age)."""
        check_inputs(self.block.input_names, u)
        t_f, x, P = self._evaluate(t, u)
        est, var = [], []
        for xi, Pi in zip(x, P, strict=True):
            xi, Pi = predict(xi, Pi, max(t - t_f, 0.0), self._q)
            est.append(xi)
            var.append(Pi)
        return [*(e[0] for e in est), *(e[1] for e in est), *(e[2] for e in est),
                *(v[0] for v in var), *(v[3] for v in var), *(v[5] for v in var)]

    def covariance(self, axis: int, t: float) -> tuple[float, ...]:
        """P of ``axis`` (0, 1, 2) of the committed state predicted to ``t`` (s), as (P00, P01,
        P02, P11, P12, P22)."""
        return predict(self.x[axis], self.P[axis], max(t - self.t_filter, 0.0), self._q)[1]

    def advance(self, t: float, u, h: float) -> None:
        """Process the message ``u`` held at ``t`` (s) if it is new; the filter then predicts
        (in :meth:`outputs`) over the rest of [t, t + h]."""
        check_inputs(self.block.input_names, u)
        self.t_filter, self.x, self.P = self._evaluate(t, u)
        self.started = True
        self.prev_valid, self.prev_taken = float(u[3]), t - float(u[4])

    def get_state(self) -> list[float]:
        return [float(self.started), self.t_filter, *(v for xi in self.x for v in xi),
                *(v for Pi in self.P for v in Pi), self.prev_valid, self.prev_taken]

    def set_state(self, state) -> None:
        s = [float(v) for v in state]
        if len(s) != 31:
            raise ValueError(f"a TargetEstimator state has 31 values, not {len(s)}")
        self.started, self.t_filter = bool(s[0]), s[1]
        self.x = [tuple(s[2 + 3 * i: 5 + 3 * i]) for i in range(3)]
        self.P = [tuple(s[11 + 6 * i: 17 + 6 * i]) for i in range(3)]
        self.prev_valid, self.prev_taken = s[29], s[30]
