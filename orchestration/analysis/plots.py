"""Figures in the style of the paper's Figs. 5–8, drawn from Results alone (PNG, Agg).

Per case (ground = Figs. 5/6, aerial = Figs. 7/8):

* Fig. 5/7 compare the controllers in the nominal run: (a) 3-D paths of the target and of the
  quadrotor, (b) position components and the distance ρ with ρd marked, (c) attitude angles with
  their references and the attitude error ‖e‖∞.
* Fig. 6/8 overlay the PC&STSM runs of every variation (nominal, disturbances, ±30 % m and I)
  with the same three panels.

Figures are built on :class:`matplotlib.figure.Figure` with the Agg canvas directly, so the
global pyplot backend is never touched (only :func:`show_signals`, for ``quadtrack simulate
--show-plot``, opens a pyplot window). Missing scenarios are left out; a figure with no data at
all is not written.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from quadtrack.orchestration.analysis import metrics
from quadtrack.orchestration.analysis.tables import (
    CONTROLLER_LABEL,
    VARIATION_LABEL,
    VARIATION_ORDER,
    parse_name,
)
from quadtrack.orchestration.cosim import Results, save_figure

FIGURE_NUMBERS = {"ground": (5, 6), "aerial": (7, 8)}
CONTROLLER_COLOR = {"pcstsm": "tab:blue", "smc2": "tab:red"}
VARIATION_COLOR = {"nominal": "tab:blue", "disturbed": "tab:green", "heavy": "tab:orange",
                   "light": "tab:purple"}
TARGET_STYLE = {"color": "k", "linestyle": "--", "linewidth": 1.2}
AXIS_LABEL = {"phi": "φ (rad)", "theta": "θ (rad)", "psi": "ψ (rad)"}


def _runs(results_by_name: Mapping[str, Results], case: str) -> dict[tuple[str, str], Results]:
    out = {}
    for name, res in results_by_name.items():
        p = parse_name(name)
        if p is not None and p[0] == case and res is not None and len(res) > 0:
            out[(p[1], p[2])] = res
    return out


def _new(nrows: int = 1, height: float = 2.2, width: float = 8.0) -> Figure:
    fig = Figure(figsize=(width, max(3.5, height * nrows)), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    return save_figure(fig, path, dpi=120)


def paths_3d(curves, title: str) -> Figure:
    """3-D paths. ``curves``: list of (label, Results, color); the target comes from the first."""
    fig = _new(width=7.5, height=6.0)
    ax = fig.add_subplot(projection="3d")
    first = curves[0][1]
    ax.plot(first["target_x"], first["target_y"], first["target_z"], label="target", **TARGET_STYLE)
    for label, res, color in curves:
        ax.plot(res["x"], res["y"], res["z"], color=color, linewidth=1.2, label=label)
        ax.scatter([res["x"][0]], [res["y"][0]], [res["z"][0]], color=color, marker="o", s=18)
    ax.scatter([first["target_x"][0]], [first["target_y"][0]], [first["target_z"][0]],
               color="k", marker="s", s=18)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(title)
    ax.legend(loc="upper left", fontsize="small")
    return fig


def position_panels(curves, title: str, rho_d: float = metrics.RHO_D,
                    band: float = metrics.RHO_BAND) -> Figure:
    """x, y, z over time (quadrotor solid, target dashed) and ρ(t) with ρd and its band."""
    fig = _new(4)
    axs = fig.subplots(4, 1, sharex=True)
    first = curves[0][1]
    for ax, q in zip(axs[:3], "xyz", strict=True):
        ax.plot(first.time, first[f"target_{q}"], label="target", **TARGET_STYLE)
        for label, res, color in curves:
            ax.plot(res.time, res[q], color=color, linewidth=1.1, label=label)
        ax.set_ylabel(f"{q} (m)")
        ax.grid(True, alpha=0.3)
    ax = axs[3]
    t_end = max(res.time[-1] for _, res, _ in curves)
    ax.axhspan(rho_d - band, rho_d + band, color="0.85", label=f"ρd ± {band * 100:g} cm")
    ax.axhline(rho_d, color="k", linestyle=":", linewidth=1.0, label=f"ρd = {rho_d:g} m")
    for label, res, color in curves:
        ax.plot(res.time, metrics.distance(res), color=color, linewidth=1.1, label=label)
    ax.set_ylabel("ρ (m)")
    ax.set_xlabel("time (s)")
    ax.set_xlim(0.0, t_end)
    ax.grid(True, alpha=0.3)
    axs[0].legend(loc="best", fontsize="small", ncol=3)
    ax.legend(loc="best", fontsize="small", ncol=2)
    axs[0].set_title(title)
    return fig


def attitude_panels(curves, title: str, band: float = metrics.ATT_BAND) -> Figure:
    """φ, θ, ψ over time (solid) with their references Θd (dashed, same colour), and ‖e‖∞."""
    fig = _new(4)
    axs = fig.subplots(4, 1, sharex=True)
    for ax, a in zip(axs[:3], metrics.ATTITUDE_AXES, strict=True):
        for label, res, color in curves:
            ax.plot(res.time, res[a], color=color, linewidth=1.1, label=label)
            ax.plot(res.time, res[f"{a}_d"], color=color, linewidth=1.0, linestyle="--",
                    alpha=0.8)
        ax.set_ylabel(AXIS_LABEL[a])
        ax.grid(True, alpha=0.3)
    ax = axs[3]
    for label, res, color in curves:
        ax.semilogy(res.time, np.maximum(metrics.attitude_error_inf(res), 1e-6), color=color,
                    linewidth=1.0, label=label)
    ax.axhline(band, color="k", linestyle=":", linewidth=1.0, label=f"{band:g} rad")
    ax.set_ylabel("‖Θ − Θd‖∞ (rad)")
    ax.set_xlabel("time (s)")
    ax.set_xlim(0.0, max(res.time[-1] for _, res, _ in curves))
    ax.grid(True, alpha=0.3, which="both")
    axs[0].plot([], [], color="0.4", linestyle="--", linewidth=1.0,
                label="dashed: reference (φd, θd, ψd)")
    axs[0].legend(loc="best", fontsize="x-small", ncol=2)
    ax.legend(loc="best", fontsize="small", ncol=3)
    axs[0].set_title(title)
    return fig


def write_figures(results_by_name: Mapping[str, Results], outdir, *, rho_d: float = metrics.RHO_D,
                  rho_band: float = metrics.RHO_BAND,
                  att_band: float = metrics.ATT_BAND) -> list[Path]:
    """Write Figs. 5–8 (a: 3-D paths, b: position and ρ, c: attitude) as PNG in ``outdir``.

    Files: ``fig5a_ground_paths.png``, ``fig5b_ground_position.png``,
    ``fig5c_ground_attitude.png``, ``fig6a_ground_variations_paths.png`` … and the same for the
    aerial case as Figs. 7 and 8. Returns the paths written.
    """
    outdir = Path(outdir)
    written = []
    for case, (n_cmp, n_var) in FIGURE_NUMBERS.items():
        runs = _runs(results_by_name, case)
        cmp_curves = [(CONTROLLER_LABEL[c], runs[("nominal", c)], CONTROLLER_COLOR[c])
                      for c in ("pcstsm", "smc2") if ("nominal", c) in runs]
        var_curves = [(f"PC&STSM, {VARIATION_LABEL[v]}", runs[(v, "pcstsm")], VARIATION_COLOR[v])
                      for v in VARIATION_ORDER if (v, "pcstsm") in runs]
        for number, curves, stem, what in (
                (n_cmp, cmp_curves, f"{case}", "nominal, PC&STSM vs 2-SMC"),
                (n_var, var_curves if len(var_curves) > 1 else [], f"{case}_variations",
                 "PC&STSM under disturbances and ±30 % m, I")):
            if not curves:
                continue
            label = f"Fig. {number}, {case} target, {what}"
            figs = (("a", "paths", paths_3d(curves, f"{label}: paths")),
                    ("b", "position", position_panels(curves, f"{label}: position and distance",
                                                      rho_d, rho_band)),
                    ("c", "attitude", attitude_panels(curves, f"{label}: attitude", att_band)))
            for sub, kind, fig in figs:
                written.append(_save(fig, outdir / f"fig{number}{sub}_{stem}_{kind}.png"))
    return written


# -- any recorded run (quadtrack simulate --show-plot) ------------------------------------------
SIGNAL_GROUPS = (
    ("position (m)", ("x", "y", "z", "target_x", "target_y", "target_z")),
    ("attitude (rad)", ("phi", "theta", "psi", "phi_d", "theta_d", "psi_d")),
    ("distance ρ (m)", ("rho",)),
    ("input U1 (N)", ("U1",)),
    ("inputs U2–U4 (N·m)", ("U2", "U3", "U4")),
)
_AXIS_SUFFIX = re.compile(r"^(.+?)_?(x|y|z|phi|theta|psi)$")
_AXIS_PREFIX = re.compile(r"^(phi|theta|psi)_(.+)$")


def family(name: str) -> str:
    """The panel of a signal outside :data:`SIGNAL_GROUPS`: its name without the axis
    (``vx`` -> ``v``, ``d1_phi`` -> ``d1``, ``theta_dot`` -> ``*_dot``), else the name."""
    m = _AXIS_PREFIX.match(name)
    if m:
        return f"*_{m.group(2)}"
    m = _AXIS_SUFFIX.match(name)
    return m.group(1) if m else name


def signal_panels(names) -> list[tuple[str, list[str]]]:
    """(panel title, signal names) for the recorded ``names`` (time excluded): position,
    attitude, distance and the inputs first, then one panel per family of the others."""
    names = [n for n in names if n != "time"]
    panels, used = [], set()
    for title, members in SIGNAL_GROUPS:
        present = [n for n in members if n in names]
        if present:
            panels.append((title, present))
            used.update(present)
    others: dict[str, list[str]] = {}
    for n in names:
        if n not in used:
            others.setdefault(family(n), []).append(n)
    panels += [(key if len(ns) > 1 else ns[0], ns) for key, ns in others.items()]
    return panels


def signal_figure(res: Results, title: str = "", fig: Figure | None = None) -> Figure:
    """Every recorded signal of ``res`` over time, one panel per :func:`signal_panels` group
    (like fmpy's plot_result, grouped); a target or reference is dashed."""
    panels = signal_panels(res.names)
    if fig is None:
        fig = _new(len(panels), height=1.8)
    axs = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0])
    for ax, (label, members) in zip(axs, panels, strict=True):
        for n in members:
            dashed = n.startswith("target_") or n.endswith("_d")
            ax.plot(res.time, res[n], linewidth=1.0, label=n, linestyle="--" if dashed else "-")
        ax.set_ylabel(label, fontsize="small")
        ax.grid(True, alpha=0.3)
        if len(members) > 1:
            ax.legend(loc="best", fontsize="x-small", ncol=min(len(members), 6))
    axs[-1].set_xlabel("time (s)")
    if len(res):
        axs[-1].set_xlim(res.time[0], res.time[-1])
    if title:
        axs[0].set_title(title)
    return fig


def show_signals(res: Results, title: str = "") -> Figure:
    """:func:`signal_figure` in a pyplot window (blocks until it is closed; with a
    non-interactive backend such as Agg it returns at once)."""
    import matplotlib.pyplot as plt

    n = len(signal_panels(res.names))
    fig = plt.figure(figsize=(9.0, min(2.0 * n, 40.0)), layout="constrained")
    signal_figure(res, title, fig)
    if plt.get_backend().lower() != "agg":
        plt.show()
    return fig


__all__ = ["attitude_panels", "family", "paths_3d", "position_panels", "show_signals",
           "signal_figure", "signal_panels", "write_figures"]
