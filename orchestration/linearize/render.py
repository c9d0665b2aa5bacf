"""Tables, figures (matplotlib Figure + Agg canvas) and the Markdown of the linearization."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import control as ct
import numpy as np

from quadtrack.controllers.stsm import STSM_ATTITUDE_CONTROLLER
from quadtrack.orchestration.cosim import save_figure

from .analysis import Linearization
from .attitude import predicted_error_poles
from .systems import AXES, AXIS_LABEL, INERTIA_SCALES, STEP_AMPLITUDE, TORQUES


# -- formatting -------------------------------------------------------------------------------
def _num(v: float, nd: int = 3) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if math.isinf(v):
        return "∞" if v > 0 else "−∞"
    return f"{v:.{nd}f}".replace("-", "−")


def _pole(p: complex, nd: int = 2) -> str:
    if abs(p.imag) <= 1e-3 * max(abs(p), 1.0):
        return _num(p.real, nd)
    sign = "+" if p.imag > 0 else "−"
    return f"{_num(p.real, nd)} {sign} {abs(p.imag):.{nd}f}j"


def _group(values, fmt, tol=1e-2) -> str:
    """Values with repeats shown once as ``v (×n)``."""
    out, counts = [], []
    for v in values:
        for i, w in enumerate(out):
            if abs(v - w) <= tol * max(abs(w), 1.0):
                counts[i] += 1
                break
        else:
            out.append(v)
            counts.append(1)
    return ", ".join(fmt(v) + (f" (×{c})" if c > 1 else "") for v, c in zip(out, counts,
                                                                             strict=True))


def _table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def _gm(v: float, down: bool = False) -> str:
    if down and v == 0.0:
        return "none"
    if math.isinf(v):
        return "∞"
    return f"{v:.3g} ({20 * math.log10(v):.0f} dB)".replace("-", "−")


def attitude_tables(rep: Linearization) -> tuple[str, str]:
    """(poles/damping table, bandwidth/margin table) in Markdown."""
    rows1, rows2 = [], []
    for (pt, v), an in rep.attitude.items():
        for a in an.axes:
            rows1.append([pt, v, AXIS_LABEL[a.axis], _group(a.poles, _pole),
                          _group(a.wn, lambda w: _num(w, 2)), _group(a.zeta, lambda z: _num(z, 3))])
            rows2.append([pt, v, AXIS_LABEL[a.axis], _num(a.bw_ref, 2), _num(a.bw_T, 2),
                          _gm(a.gm_up), _gm(a.gm_down, True), _num(a.pm, 1), _num(a.wgc, 2),
                          _num(a.dm * 1e3, 0), _num(a.ms, 3)])
    t1 = _table(["point", "plant", "axis", "closed-loop poles (1/s)", "ωn (rad/s)", "ζ"], rows1)
    t2 = _table(["point", "plant", "axis", "BW r→Θ (rad/s)", "BW T (rad/s)", "GM ↑", "GM ↓",
                 "PM (°)", "ω_gc (rad/s)", "delay margin (ms)", "Ms"], rows2)
    return t1, t2


def inertia_table(rep: Linearization) -> str:
    """Error poles at hover: predicted (s² + γ(λ+k4)s + γλk4) vs linearized, per variation."""
    rows = []
    for v, s in INERTIA_SCALES.items():
        pred = predicted_error_poles(s)
        got = rep.attitude["hover", v].axes
        lin = [sorted((p for p in a.poles if abs(p.real) < 30), key=lambda p: -p.real)
               for a in got]
        worst = max(abs(lp - pp) / abs(pp) for ax in lin for lp, pp in zip(ax, pred,
                                                                           strict=True))
        rows.append([v, f"{s:g}", f"{1 / s:.4f}", ", ".join(_pole(p, 4) for p in pred),
                     ", ".join(_pole(p, 4) for p in lin[0]), f"{worst:.1e}"])
    return _table(["plant", "J/J0", "γ = J0/J", "predicted error poles", "linearized (roll)",
                   "max rel. diff. (3 axes)"], rows)


def sampled_table(rep: Linearization) -> str:
    """The sampled loop's poles as s = ln(z)/h against the continuous ones (hover)."""
    rows = []
    for v, sd in rep.sampled.items():
        z = np.linalg.eigvals(sd.A)
        s_eq = np.log(z.astype(complex)) / sd.dt
        cont = rep.attitude["hover", v].eig
        rows.append([v, _group(sorted(s_eq, key=lambda p: -p.real), _pole),
                     _group(sorted(cont, key=lambda p: -p.real), _pole)])
    return _table(["plant", f"sampled loop, h = {rep.h:g} s: ln(z)/h", "continuous"], rows)


