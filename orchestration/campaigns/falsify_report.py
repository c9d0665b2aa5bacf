"""DIR/report.md of a falsification, from DIR's files alone (falsify.json, runs/, the worst
sample's trace): the ARCH-COMP protocol's table for the optimizer and for random sampling (FR,
simulations to the first violation, the lowest robustness of each run, the tests), the
counterexamples' validation through the Python FMUs, what the runs had (every parameter value
and its source, scenario.py), the best robustness against evaluations
of every run, the worst sample's parameters and how to replay it, and a figure of its run."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..analysis import html_report
from ..cosim import save_figure
from . import arch, scenario, store
from .falsify import META, RANDOM, WORST, csv_path, run_folder
from .report import _table


def _series(folder: Path) -> tuple[np.ndarray, dict[str, list]] | None:
    table = store.read_dataset(folder)
    if table is None:
        return None
    cols = {n: table[n].to_pylist() for n in table.column_names}
    return np.asarray(cols["robustness"], dtype=float), cols


def _fmt(v: float) -> str:
    return "–" if v is None or math.isnan(v) else ("−inf (failed)" if v == -math.inf
                                                   else f"{v:.4g}")


#: How the report names each method.
LABELS = {"de": "differential evolution", "cma": "CMA-ES with restarts",
          RANDOM: "random sampling"}


def _plot_progress(runs: dict[str, list[np.ndarray]], path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    for (method, series), color in zip(runs.items(), ("C0", "C1"), strict=False):
        for r, values in enumerate(series):
            if not values.size:
                continue
            k = np.arange(1, values.size + 1)
            finite = np.where(np.isfinite(values), values, np.nan)
            ax.plot(k, finite, ".", ms=2, alpha=0.25, color=color)
            ax.step(k, np.minimum.accumulate(values), where="post", color=color, lw=1,
                    label=f"{LABELS.get(method, method)}: best so far" if r == 0 else None)
    ax.axhline(0, color="k", lw=0.8, ls="--")
    ax.set_xlabel("evaluations")
    ax.set_ylabel("robustness")
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)  # the one writer
    plt.close(fig)


def _thresholds(name: str, stl: str, consts: dict[str, float]) -> dict[str, float]:
    """The named constants of the formula as lines on the panel of signal ``name``."""
    rho_d, band = consts["rho_d"], consts["band"]
    if name == "rho":
        out = {k: consts[k] for k in ("rho_min", "rho_max") if k in stl}
        if "band" in stl:
            out.update({"rho_d + band": rho_d + band, "rho_d - band": rho_d - band})
        return out
    if name == "rho_error" and "band" in stl:
        return {"+band": band, "-band": -band}
    return {}


def _plot_worst(trace: dict[str, np.ndarray], meta: dict, path: Path) -> bool:
    """One row per signal the requirement uses, over the worst run: the whole record, and
    beside it the record from 1 s on around the formula's thresholds."""
    import matplotlib.pyplot as plt

    from ..analysis import metrics
    from ..cosim import Results
    from .requirements import DERIVED, constants, derived, signal_names, used

    names = list(trace)
    res = Results(names, np.column_stack([trace[n] for n in names]))
    rho_d = float(meta["spec"].get("rho_d", metrics.RHO_D))
    consts = constants(rho_d, float(meta["spec"].get("band", metrics.RHO_BAND)))
    shown = used(meta["stl"], signal_names(names)) or ["rho"]
    fig, axes = plt.subplots(len(shown), 2, figsize=(10, 2.5 * len(shown)), squeeze=False)
    t = res.time
    late = t >= min(1.0, float(t[-1]) / 2)
    for row, n in zip(axes, shown, strict=True):
        y = derived(res, n, rho_d) if n in DERIVED else res[n]
        lines = _thresholds(n, meta["stl"], consts)
        for ax, sel in ((row[0], slice(None)), (row[1], late)):
            ax.plot(t[sel], y[sel], lw=1.2)
            for label, value in lines.items():
                ax.axhline(value, color="k", lw=0.8, ls="--")
                ax.annotate(label, (t[sel][-1], value), fontsize=7, ha="right", va="bottom")
            ax.grid(alpha=0.3)
        row[0].set_ylabel(n)
        if lines:
            lo = min(float(y[late].min()), *lines.values())
            hi = max(float(y[late].max()), *lines.values())
            pad = 0.15 * (hi - lo or 1.0)
            row[1].set_ylim(lo - pad, hi + pad)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].set_title(f"worst parameter set: {meta['stl']}", fontsize=9)
    axes[0, 1].set_title("from 1 s on, around the thresholds", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)  # the one writer
    plt.close(fig)
    return True


def _method_rows(meta: dict, directory: Path) -> tuple[dict, dict, list]:
    """Per method its runs' robustness series and :class:`~.arch.MethodStats`, from the
    stored runs; and the worst run's columns."""
    budget = int(meta["budget"])
    series: dict[str, list[np.ndarray]] = {}
    stats: dict[str, arch.MethodStats] = {}
    worst = None
    for method in (meta.get("optimizer", "de"), RANDOM):
        series[method], summaries = [], []
        for r in range(int(meta.get("runs", 1))):
            got = _series(run_folder(directory, method, r))
            if got is None:
                continue
            values, cols = got
            series[method].append(values)
            points = [{p: cols[p][i] for p in meta["parameters"]} for i in range(values.size)]
            summaries.append(arch.summarize(values, cols["wall_s"], points, budget))
            if method != RANDOM and (worst is None or values.min() < worst[0].min()):
                worst = (values, cols, r)
        stats[method] = arch.MethodStats(method, budget, tuple(summaries))
    return series, stats, worst


