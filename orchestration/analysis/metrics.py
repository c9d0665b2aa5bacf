"""Tracking metrics computed from recorded :class:`~quadtrack.orchestration.cosim.Results` alone.

Every function reads columns by their contract names (``time``, ``x y z``, ``target_x …``,
``phi theta psi``, ``phi_d theta_d psi_d``), so it works the same on the in-process runner's
results and on a co-simulation master's, whatever their output interval. Times are in s,
distances in m, angles in rad. The definitions are also written out in docs/metrics.md.

Conventions shared by all metrics:

* **Convergence (settling) time** of an error signal e(t) with a band B: the earliest time t_s
  such that |e(τ)| ≤ B for every recorded τ ≥ t_s. It is the time of the last exit from the
  band (the crossing is interpolated linearly between the two samples around it, so a coarse
  output interval does not quantise it). It is ``inf`` if the signal is outside the band at the
  end of the record, or if it has been inside for less than ``min_hold`` seconds there (it has
  not been seen to settle). A signal inside the band throughout gives the first time considered.
* **Overshoot** of an error e(t) that starts on one side of zero (sign s = sign of the first
  sample with |e| > ``tol``): the largest excursion to the *other* side, max(0, max_t(−s·e(t))).
  Before the first zero crossing −s·e ≤ 0, so this is the largest excursion past the reference
  after the first crossing; it is 0 if e never crosses zero (monotone or one-sided approach).
* **Steady-state RMS** over the last ``window`` seconds of the record: √(∫e² dt / T)
  (trapezoidal, so unevenly spaced samples are weighted by time).
"""

from __future__ import annotations

import math

import numpy as np

from quadtrack.controllers.apfpc import APFPC_POSITION_CONTROLLER

from ..cosim.results import Results

ATTITUDE_AXES = ("phi", "theta", "psi")

#: Defaults of :func:`summary` and of every table, figure and claim (m, rad, s). ρd is the
#: APF&PC controller's own parameter default, written once in controllers/apfpc.py.
RHO_D = APFPC_POSITION_CONTROLLER.defaults()["rho_d"]
RHO_BAND = 0.02       # |ρ − ρd| band of the convergence time, m
RHO_BAND_WIDE = 0.05  # the wider ρ band (the 2-SMC's steady state), m
ATT_BAND = 0.01       # ‖e‖∞ band of the attitude convergence time, rad
ATT_BAND_WIDE = 0.05  # the wider attitude band, rad
WINDOW = 5.0
MIN_HOLD = 1.0


# -- signal-level helpers (plain arrays) -------------------------------------------------------


def settling_time(time, error, band: float, *, t_ignore: float = 0.0,
                  min_hold: float = MIN_HOLD) -> float:
    """Time (s) after which |error| ≤ ``band`` for the rest of the record; ``inf`` if never.

    ``time``: 1-D sample times (s), increasing. ``error``: samples of the error (any unit; the
    band has the same unit). Samples before ``t_ignore`` (s) are not considered (a signal inside
    the band from ``t_ignore`` on gives ``max(t_ignore, time[0])``). The last exit is located
    by linear interpolation between the last sample outside the band and the next one. If the
    final stay inside the band is shorter than ``min_hold`` (s), or the last sample is outside,
    the result is ``inf``.
    """
    t = np.asarray(time, dtype=float)
    mag = np.abs(np.asarray(error, dtype=float))
    if t.ndim != 1 or mag.shape != t.shape:
        raise ValueError("time and error must be 1-D arrays of the same length")
    keep = t >= t_ignore
    t, mag = t[keep], mag[keep]
    if t.size == 0:
        return math.inf
    outside = ~(mag <= band)  # NaN counts as outside
    if not outside.any():
        return float(t[0])
    i = int(np.flatnonzero(outside)[-1])
    if i == t.size - 1:
        return math.inf
    m0, m1 = mag[i], mag[i + 1]
    if np.isfinite(m0) and m0 > m1:
        frac = (m0 - band) / (m0 - m1)
        ts = float(t[i] + frac * (t[i + 1] - t[i]))
    else:
        ts = float(t[i + 1])
    if t[-1] - ts < min_hold:
        return math.inf
    return ts


def overshoot(error, *, tol: float = 1e-12) -> float:
    """Largest excursion of ``error`` to the side of zero opposite its start (same unit).

    The start side is the sign of the first sample with |error| > ``tol``. Returns
    max(0, max(−sign·error)); 0 if the error never leaves ±``tol`` or never crosses zero.
    """
    e = np.asarray(error, dtype=float)
    big = np.flatnonzero(np.abs(e) > tol)
    if big.size == 0:
        return 0.0
    s = math.copysign(1.0, e[big[0]])
    return float(max(0.0, np.nanmax(-s * e)))