def step_table(rep: Linearization) -> str:
    rows = []
    for c in rep.steps:
        rows.append([c.kind, c.variation, AXIS_LABEL[AXES[c.axis]], f"{c.h:g}", c.prediction,
                     _num(c.linear.rise * 1e3, 2), _num(c.nonlinear.rise * 1e3, 2),
                     f"{100 * c.rise_error:+.3f} %".replace("-", "−"),
                     _num(c.linear.overshoot, 2), _num(c.nonlinear.overshoot, 2),
                     f"{c.overshoot_error:+.3f}".replace("-", "−"),
                     _num(c.linear.settle, 3), _num(c.nonlinear.settle, 3)])
    return _table(["step", "plant", "axis", "h (s)", "linear model", "t_r lin (ms)",
                   f"t_r {rep.backend} (ms)", "Δt_r", "OS lin (%)", f"OS {rep.backend} (%)",
                   "ΔOS (pp)", "t_s lin (s)", f"t_s {rep.backend} (s)"], rows)


def reaching_table(rep: Linearization) -> str:
    rows = []
    for c in rep.reaching:
        s = c.settle
        rows.append([c.kind, AXIS_LABEL[AXES[c.axis]], _num(s["linear"], 3),
                     _num(s["k1=k2=k3=0"], 3), _num(s["paper gains"], 3),
                     f"{s['k1=k2=k3=0'] / s['paper gains']:.2f}×",
                     _num(c.rise["k1=k2=k3=0"] * 1e3, 1), _num(c.rise["paper gains"] * 1e3, 1)])
    b = rep.backend
    return _table(["step", "axis", "t_s linear prediction (s)", f"t_s linear part, {b} (s)",
                   f"t_s paper gains, {b} (s)", "speed-up", "t_r linear part (ms)",
                   "t_r paper gains (ms)"], rows)


def position_table(rep: Linearization) -> str:
    p = rep.position
    rows = [["radial (along n0)", _group(sorted(p.radial, key=lambda q: -q.real), _pole)],
            ["tangential (t1 and t2)", _group(sorted(p.tangential, key=lambda q: -q.real),
                                              _pole)],
            ["all 9", _group(sorted(p.poles, key=lambda q: -q.real), _pole)]]
    return _table(["subsystem", "poles (1/s)"], rows)


def jacobian_table(rep: Linearization) -> str:
    rows = []
    for c in rep.jacobian:
        x = c.jac.x1
        rows.append([c.name, c.source, f"{np.max(np.abs(x[9:])):.3g}",
                     f"{c.err_A:.1e}", f"{c.err_B:.1e}", f"{c.err_A_fd:.1e}", f"{c.err_B_fd:.1e}",
                     f"{c.err_A_zoh:.1e}", f"{c.err_B_zoh:.1e}", f"{c.jac.cond:.2f}",
                     f"{c.jac.residual:.1e}"])
    return _table(["base point", "plant", "max rate (rad/s)", "err A", "err B",
                   "err A, FD of rk4_step", "err B, FD of rk4_step", "err A, ZOH", "err B, ZOH",
                   "cond ΔX", "LSQ residual"], rows)


# -- figures (matplotlib Figure + Agg canvas; the pyplot backend is never touched) ------------
def _figure(w: float, h: float):
    from matplotlib.figure import Figure

    return Figure(figsize=(w, h), layout="constrained")


def _save(fig, path: Path) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    return save_figure(fig, path, dpi=110)


VARIATION_STYLE = {"nominal": ("tab:blue", "-"), "heavy": ("tab:orange", "--"),
                   "light": ("tab:purple", "-.")}


