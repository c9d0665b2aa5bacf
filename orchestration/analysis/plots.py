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

from quadtrack.contract.errors import UsageError
from quadtrack.orchestration.analysis import metrics
from quadtrack.orchestration.analysis.tables import (
    CONTROLLER_LABEL,
    VARIATION_LABEL,
    VARIATION_ORDER,
    parse_name,
)
from quadtrack.orchestration.analysis.units import axis_label
from quadtrack.orchestration.cosim import Results, file_problem, save_figure, write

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


# -- any recorded run (quadtrack simulate --plot-file / --show-plot) ----------------------------
#: the panels of the first figure, in this order: (title, the variables it shows)
SIGNAL_GROUPS = (
    ("position", ("x", "y", "z", "target_x", "target_y", "target_z")),
    ("attitude", ("phi", "theta", "psi", "phi_d", "theta_d", "psi_d")),
    ("distance ρ", ("rho",)),
    # what the plant's rotors applied, beside what the controller asked for
    ("thrust U1", ("U1", "U1_applied")),
    ("torques U2–U4", ("U2", "U3", "U4", "U2_applied", "U3_applied", "U4_applied")),
)
#: readable titles of the other panels, by family (:func:`family`); others keep the family
FAMILY_TITLE = {"v": "velocity", "*_dot": "angle rate", "target_v": "target velocity",
                "target_a": "target accel.", "d1": "force d1", "d2": "disturbance d2",
                "meas": "measured target", "est_var": "var. position",
                "est_var_v": "var. velocity", "est_var_a": "var. accel."}
#: at most this many panels in one figure
MAX_PANELS = 6
PLOT_SUFFIXES = (".png", ".svg", ".pdf")
_AXIS_SUFFIX = re.compile(r"^(.+?)_?(x|y|z|phi|theta|psi)$")
_AXIS_PREFIX = re.compile(r"^(phi|theta|psi)_(.+)$")
_AXIS_OF = re.compile(r"(x|y|z|phi|theta|psi)(?:_d|_dot)?$")


def variable(name: str) -> str:
    """The variable of a column: ``QuadrotorPlant.x`` -> ``x`` (``--qualified-names``)."""
    return name.rsplit(".", 1)[-1]


def family(name: str) -> str:
    """The panel of a signal outside :data:`SIGNAL_GROUPS`: its name without the axis
    (``vx`` -> ``v``, ``d1_phi`` -> ``d1``, ``theta_dot`` -> ``*_dot``), else the name."""
    name = variable(name)
    m = _AXIS_PREFIX.match(name)
    if m:
        return f"*_{m.group(2)}"
    m = _AXIS_SUFFIX.match(name)
    return m.group(1) if m else name


def signal_panels(names, units=None) -> list[tuple[str, list[str]]]:
    """(axis label, column names) of the panels for the recorded ``names`` (time excluded):
    position, attitude, distance and the inputs first, then one panel per family of the
    others; each label carries the unit of its signals (``units``: column -> unit, from the
    modelDescriptions; a panel is split where its signals' units differ)."""
    units = units or {}
    names = [n for n in names if n != "time"]
    groups, used = [], set()
    for title, members in SIGNAL_GROUPS:
        present = [n for n in names if variable(n) in members]
        present.sort(key=lambda n: members.index(variable(n)))
        if present:
            groups.append((title, present))
            used.update(present)
    others: dict[str, list[str]] = {}
    for n in names:
        if n not in used:
            others.setdefault(family(n), []).append(n)
    groups += [(FAMILY_TITLE.get(key, key) if len(ns) > 1 else variable(ns[0]), ns)
               for key, ns in others.items()]
    panels = []
    for title, members in groups:
        by_unit: dict[str, list[str]] = {}
        for n in members:
            by_unit.setdefault(units.get(n, ""), []).append(n)
        split = len(by_unit) > 1  # a lone signal of a split panel is named after itself
        panels += [(axis_label(variable(ns[0]) if split and len(ns) == 1 else title, unit), ns)
                   for unit, ns in by_unit.items()]
    return panels


def _new_signal_figure(n: int) -> Figure:
    fig = Figure(figsize=(10.0, 1.2 + 1.9 * n), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _draw_panels(fig: Figure, res: Results, panels, title: str) -> Figure:
    axs = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (label, members) in zip(axs, panels, strict=True):
        colors: dict[str, str] = {}
        for n in members:
            v = variable(n)
            dashed = v.startswith("target_") or v.endswith("_d")
            m = _AXIS_OF.search(v.removeprefix("target_"))
            key = m.group(1) if m else v  # x and target_x, phi and phi_d share a colour
            color = colors.setdefault(key, f"C{len(colors) % 10}")
            ax.plot(res.time, res[n], linewidth=1.1, label=n, color=color,
                    linestyle="--" if dashed else "-")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if len(members) > 1:
            # outside the axes, on the right: it never hides a curve
            ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize="small")
    axs[-1].set_xlabel("time (s)")
    if len(res):
        axs[-1].set_xlim(res.time[0], res.time[-1])
    if title:
        axs[0].set_title(title)
    return fig


_CORE = {v for _, members in SIGNAL_GROUPS for v in members}