def rms(time, error, window: float | None = WINDOW) -> float:
    """Root mean square of ``error`` over the last ``window`` s of the record (all if None).

    Time-weighted (trapezoidal): √(∫e² dt / T). A single sample gives |e| of that sample.
    """
    t = np.asarray(time, dtype=float)
    e = np.asarray(error, dtype=float)
    if t.size == 0:
        return math.nan
    if window is not None:
        sel = t >= t[-1] - window
        t, e = t[sel], e[sel]
    if t.size == 1 or t[-1] == t[0]:
        return float(np.sqrt(np.mean(e * e)))
    return float(np.sqrt(np.trapezoid(e * e, t) / (t[-1] - t[0])))


def wrap_angle(a):
    """Angle(s) wrapped to (−π, π] (rad)."""
    return np.arctan2(np.sin(a), np.cos(a))


# -- distance ---------------------------------------------------------------------------------


def distance(results: Results) -> np.ndarray:
    """ρ(t) = ‖P − P_d‖ (m), from the columns ``x y z`` and ``target_x target_y target_z``:
    the controllers' ``distance`` (controllers/common.py), bit for bit, on arrays (where the
    sum of squares overflows, the components are scaled by the largest first)."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        d = [results[q] - results[f"target_{q}"] for q in "xyz"]
        s = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        rho = np.sqrt(s)
        over = ~np.isfinite(s)
        if over.any():
            big = np.maximum(np.maximum(np.abs(d[0]), np.abs(d[1])), np.abs(d[2]))
            a, b, c = (q / big for q in d)
            rho = np.where(over & np.isfinite(big), big * np.sqrt(a * a + b * b + c * c), rho)
    return rho


def distance_error(results: Results, rho_d: float = RHO_D) -> np.ndarray:
    """ρ(t) − ρd (m)."""
    return distance(results) - rho_d


def distance_convergence_time(results: Results, rho_d: float = RHO_D, band: float = RHO_BAND,
                              *, t_ignore: float = 0.0, min_hold: float = MIN_HOLD) -> float:
    """Time (s) of the last exit of ρ from the band |ρ − ρd| ≤ ``band`` (m); ``inf`` if never.

    See :func:`settling_time` for ``t_ignore`` and ``min_hold``.
    """
    return settling_time(results.time, distance_error(results, rho_d), band,
                         t_ignore=t_ignore, min_hold=min_hold)


def distance_overshoot(results: Results, rho_d: float = RHO_D) -> float:
    """Largest excursion of ρ beyond ρd on the far side from its start (m).

    With ρ(0) < ρd (the quadrotor starts too close) it is max(0, max_t(ρ − ρd)); with
    ρ(0) > ρd it is max(0, max_t(ρd − ρ)). 0 if ρ approaches ρd from one side only.
    """
    return overshoot(distance_error(results, rho_d))


def distance_rms(results: Results, rho_d: float = RHO_D, window: float | None = WINDOW) -> float:
    """Steady-state RMS of ρ − ρd (m) over the last ``window`` s."""
    return rms(results.time, distance_error(results, rho_d), window)


def distance_iae(results: Results, rho_d: float = RHO_D, t_end: float | None = None) -> float:
    """Integral of |ρ − ρd| (m·s) from the start of the record to ``t_end`` (s; all if None)."""
    t, e = results.time, np.abs(distance_error(results, rho_d))
    if t_end is not None:
        sel = t <= t_end
        t, e = t[sel], e[sel]
    return float(np.trapezoid(e, t)) if t.size > 1 else 0.0


# -- attitude ---------------------------------------------------------------------------------


def attitude_error(results: Results, *, wrap: bool = True) -> np.ndarray:
    """e = Θ − Θd (rad), shape (samples, 3), columns φ, θ, ψ.

    Θd are the recorded columns ``phi_d theta_d psi_d`` (PC&STSM: the raw output of the
    position controller, before the attitude controller's command filter; 2-SMC: its implied
    references). With ``wrap`` the difference is wrapped to (−π, π].
    """
    e = np.stack([results[a] - results[f"{a}_d"] for a in ATTITUDE_AXES], axis=1)
    return wrap_angle(e) if wrap else e


def attitude_error_inf(results: Results) -> np.ndarray:
    """‖e(t)‖∞ = max(|e_φ|, |e_θ|, |e_ψ|) per sample (rad)."""
    return np.max(np.abs(attitude_error(results)), axis=1)


def attitude_convergence_time(results: Results, band: float = ATT_BAND, *,
                              t_ignore: float = 0.0, min_hold: float = MIN_HOLD,
                              axis: str | None = None) -> float:
    """Time (s) of the last exit of the attitude error from ‖e‖∞ ≤ ``band`` (rad); ``inf`` if never.

    ``axis`` (``phi``/``theta``/``psi``) uses that axis' |e| instead of ‖e‖∞. Samples before
    ``t_ignore`` (s) are not considered. See :func:`settling_time`.
    """
    if axis is None:
        err = attitude_error_inf(results)
    else:
        err = attitude_error(results)[:, ATTITUDE_AXES.index(axis)]
    return settling_time(results.time, err, band, t_ignore=t_ignore, min_hold=min_hold)


def attitude_overshoot(results: Results) -> dict[str, float]:
    """Per axis, the largest excursion of Θ past Θd after the first crossing (rad).

    For each axis the start side is the sign of the initial error e = Θ − Θd; the overshoot is
    the largest error of the opposite sign over the record (0 if it never crosses).
    """
    e = attitude_error(results)
    return {a: overshoot(e[:, i]) for i, a in enumerate(ATTITUDE_AXES)}


def attitude_rms(results: Results, window: float | None = WINDOW) -> dict[str, float]:
    """Steady-state RMS (rad) over the last ``window`` s: per axis and of ‖e‖₂ (key ``norm``)."""
    e = attitude_error(results)
    out = {a: rms(results.time, e[:, i], window) for i, a in enumerate(ATTITUDE_AXES)}
    out["norm"] = rms(results.time, np.linalg.norm(e, axis=1), window)
    return out


def tail_max(time, values, window: float | None = WINDOW) -> float:
    """max |values| over the last ``window`` s of the record (same unit as ``values``)."""
    t = np.asarray(time, dtype=float)
    v = np.abs(np.asarray(values, dtype=float))
    if t.size == 0:
        return math.nan
    if window is not None:
        v = v[t >= t[-1] - window]
    return float(np.max(v))


# -- the run figures: one definition for the reports, the campaigns and the sensed runs -------
#: the keys of :func:`figures`, in order (units in the names)
FIGURES = ("settle_time_s", "overshoot_m", "rms_error_m", "max_error_m",
           "max_attitude_error_rad", "final_band_m", "max_attitude_error_settled_rad")


def figures(results: Results, rho_d: float = RHO_D, band: float = RHO_BAND,
            window: float = WINDOW) -> dict[str, float]:
    """The figures of one run (keys :data:`FIGURES`), NaN where a figure does not exist.

    ``settle_time_s``: when |ρ − ρd| enters the ``band`` (m) for good (:func:`settling_time`;
    NaN if it never does); ``overshoot_m``: of ρ − ρd (:func:`overshoot`); ``rms_error_m`` and
    ``max_error_m``: RMS and max of |ρ − ρd| after settling (NaN if it never settles);
    ``max_attitude_error_rad``: max ‖Θ − Θd‖∞ over the whole run; ``final_band_m``: max
    |ρ − ρd| over the last ``window`` s (the narrowest band the run ends in);
    ``max_attitude_error_settled_rad``: max ‖Θ − Θd‖∞ after settling (NaN if never)."""
    return figures_of(results.time, distance_error(results, rho_d),
                      attitude_error_inf(results), band, window)


def figures_of(t: np.ndarray, err: np.ndarray, e_att: np.ndarray, band: float = RHO_BAND,
               window: float = WINDOW) -> dict[str, float]:
    """:func:`figures` from a run's arrays: its times ``t`` (s), ρ − ρd ``err`` (m) and
    ‖Θ − Θd‖∞ ``e_att`` (rad), each (samples,); a campaign's worker computes those for a
    whole chunk of runs at once (elementwise, so each row is the run's own, bit for bit)."""
    ts = settling_time(t, err, band)
    settled = math.isfinite(ts)
    after = t >= ts if settled else np.zeros(t.shape, dtype=bool)
    out = {"settle_time_s": ts if settled else math.nan,
           "overshoot_m": overshoot(err),
           "rms_error_m": rms(t[after], err[after], window=None) if settled else math.nan,
           "max_error_m": float(np.max(np.abs(err[after]))) if settled else math.nan,
           "max_attitude_error_rad": float(np.max(e_att)) if t.size else math.nan,
           "final_band_m": tail_max(t, err, window),
           "max_attitude_error_settled_rad": float(np.max(e_att[after])) if settled
           else math.nan}
    return {k: float(out[k]) for k in FIGURES}


# -- everything at once -----------------------------------------------------------------------


def summary(results: Results, rho_d: float = RHO_D, *, rho_band: float = RHO_BAND,
            rho_band_wide: float = RHO_BAND_WIDE, att_band: float = ATT_BAND,
            att_band_wide: float = ATT_BAND_WIDE, att_t_ignore: float = 0.0, window: float = WINDOW,
            min_hold: float = MIN_HOLD) -> dict[str, float]:
    """All metrics of one run, as a flat dict (keys end in their unit).

    Keys: the run figures of :func:`figures` (for ``band`` = ``rho_band``), ``t_end_s`` (last
    recorded time), ``dt_out_s`` (median output interval),
    ``rho0_m``, ``rho_tconv_s`` (band ``rho_band``, m), ``rho_tconv_wide_s`` (band
    ``rho_band_wide``, m), ``rho_overshoot_m``, ``rho_overshoot_pct`` (of |ρ(0) − ρd|),
    ``rho_rms_m`` and ``rho_ss_max_m`` (last ``window`` s), ``rho_iae_m_s`` (whole record),
    ``att_tconv_s`` (‖e‖∞ ≤ ``att_band`` rad, ignoring the first ``att_t_ignore`` s),
    ``att_tconv_wide_s`` (band ``att_band_wide``), ``att_tconv_<axis>_s``,
    ``att_e0_<axis>_rad`` (initial error), ``att_overshoot_<axis>_rad``, ``att_overshoot_max_rad``,
    ``att_rms_<axis>_rad``, ``att_rms_norm_rad`` (of ‖e‖₂) and ``att_ss_max_rad``
    (max ‖e‖∞ over the last ``window`` s). Unsettled convergence times are ``inf``.
    """
    t = results.time
    err = distance_error(results, rho_d)
    e = attitude_error(results)
    einf = np.max(np.abs(e), axis=1)
    fig = figures(results, rho_d, rho_band, window)
    settle = fig["settle_time_s"]
    out: dict[str, float] = {
        **fig,
        "t_end_s": float(t[-1]) if t.size else math.nan,
        "dt_out_s": float(np.median(np.diff(t))) if t.size > 1 else math.nan,
        "rho0_m": float(err[0] + rho_d) if t.size else math.nan,
        "rho_tconv_s": settle if min_hold == MIN_HOLD and math.isfinite(settle) else
        settling_time(t, err, rho_band, min_hold=min_hold),
        "rho_tconv_wide_s": settling_time(t, err, rho_band_wide, min_hold=min_hold),
        "rho_overshoot_m": fig["overshoot_m"],
    }
    out["rho_overshoot_pct"] = (100.0 * out["rho_overshoot_m"] / abs(err[0])
                                if t.size and err[0] != 0 else math.nan)
    out["rho_rms_m"] = rms(t, err, window)
    out["rho_ss_max_m"] = tail_max(t, err, window)
    out["rho_iae_m_s"] = float(np.trapezoid(np.abs(err), t)) if t.size > 1 else 0.0
    out["att_tconv_s"] = settling_time(t, einf, att_band, t_ignore=att_t_ignore,
                                       min_hold=min_hold)
    out["att_tconv_wide_s"] = settling_time(t, einf, att_band_wide, t_ignore=att_t_ignore,
                                            min_hold=min_hold)
    for i, a in enumerate(ATTITUDE_AXES):
        out[f"att_tconv_{a}_s"] = settling_time(t, e[:, i], att_band, t_ignore=att_t_ignore,
                                                min_hold=min_hold)
    for i, a in enumerate(ATTITUDE_AXES):
        out[f"att_e0_{a}_rad"] = float(e[0, i]) if t.size else math.nan
    for i, a in enumerate(ATTITUDE_AXES):
        out[f"att_overshoot_{a}_rad"] = overshoot(e[:, i])
    out["att_overshoot_max_rad"] = max(out[f"att_overshoot_{a}_rad"] for a in ATTITUDE_AXES)
    for i, a in enumerate(ATTITUDE_AXES):
        out[f"att_rms_{a}_rad"] = rms(t, e[:, i], window)
    out["att_rms_norm_rad"] = rms(t, np.linalg.norm(e, axis=1), window)
    out["att_ss_max_rad"] = tail_max(t, einf, window)
    return out


__all__ = [
    "ATTITUDE_AXES", "attitude_convergence_time", "attitude_error", "attitude_error_inf",
    "FIGURES", "attitude_overshoot", "attitude_rms", "distance", "distance_convergence_time",
    "distance_error", "distance_iae", "distance_overshoot", "distance_rms", "figures",
    "figures_of", "overshoot",
    "rms",
    "settling_time", "summary", "tail_max", "wrap_angle",
]