def _phase(resp: np.ndarray) -> np.ndarray:
    """Unwrapped phase (rad), shifted by whole turns so that the last (highest-frequency)
    value lies in (−3π/2, π/2]: L rolls off like 1/s there, at −90°."""
    ph = np.unwrap(np.angle(resp))
    return ph - 2 * np.pi * np.round((ph[-1] + np.pi / 2) / (2 * np.pi))


def plot_bode(rep: Linearization, path: Path) -> Path:
    """Bode plots of L_i (loop broken at each torque input): hover for the three plants, and
    the ground point (nominal) dotted; |T| of the nominal loop in grey."""
    fig = _figure(12, 6.5)
    ax = fig.subplots(2, 3, sharex=True)
    w = np.logspace(-1, 3, 800)
    for i, a in enumerate(AXES):
        for v, (col, ls) in VARIATION_STYLE.items():
            L = rep.attitude["hover", v].axes[i].loop
            fr = ct.frequency_response(L, w)
            mag, ph = np.abs(fr.complex.ravel()), _phase(fr.complex.ravel())
            ax[0, i].semilogx(w, 20 * np.log10(mag), color=col, ls=ls, label=f"L, hover, {v}")
            ax[1, i].semilogx(w, np.degrees(ph), color=col, ls=ls)
            r = rep.attitude["hover", v].axes[i]
            ax[0, i].plot([r.wgc], [0.0], "o", color=col, ms=4)
        Lg = rep.attitude["ground", "nominal"].axes[i].loop
        fr = ct.frequency_response(Lg, w)
        ax[0, i].semilogx(w, 20 * np.log10(np.abs(fr.complex.ravel())), "k:", lw=1.5,
                          label="L, ground point, nominal")
        ax[1, i].semilogx(w, np.degrees(_phase(fr.complex.ravel())), "k:", lw=1.5)
        T = ct.feedback(rep.attitude["hover", "nominal"].axes[i].loop, 1)
        frT = ct.frequency_response(T, w)
        ax[0, i].semilogx(w, 20 * np.log10(np.abs(frT.complex.ravel())), color="0.6",
                          label="T = L/(1+L), hover, nominal")
        ax[0, i].axhline(0.0, color="0.3", lw=0.6)
        ax[1, i].axhline(-180.0, color="0.3", lw=0.6)
        ax[0, i].set_title(f"{AXIS_LABEL[a]}: loop broken at {TORQUES[i]}")
        ax[1, i].set_xlabel("ω (rad/s)")
        ax[0, i].set_ylim(-60, 80)
        ax[0, i].grid(True, which="both", alpha=0.3)
        ax[1, i].grid(True, which="both", alpha=0.3)
    ax[0, 0].set_ylabel("|L| (dB)")
    ax[1, 0].set_ylabel("∠L (°)")
    ax[0, 0].legend(fontsize=7, loc="lower left")
    return _save(fig, path)


#: the operating points and plants of the pole-zero map, one axes each
PZ_PLANTS = (("hover", "nominal"), ("hover", "heavy"), ("hover", "light"),
             ("ground", "nominal"))
#: marker size per attitude axis: roll's largest, so that coinciding poles stay visible
_PZ_SIZE = (13, 9, 5)


def plot_pzmap(rep: Linearization, path: Path) -> Path:
    """Pole-zero map of the closed attitude loop per axis, drawn by
    ``control.pole_zero_plot``: one axes per plant and operating point (hover: the three
    plants; the ground point, nominal), each with the roll, pitch and yaw blocks' closed-loop
    poles (×) and the zeros of their loop L (○; T = L/(1 + L) has L's zeros). Markers sit at
    their true values: where two axes have the same pole, the smaller marker lies inside the
    larger one."""
    fig = _figure(12, 7.0)
    axs = fig.subplots(2, 2, sharex=True, sharey=True).ravel()
    for ax, (point, v) in zip(axs, PZ_PLANTS, strict=True):
        an = rep.attitude[point, v]
        for a, size, color in zip(an.axes, _PZ_SIZE, ("tab:blue", "tab:orange", "tab:green"),
                                  strict=True):
            _, zeros = _minimal_pz(a.loop)
            data = ct.PoleZeroData(a.poles, zeros, sysname=AXIS_LABEL[a.axis])
            ct.pole_zero_plot(data, ax=ax, color=color, marker_size=size,
                              label=AXIS_LABEL[a.axis], title="")
        where = "hover" if point == "hover" else "ground point (t = 10 s)"
        ax.set_title(f"{where}, {v} plant")
        ax.set_xlim(-45, 3)
        ax.set_ylim(-1.5, 1.5)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", fontsize=8, title="× poles, ○ zeros", title_fontsize=8)
    for ax in axs[2:]:
        ax.set_xlabel("Re s (1/s)")
    for ax in axs[::2]:
        ax.set_ylabel("Im s (1/s)")
    fig.suptitle("Closed attitude loop: poles and zeros per axis")
    return _save(fig, path)