def signal_pages(res: Results, title: str = "", units=None,
                 max_panels: int = MAX_PANELS) -> list[tuple[str, list]]:
    """(title, panels) of each figure of :func:`signal_figures`: the tracking panels
    (position, attitude, distance, thrust, torques) first, the others after them in figures
    of at most ``max_panels`` panels; one figure when everything fits."""
    units = units if units is not None else res.meta.get("units", {})
    panels = signal_panels(res.names, units)
    if not panels:
        raise UsageError("nothing to plot: the results hold no signal besides time")
    core = [p for p in panels if all(variable(n) in _CORE for n in p[1])]
    rest = [p for p in panels if p not in core]
    if len(panels) <= max_panels:
        chunks = [panels]
    else:
        chunks = [core[i:i + max_panels] for i in range(0, len(core), max_panels)]
        chunks += [rest[i:i + max_panels] for i in range(0, len(rest), max_panels)]
    if len(chunks) == 1:
        return [(title, chunks[0])]
    return [(f"{title} ({k}/{len(chunks)})".strip(), c) for k, c in enumerate(chunks, 1)]


def signal_figures(res: Results, title: str = "", units=None,
                   max_panels: int = MAX_PANELS) -> list[Figure]:
    """Every recorded signal of ``res`` over time, in figures of at most ``max_panels``
    panels (:func:`signal_pages`); a target or reference is dashed, in its signal's colour.
    ``units`` (column -> modelDescription unit) default to ``res.meta["units"]``, which
    :func:`quadtrack.simulate` and ``quadtrack simulate`` set."""
    return [_draw_panels(_new_signal_figure(len(panels)), res, panels, page)
            for page, panels in signal_pages(res, title, units, max_panels)]


def signal_figure(res: Results, title: str = "", units=None) -> Figure:
    """The first figure of :func:`signal_figures` (the tracking signals)."""
    return signal_figures(res, title, units)[0]


def plot_paths(path, count: int) -> list[Path]:
    """The files of ``count`` figures written to ``path``: ``path`` itself, then
    ``<stem>-2<suffix>``, ... (a PDF holds them all as pages of one file)."""
    path = Path(path)
    if path.suffix.lower() == ".pdf":
        return [path]
    return [path] + [path.with_name(f"{path.stem}-{k}{path.suffix}") for k in range(2, count + 1)]


def check_plot_file(path) -> Path:
    """``path`` if matplotlib can write a plot there by its suffix (PNG, SVG or PDF) into an
    existing folder; UsageError otherwise, before anything runs."""
    path = Path(path)
    if path.suffix.lower() not in PLOT_SUFFIXES:
        raise UsageError(f"--plot-file {path}: give a file ending in "
                         f"{', '.join(PLOT_SUFFIXES)}")
    if not path.parent.is_dir():
        raise UsageError(f"--plot-file {path}: the folder {path.parent} does not exist")
    problem = file_problem(path, "--plot-file")  # a folder, one refusing files, a block device
    if problem:
        raise UsageError(problem)
    return path


def write_signal_plots(res: Results, path, title: str = "", units=None) -> list[Path]:
    """Write :func:`signal_figures` to ``path`` (PNG, SVG or PDF by its suffix; more than one
    figure: see :func:`plot_paths`); the files written."""
    path = check_plot_file(path)
    figs = signal_figures(res, title, units)
    paths = plot_paths(path, len(figs))
    if path.suffix.lower() == ".pdf":
        from matplotlib.backends.backend_pdf import PdfPages

        def pages(f):
            with PdfPages(f) as pdf:
                for fig in figs:
                    pdf.savefig(fig)

        write(path, pages, binary=True)  # the one writer: atomic, links kept, the umask
        return paths
    for fig, p in zip(figs, paths, strict=True):
        save_figure(fig, p, dpi=110)
    return paths


#: matplotlib backends that draw into files only: no window can open
FILE_BACKENDS = ("agg", "cairo", "pdf", "pgf", "ps", "svg", "template")


def can_show() -> bool:
    """True if pyplot can open a window: its backend is interactive (not Agg, as matplotlib
    chooses without a display, nor another file backend)."""
    import matplotlib.pyplot as plt

    return plt.get_backend().lower() not in FILE_BACKENDS


def show_signals(res: Results, title: str = "", units=None) -> list:
    """:func:`signal_figures` in pyplot windows (blocks until they are closed; with a file
    backend such as Agg nothing is shown: see :func:`can_show`). Returns the pyplot
    figures."""
    import matplotlib.pyplot as plt

    figs = []
    for page, panels in signal_pages(res, title, units):
        fig = plt.figure(figsize=(10.0, 1.2 + 1.9 * len(panels)), layout="constrained")
        figs.append(_draw_panels(fig, res, panels, page))
    if can_show():
        plt.show()
    return figs


__all__ = ["MAX_PANELS", "PLOT_SUFFIXES", "attitude_panels", "can_show", "check_plot_file",
           "family", "paths_3d", "plot_paths", "position_panels", "show_signals",
           "signal_figure", "signal_figures", "signal_pages", "signal_panels", "variable",
           "write_figures", "write_signal_plots"]