def runs_had_section(meta: dict) -> list[str]:
    """The report's "What the runs had" (scenario.values_section, as in a campaign's report):
    every parameter value of the falsified system's runs with its source, the searched ones
    marked varied; nothing for a folder whose falsify.json predates the values."""
    if not meta.get("values"):
        return []
    labels = {meta["system"]: meta.get("label", meta["system"])}
    return ["## What the runs had", scenario.values_section(
        meta["values"], meta.get("parameters", ()), labels, meta.get("scenario"))]


def write_report(directory) -> Path:
    """Write DIR/report.md and DIR/figures/ of a falsification; returns the report's path.
    FileNotFoundError if DIR holds none."""
    import matplotlib

    matplotlib.use("Agg")
    directory = Path(directory)
    meta_path = directory / META
    if not meta_path.is_file():
        raise FileNotFoundError(f"{directory}: no {META} (not a falsification's folder)")
    meta = json.loads(meta_path.read_text())
    series, stats, worst = _method_rows(meta, directory)
    if worst is None:
        raise FileNotFoundError(f"{directory}: no evaluation stored yet")
    de, cols, worst_run = worst
    budget = int(meta["budget"])
    figs = directory / "figures"
    figs.mkdir(exist_ok=True)
    best = int(np.argmin(de))
    label = meta.get("label", meta["system"])
    until = meta.get("until", "budget")
    runs = int(meta.get("runs", 1))
    parts = [f"# Falsification of {meta['requirement']} on {label}",
             f"Spec {meta['name']}; requirement `{meta['requirement']}`: `{meta['stl']}`; "
             f"{runs} run(s) of each method, run r at seed {meta['seed']} + r; budget "
             f"{budget} simulations per run (population {meta['population']}), each run "
             + ("ending at its first violation (the ARCH-COMP protocol)" if until == "violation"
                else "spending its whole budget on the worst violation")
             + f"; the box: {', '.join(meta['factors'])}."]
    rows = []
    for method, st in stats.items():
        if not st.runs:
            continue
        rows.append([LABELS.get(method, method), f"{st.k}/{len(st.runs)}",
                     f"{st.mean_simulations:.4g}" if st.k else "–",
                     f"{st.median_simulations:.4g}" if st.k else "–",
                     ", ".join(_fmt(b) for b in st.best)])
    parts.append(_table(["method", "FR", "mean simulations to violation",
                         "median simulations to violation", "lowest robustness of each run"],
                        rows))
    opt = stats[meta.get("optimizer", "de")]
    if opt.runs and stats[RANDOM].runs and len(opt.runs) == len(stats[RANDOM].runs):
        c = arch.compare(opt, stats[RANDOM])
        parts.append(f"Means and medians over the falsified runs only. Fisher's exact test on "
                     f"FR (two-sided): p = {c.fisher_p:.3g}; Mann-Whitney U test on the "
                     f"simulations to the first violation, an unfalsified run counted as "
                     f"{budget + 1} (two-sided): p = {c.mannwhitney_p:.3g}.")
    parts.append("The ARCH-COMP validation CSV (one row per run): "
                 + ", ".join(f"`{csv_path(Path('.'), m)}`" for m in stats) + ".")
    checked = meta.get("validations") or []
    if checked:
        bad = [v for v in checked if not v["agrees"]]
        parts.append(f"Each counterexample (`counterexamples/<method>-<run>.ssv`) simulated "
                     f"again from its file through the master and the Python FMUs: "
                     f"{len(checked) - len(bad)} of {len(checked)} with the same robustness "
                     "(tolerance 0: the twins are bit for bit the Python FMUs)"
                     + ("." if not bad else "; DIFFERENT: " + ", ".join(
                         f"{v['method']} run {v['run']} ({v['batch']} against {v['replay']})"
                         for v in bad) + "."))
    parts += runs_had_section(meta)
    _plot_progress(series, figs / "robustness_vs_evaluations.png")
    parts += ["## Robustness against evaluations",
              "Every run of each method. Dots: each evaluation (failed runs, −inf, not drawn); "
              "lines: the lowest so far.",
              "![robustness against evaluations](figures/robustness_vs_evaluations.png)"]
    status = cols["status"][best]
    params = [[p, f"{cols[p][best]!r}"] for p in meta["parameters"]]
    parts += ["## The worst parameter set",
              f"Run {worst_run}, evaluation {best + 1}, status {status}, robustness "
              f"{_fmt(de[best])}." + (f" Error: {cols['error'][best]}" if status != "ok" else ""),
              _table(["parameter", "value"], params)]
    spec = meta["spec"]
    system = next(s for s in spec["system"] if s["name"] == meta["system"])
    stop, every = spec["stop_time"], spec.get("output_interval", 0.01)
    parts.append(f"Replay: `quadtrack simulate {system['ssd']} --parameters {WORST} "
                 f"--stop-time {stop:g} --output-interval {every:g}` from this folder; "
                 f"{WORST} holds every sampled parameter (tied ones included) on top of the "
                 "system's own parameter files.")
    replay = meta.get("replayed")
    if replay is not None:
        same = replay == float(de[best]) or (math.isinf(replay) and math.isinf(de[best]))
        parts.append(f"Run again by the same workers: robustness {_fmt(replay)} "
                     f"({'the same, bit for bit' if same else 'DIFFERENT'}).")
    trace = store.read_trace(directory, meta["system"], best)
    if trace is not None and _plot_worst(trace, meta, figs / "worst_run.png"):
        parts.append("![the worst run](figures/worst_run.png)")
    # the one writer: report.md and report.html, its rendering
    return html_report.write_report(directory / "report.md", "\n\n".join(parts) + "\n")