def _minimal_pz(L: ct.StateSpace, tol: float = 1e-5) -> tuple[np.ndarray, np.ndarray]:
    """(poles, zeros) of the SISO ``L`` with the pole-zero pairs of its uncontrollable or
    unobservable modes cancelled (closer than ``tol`` relative)."""
    z = [q for q in np.atleast_1d(ct.zeros(L)).astype(complex) if abs(q) < 1e6]
    p = list(np.atleast_1d(ct.poles(L)).astype(complex))
    keep = []
    for q in z:
        d = [abs(q - pp) for pp in p]
        if d and min(d) <= tol * max(abs(q), 1.0):
            p.pop(int(np.argmin(d)))
        else:
            keep.append(q)
    return np.array(p), np.array(keep)


def plot_steps(rep: Linearization, path: Path, axis: int = 1) -> Path:
    """Linear vs nonlinear 0.05 rad steps on ``axis``: rows filtered / initial error, columns
    the three plants; the runs at h and h_fine with their linear predictions."""
    fig = _figure(12, 6.5)
    ax = fig.subplots(2, 3, sharex="row")
    for r, kind in enumerate(("filtered", "initial")):
        for c, v in enumerate(INERTIA_SCALES):
            a = ax[r, c]
            for case in rep.steps:
                if (case.kind, case.variation, case.axis) != (kind, v, axis):
                    continue
                lab = f"h = {case.h:g} s"
                a.plot(case.t, case.y, lw=2.2 if case.prediction == "sampled" else 1.2,
                       alpha=0.6, label=f"{rep.backend} loop, {lab}")
                style = "k--" if case.prediction == "sampled" else "r:"
                name = (f"sampled linearization, {lab}" if case.prediction == "sampled"
                        else "continuous linearization")
                a.plot(case.t, case.y_lin, style, lw=1.3, label=name)
            a.axhline(STEP_AMPLITUDE, color="0.4", lw=0.6)
            a.set_title(f"{kind} step, {v} plant, {AXIS_LABEL[AXES[axis]]}")
            a.set_xlabel("t − t_step (s)")
            a.grid(True, alpha=0.3)
            if kind == "filtered":
                a.set_xlim(0, 0.6)
        ax[r, 0].set_ylabel("Θ − Θ(0) (rad)")
    ax[0, 0].legend(fontsize=7)
    return _save(fig, path)


def plot_reaching(rep: Linearization, path: Path, axis: int = 1) -> Path:
    """The reaching law's effect: initial attitude error of 0.05 rad, linear part alone
    (prediction and k1 = k2 = k3 = 0 loop) vs the paper's gains; response and |e| (log)."""
    case = next(c for c in rep.reaching if c.axis == axis and c.kind == "initial")
    fig = _figure(11, 4.2)
    ax = fig.subplots(1, 2)
    g = STSM_ATTITUDE_CONTROLLER.defaults()
    gains = ", ".join(f"{g[k]:g}" for k in ("k1", "k2", "k3", "k4"))
    series = ((f"{rep.backend} loop, k1 = k2 = k3 = 0", case.y_k0, "tab:blue", "-", 3.0),
              (f"{rep.backend} loop, paper gains k1..k4 = {gains}", case.y_paper, "tab:red", "-",
               1.5),
              ("linear prediction (continuous)", case.y_lin, "k", "--", 1.2))
    for name, y, col, ls, lw in series:
        ax[0].plot(case.t, y, color=col, ls=ls, lw=lw, label=name)
        ax[1].semilogy(case.t, np.maximum(np.abs(STEP_AMPLITUDE - y), 1e-7), color=col, ls=ls,
                       lw=lw)
    band = 0.02 * STEP_AMPLITUDE
    ax[1].axhline(band, color="0.3", lw=0.8)
    for key, col in (("linear", "k"), ("k1=k2=k3=0", "tab:blue"), ("paper gains", "tab:red")):
        ts = case.settle[key]
        if math.isfinite(ts):
            ax[1].axvline(ts, color=col, lw=0.8, ls=":")
    ax[1].text(case.t[-1], band * 1.2, "2 % band", ha="right", fontsize=8)
    ax[0].set_title(f"{AXIS_LABEL[AXES[axis]]}: initial error 0.05 rad, h = {case.h:g} s")
    ax[1].set_title(f"|e| = |Θd − Θ|; 2 % convergence: linear {case.settle['linear']:.2f} s, "
                    f"paper gains {case.settle['paper gains']:.2f} s", fontsize=9)
    for a in ax:
        a.set_xlabel("t (s)")
        a.grid(True, which="both", alpha=0.3)
    ax[0].set_ylabel("Θ − Θ(0) (rad)")
    ax[1].set_ylabel("|e| (rad)")
    ax[1].set_ylim(1e-6, 0.1)
    ax[0].legend(fontsize=8)
    return _save(fig, path)


def plot_position_poles(rep: Linearization, path: Path) -> Path:
    """Poles of the linearized APF&PC loop (ideal attitude) about ρ = ρd."""
    p = rep.position
    fig = _figure(6, 4.2)
    a = fig.subplots()
    a.plot(p.radial.real, p.radial.imag, "x", ms=9, color="tab:blue", label="radial")
    a.plot(p.tangential.real, p.tangential.imag, "+", ms=11, color="tab:green",
           label="tangential (×2)")
    a.axvline(0.0, color="0.3", lw=0.6)
    a.axhline(0.0, color="0.3", lw=0.6)
    a.set_xlabel("Re s (1/s)")
    a.set_ylabel("Im s (1/s)")
    a.set_title("APF&PC loop about ρ = ρd (ideal attitude)")
    a.grid(True, alpha=0.3)
    a.legend(fontsize=8)
    return _save(fig, path)


FIGURES = {"bode": "attitude_bode.png", "pzmap": "attitude_pzmap.png",
           "steps": "step_linear_vs_nonlinear.png", "reaching": "reaching_law.png",
           "position": "position_poles.png"}


def write_figures(rep: Linearization, outdir) -> dict[str, Path]:
    """Write the PNGs of :data:`FIGURES` into ``outdir``; returns name -> path."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    return {"bode": plot_bode(rep, outdir / FIGURES["bode"]),
            "pzmap": plot_pzmap(rep, outdir / FIGURES["pzmap"]),
            "steps": plot_steps(rep, outdir / FIGURES["steps"]),
            "reaching": plot_reaching(rep, outdir / FIGURES["reaching"]),
            "position": plot_position_poles(rep, outdir / FIGURES["position"])}


# -- Markdown, CLI and the report hook --------------------------------------------------------
TITLE = "Linearized inner-loop checks"


def _intro(rep: Linearization) -> list[str]:
    """What was linearized, where and how."""
    d = STSM_ATTITUDE_CONTROLLER.defaults()
    return [
        f"Generated by `quadtrack linearize` (python-control {ct.__version__}); step runs "
        f"through the {rep.backend} blocks. The attitude subsystem is the plant's rotational "
        f"dynamics with the linear part of the STSM (command filter ωn = {d['filter_wn']:g} "
        f"rad/s, ζ = {d['filter_zeta']:g}; λ = {d['lam']:g}, k4 = {d['k4']:g}; k1 = k2 = k3 = 0), "
        "linearized with `control.linearize` from `control.nlsys` systems that call the model "
        "code. Points: **hover** (Θ = (0, 0, π/3)) and the **ground** scenario's tracked state "
        "at t = 10 s; plants: nominal and ±30 % m, I (the controller keeps J0).",
    ]


def _attitude_section(rep: Linearization, link_prefix: str) -> list[str]:
    """Closed-loop poles, bandwidth and margins of the attitude loop."""
    d = STSM_ATTITUDE_CONTROLLER.defaults()
    t1, t2 = attitude_tables(rep)
    min_dm = min(a.dm for an in rep.attitude.values() for a in an.axes)
    def img(key, alt):
        return f"![{alt}]({link_prefix}{FIGURES[key]})"

    return [
        "### Closed-loop poles per axis",
        "",
        t1,
        "",
        f"Largest distance between an eigenvalue of the full 12-state loop and the per-axis "
        f"blocks: {max(a.coupling for a in rep.attitude.values()):.1e} 1/s (the axes are "
        "decoupled to that accuracy). With J0 = J the controller cancels J and C exactly, so "
        "the poles are −k4, −λ and the filter's −ωn (×2) at every operating point.",
        "",
        "### Bandwidth and margins (loop broken at the torque input)",
        "",
        t2,
        "",
        "GM ↑/↓: the gain factors above/below 1 at which the loop goes unstable. None above. "
        "At hover L_i = γ((λ + k4)s + λk4)/s² (a zero at −λk4/(λ + k4) = "
        f"−{d['lam'] * d['k4'] / (d['lam'] + d['k4']):.2f} 1/s, a double "
        "pole at 0), stable for every gain > 0. At the ground point the weak coupling through "
        "C(Θ, Θ̇) and the other two closed axes moves the double pole to a pair within 0.08 1/s "
        "of the origin, so L(0) can be finite and negative: the ↓ values are the DC gain "
        "reductions that would destabilise the loop. Ms = max|1/(1 + L)|. The smallest delay "
        f"margin, {1e3 * min_dm:.0f} ms, is {min_dm / rep.h:.0f}× the {1e3 * rep.h:g} ms "
        "communication step.",
        "",
        img("bode", "Bode plots of the broken attitude loops"),
        "",
        img("pzmap", "Closed-loop poles and zeros per axis, one map per plant"),
    ]


def _inertia_and_sampled_section(rep: Linearization) -> list[str]:
    """The ±30 % inertia table and the sampled loop."""
    return [
        "### ±30 % inertia",
        "",
        inertia_table(rep),
        "",
        "### The sampled loop",
        "",
        f"The co-simulation loop itself (STSM outputs at t_k held over the step by the plant's "
        f"RK4, then the STSM advances) linearized as a discrete-time `nlsys` at h = {rep.h:g} s "
        "(hover):",
        "",
        sampled_table(rep),
    ]


def _steps_section(rep: Linearization, link_prefix: str) -> list[str]:
    """Linear prediction against the nonlinear step runs."""
    n_ok = sum(1 for c in rep.steps if abs(c.rise_error) <= 0.05
               and abs(c.overshoot_error) <= 5.0)

    def worst(kind):
        cases = [abs(c.rise_error) for c in rep.steps if c.prediction == kind]
        return 100 * max(cases) if cases else math.nan

    def img(key, alt):
        return f"![{alt}]({link_prefix}{FIGURES[key]})"

    return [
        "### Linear prediction vs the nonlinear loop (0.05 rad steps)",
        "",
        "*filtered*: the raw reference steps after the loop has rested, through the command "
        "filter; *initial*: the reference is there from t = 0, so the filter starts on it and "
        "the step is an initial attitude error. Rise time 10–90 %, overshoot in % of the step "
        "(ΔOS in percentage points), settling ±2 %.",
        "",
        step_table(rep),
        "",
        f"{n_ok} of {len(rep.steps)} comparisons agree within 5 % in rise time and 5 points "
        f"of overshoot. Against the sampled linearization at h = {rep.h:g} s the largest "
        f"rise-time difference is {worst('sampled'):.1e} %; against the continuous "
        f"one at h = {rep.h_fine:g} s it is {worst('continuous'):.2f} %. At "
        f"h = {rep.h:g} s the filtered steps overshoot more than the continuous model says: "
        "the feedforward Θ̈f(t_k) is held over the step while the filter's acceleration falls "
        "fast after a raw step, which the sampled linearization reproduces and which shrinks "
        "∝ h.",
        "",
        img("steps", "Linear vs nonlinear steps"),
    ]


def _reaching_section(rep: Linearization, link_prefix: str) -> list[str]:
    """What the switching terms of the reaching law add."""
    d = STSM_ATTITUDE_CONTROLLER.defaults()
    reach = next(c for c in rep.reaching if c.kind == "initial")
    def img(key, alt):
        return f"![{alt}]({link_prefix}{FIGURES[key]})"

    return [
        "### What the reaching law buys",
        "",
        reaching_table(rep),
        "",
        "*initial*: from an initial error the linear part converges with its slow pole "
        f"−k4 = "
        f"−{d['k4']:g} 1/s (2 % in {reach.settle['linear']:.2f} s); the paper's switching gains "
        f"drive s to 0 in finite time, after which e decays with −λ: "
        f"{reach.settle['paper gains']:.2f} s, "
        f"{reach.settle['k1=k2=k3=0'] / reach.settle['paper gains']:.1f}× faster. *filtered*: "
        f"at h = {rep.h:g} s the switching terms also remove the overshoot the sampled "
        "feedforward causes (above); the loop then settles as the continuous linear model "
        "predicts.",
        "",
        img("reaching", "Reaching law vs the linear part"),
    ]


def _position_section(rep: Linearization, link_prefix: str) -> list[str]:
    """The outer loop's poles and the passivity of its drive system."""
    pa = rep.position
    pas = ("passive (control.ispassive)" if pa.ispassive else "NOT passive (control.ispassive)"
           ) if pa.ispassive is not None else pa.ispassive_note
    def img(key, alt):
        return f"![{alt}]({link_prefix}{FIGURES[key]})"

    return [
        "### Position loop (APF&PC, ideal attitude) about ρ = ρd",
        "",
        position_table(rep),
        "",
        f"Two poles are 0 (|λ| ≤ {np.max(np.abs(pa.neutral)):.0e}): the tangential drift along "
        "the sphere ρ = ρd, every point of which is an equilibrium (the field is radial, "
        f"J'(ρd) = 0); their eigenvectors are tangential positions (off-plane part "
        f"{pa.neutral_tangent:.0e}). All other poles are in the left half-plane. Drive "
        f"system u → e_v (eq. 19): the KYP conditions with P = CᵀC (storage ½|e_v|²) hold, "
        f"max eig(AᵀP + PA) = {pa.kyp_lyapunov:.1e}, max|PB − Cᵀ| = {pa.kyp_coupling:.1e}; "
        f"passivity LMI: {pas}.",
        "",
        img("position", "Position loop poles"),
    ]


def _jacobian_section(rep: Linearization) -> list[str]:
    """The plant FMU's one-step Jacobian against the analytic one."""
    jac_ok = all(c.err_A <= 1e-5 and c.err_B <= 1e-5 for c in rep.jacobian)
    return [
        "### The plant FMU's Jacobian through FMI",
        "",
        jacobian_table(rep),
        "",
        "x_{k+1} = A·x_k + B·u_k over one step of h = "
        f"{rep.h:g} s, built through FMI only (get/set FMU state, inputs and start values "
        "perturbed, the state read from the outputs) and compared with the analytic "
        "linearization of plant/: `control.linearize` of `derivatives` at the four RK4 stages, "
        "chained. Errors are max|ΔA|/max|A − I| and max|ΔB|/max|B|; "
        f"{'all within' if jac_ok else 'NOT all within'} 1e-5. The ZOH of the continuous "
        "linearization is exact at hover (A nilpotent) and O(h) off at the moving point.",
    ]


def markdown(rep: Linearization, link_prefix: str = "") -> str:
    """The Markdown section (without its title); images linked as ``link_prefix + file``."""
    sections = [_intro(rep), _attitude_section(rep, link_prefix),
                _inertia_and_sampled_section(rep), _steps_section(rep, link_prefix),
                _reaching_section(rep, link_prefix), _position_section(rep, link_prefix),
                _jacobian_section(rep)]
    if rep.notes:
        sections.append(["Notes: " + " ".join(rep.notes)])
    return "\n\n".join("\n".join(part) for part in sections) + "\n"
