"""DIR/report.md of a campaign, computed from DIR/runs.parquet (plus DIR/rho.parquet or the
traces for the ρ(t) envelopes, and DIR/campaign.json for labels, when they are there).

Sections: success and settling per system, what the runs had (every parameter value per
system and its source, the stated scenario: scenario.py), the envelope map of a grid campaign
(envelope.py), each requirement's satisfaction rate and
robustness distribution, the Sobol' indices (a ``saltelli`` design; also written to
DIR/sensitivity.parquet), settle-time histogram and CDF, settle time against each varied
parameter, percentile envelopes of ρ(t), the worst parameter sets with their values, and the
paired comparison of two systems on identical parameter sets.
"""

from __future__ import annotations

import logging
import math
import re
from pathlib import Path

import numpy as np

from ..analysis import html_report
from ..cosim import save_figure
from ..extras import require
from . import envelope, scenario, sensitivity, store
from .requirements import fallback_reason
from .worker import METRICS

_FIXED = {"sample", "system", "status", "error", "wall_s", *METRICS}
PERCENTILES = (5, 25, 50, 75, 95)
#: The most runs per system the ρ(t) envelopes are drawn from (every k-th of the ok runs past
#: it): the matrix is bounded (20 000 runs of 8 s recorded every 10 ms: 128 MB) whatever the
#: size of the study, and the 5 % and 95 % percentiles of 20 000 draws sit within about 0.3
#: percentile points of the whole population's (binomial, 95 %).
ENVELOPE_RUNS = 20_000
#: The prefix of a requirement's satisfaction output (0 or 1 per run) among the indices.
SAT = "sat."


def _strings(col) -> np.ndarray:
    """A string column as an object array of its values (None where null) that shares one
    Python str per distinct value: a str per run (``to_pylist``) took about 56 bytes a run
    and column (150 MiB for the three of 917 504 runs), the pointers take 8."""
    enc = require("pyarrow.compute").dictionary_encode(col.combine_chunks())
    values = np.array([*enc.dictionary.to_pylist(), None], dtype=object)
    return values[enc.indices.fill_null(len(enc.dictionary)).to_numpy(zero_copy_only=False)]


def _columns(table) -> dict[str, np.ndarray]:
    out = {}
    for n in table.column_names:  # numbers without a Python float each (10^6-run studies)
        col = table[n]
        out[n] = (_strings(col) if n in ("system", "status", "error")
                  else col.cast("float64").to_numpy(zero_copy_only=False))
    return out


def _fmt(v: float, unit: str = "", digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    return f"{v:.{digits}g}{unit}"


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion k/n (n > 0)."""
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    # at k = 0 or k = n the bound is exactly 0 or 1 (c - h, c + h round to 1e-17 off it)
    return (0.0 if k == 0 else max(0.0, c - h)), (1.0 if k == n else min(1.0, c + h))


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def success_section(c, systems, labels, goal) -> str:
    rows = []
    for s in systems:
        sel = c["system"] == s
        n = int(sel.sum())
        ok = sel & (c["status"] == "ok")
        ts = c["settle_time_s"][ok]
        settled = np.isfinite(ts)
        fast = int((ts[settled] < goal).sum())
        lo, hi = wilson(fast, n) if n else (math.nan, math.nan)
        rows.append([labels.get(s, s), str(n), f"{int(ok.sum())} ({ok.sum() / max(n, 1):.1%})",
                     f"{int(settled.sum())}", f"{fast / max(n, 1):.1%} [{lo:.1%}, {hi:.1%}]",
                     _fmt(float(np.median(ts[settled])) if settled.any() else math.nan, " s"),
                     _fmt(float(np.percentile(ts[settled], 90)) if settled.any() else math.nan,
                          " s")])
    return _table(["system", "runs", "ok", "settled", f"P(settle < {goal:g} s) [95 % CI]",
                   "median settle", "90th pct settle"], rows)


def _plot_settle(c, systems, labels, goal, path: Path, band: float = 0.02):
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.0), layout="constrained")
    finite = c["settle_time_s"][np.isfinite(c["settle_time_s"])]
    bins = np.linspace(0, float(finite.max()) if finite.size else 1.0, 31)
    for k, s in enumerate(systems):
        sel = c["system"] == s
        ts = np.where(c["status"][sel] == "ok", c["settle_time_s"][sel], np.nan)
        ok = ts[np.isfinite(ts)]
        ax1.hist(ok, bins=bins, alpha=0.55, color=f"C{k}", label=labels.get(s, s))
        x = np.sort(ok)
        # CDF over every run: unsettled and failed runs never reach the band
        ax2.step(np.concatenate(([0.0], x)), np.arange(x.size + 1) / max(ts.size, 1),
                 where="post", color=f"C{k}", label=labels.get(s, s))
    for ax in (ax1, ax2):
        ax.axvline(goal, color="k", lw=0.8, ls="--", label=f"goal {goal:g} s")
        ax.set_xlabel(f"settle time, {band * 100:g} cm band (s)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    ax1.set_title("Histogram of the settled runs")
    ax1.set_ylabel("runs")
    ax2.set_title("Cumulative distribution (all runs)")
    ax2.set_ylabel("fraction of all runs settled")
    ax2.set_xlim(left=0)
    ax2.set_ylim(0, 1)
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def _plot_vs_params(c, systems, labels, params, ceiling: float, path: Path):
    """Settle time against each parameter (its unit from the block definitions); runs that
    did not settle (or failed) are crosses at ``ceiling`` (the stop time, s)."""
    import matplotlib.pyplot as plt

    from ..analysis.units import axis_label, parameter_unit

    n = len(params)
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 0.6 + 3.2 * rows),
                             squeeze=False, layout="constrained")
    for ax, p in zip(axes.flat, params, strict=False):
        for k, s in enumerate(systems):
            sel = c["system"] == s
            ts = c["settle_time_s"][sel]
            never = ~np.isfinite(ts)
            ax.plot(c[p][sel][~never], ts[~never], ".", ms=3, alpha=0.6, color=f"C{k}",
                    label=labels.get(s, s))
            ax.plot(c[p][sel][never], np.full(int(never.sum()), ceiling), "x", ms=3,
                    alpha=0.5, color=f"C{k}",
                    label=f"{labels.get(s, s)}: not settled or failed")
        ax.set_xlabel(axis_label(p, parameter_unit(p)))
        ax.set_ylabel("settle time (s)")
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    handles, names = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncol=min(len(names), 4),
               fontsize="small")
    fig.suptitle(f"Settle time against each varied parameter (crosses at {ceiling:g} s: not "
                 "settled or failed)")
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def envelope_samples(ok: np.ndarray, cap: int = ENVELOPE_RUNS) -> np.ndarray:
    """The ok runs' samples (sorted) the ρ(t) envelopes are drawn from: all of them up to
    ``cap``, else every k-th in sample order with k the smallest that keeps at most ``cap``
    (the design's order is a space-filling sequence, so every k-th sample is spread over the
    whole box)."""
    ok = np.unique(np.asarray(ok, dtype=np.int64))
    return ok if ok.size <= cap else ok[:: -(-ok.size // cap)]


def rho_matrix(directory: Path, c, system: str, cap: int = ENVELOPE_RUNS):
    """(t, ρ array of shape (runs, samples), ok runs of the system) of at most ``cap`` of
    the system's ok runs (:func:`envelope_samples`), from rho.parquet or else the traces;
    None if neither is stored."""
    ok = np.asarray(c["sample"][(c["system"] == system) & (c["status"] == "ok")],
                    dtype=np.int64)
    chosen = envelope_samples(ok, cap)

    def series():
        if any((Path(directory) / store.RHO).glob("part-*.parquet")):
            yield from ((step, r) for _, step, r in store.iter_rho(directory, system, chosen))
            return
        for s in chosen:
            tr = store.read_trace(directory, system, int(s))
            if tr is not None:
                yield (float(tr["time"][1] - tr["time"][0]),
                       np.sqrt(sum((tr[q] - tr[f"target_{q}"]) ** 2 for q in "xyz")))

    # each run's row goes into the matrix as it is read (no run is longer than the first
    # one's n, the shortest's length in the end): a list of the rows and the matrix made
    # of it were two copies (2 x 160 MB at the cap)
    m, k, n, dt = None, 0, 0, None
    for step, r in series():
        dt = step
        if m is None:
            n = len(r)
            m = np.empty((len(chosen), n))
        n = min(n, len(r))
        m[k, :n] = r[:n]
        k += 1
    if m is None:
        return None
    if k < len(chosen) or n < m.shape[1]:
        m = np.ascontiguousarray(m[:k, :n])
    return np.arange(n) * dt, m, int(ok.size)


def _plot_envelopes(directory, c, systems, labels, rho_d, path: Path) -> bool:
    import matplotlib.pyplot as plt

    data = {}
    for s in systems:  # a system's matrix at a time: only its percentiles are kept
        d = rho_matrix(directory, c, s)
        if d is not None:
            t, m, total = d
            # the matrix is not read again: its partition in place saves a copy of it
            data[s] = t, np.percentile(m, PERCENTILES, axis=0, overwrite_input=True), \
                m.shape[0], total
            del d, m
    if not data:
        return False
    fig, axes = plt.subplots(1, len(data), figsize=(5 * len(data), 3.8), squeeze=False,
                             sharey=True, layout="constrained")
    for k, (ax, (s, (t, p, runs, total))) in enumerate(zip(axes.flat, data.items(),
                                                             strict=True)):
        color = f"C{systems.index(s) if s in systems else k}"
        ax.fill_between(t, p[0], p[4], color=color, alpha=0.2, lw=0, label="5–95 %")
        ax.fill_between(t, p[1], p[3], color=color, alpha=0.45, lw=0, label="25–75 %")
        ax.plot(t, p[2], color=color, lw=1.2, label="median")
        ax.axhline(rho_d, color="k", lw=0.8, ls="--", label=f"ρd = {rho_d:g} m")
        ax.set_title(f"{labels.get(s, s)} ({runs} runs)" if runs == total else
                     f"{labels.get(s, s)} ({runs} of {total} runs)")
        ax.set_xlabel("time (s)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    axes.flat[0].set_ylabel("ρ (m)")
    fig.suptitle("Percentile envelopes of the distance ρ(t)")
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return True


def worst_section(c, systems, labels, params, n: int = 5) -> str:
    out = []
    for s in systems:
        idx = np.flatnonzero(c["system"] == s)
        failed = c["status"][idx] != "ok"
        ts = np.where(failed, np.inf, np.nan_to_num(c["settle_time_s"][idx], nan=1e300))
        order = idx[np.lexsort((-c["overshoot_m"][idx], -ts))][:n]
        rows = []
        for i in order:
            if c["status"][i] != "ok":
                what = "failed: " + str(c["error"][i]).splitlines()[0][:120]
            elif math.isnan(c["settle_time_s"][i]):
                what = "not settled"
            else:
                what = f"{c['settle_time_s'][i]:.3f} s"
            rows.append([str(int(c["sample"][i])), what, _fmt(c["overshoot_m"][i], " m")]
                        + [f"{c[p][i]:.4g}" for p in params])
        out.append(f"**{labels.get(s, s)}**\n\n" + _table(["set", "settle", "overshoot",
                                                          *params], rows))
    return "\n\n".join(out)


def paired_section(c, pair, labels, goal) -> str:
    a, b = pair
    sample = c["sample"].astype(np.int64)  # int() of each, truncated as int() does

    def last(system):
        """The sample numbers of the system's runs (sorted, each once) and the row of each
        one's last run: as arrays, not a dict per parameter set (150 MiB at 458 752)."""
        rows = np.flatnonzero(c["system"] == system)[::-1]
        got, first = np.unique(sample[rows], return_index=True)
        return got, rows[first]

    (sa_, ra), (sb_, rb) = last(a), last(b)
    common = np.intersect1d(sa_, sb_, assume_unique=True)
    if not common.size:
        return "No parameter set ran on both systems."
    ia = ra[np.searchsorted(sa_, common)]
    ib = rb[np.searchsorted(sb_, common)]

    def settle(ix):
        return np.where(c["status"][ix] == "ok", c["settle_time_s"][ix], np.nan)

    ta, tb = settle(ia), settle(ib)
    sa, sb = np.isfinite(ta), np.isfinite(tb)
    both = sa & sb
    d = ta[both] - tb[both]
    la, lb = labels.get(a, a), labels.get(b, b)
    rows = [
        ["parameter sets run on both", str(len(common))],
        [f"both settle / only {la} / only {lb} / neither",
         f"{int(both.sum())} / {int((sa & ~sb).sum())} / {int((~sa & sb).sum())} / "
         f"{int((~sa & ~sb).sum())}"],
        [f"P(settle < {goal:g} s): {la} vs {lb}",
         f"{np.mean(np.nan_to_num(ta, nan=np.inf) < goal):.1%} vs "
         f"{np.mean(np.nan_to_num(tb, nan=np.inf) < goal):.1%}"],
        [f"{la} settles faster (both settled)",
         f"{np.mean(d < 0):.1%}" if d.size else "–"],
        [f"median settle difference {la} − {lb} (both settled)",
         _fmt(float(np.median(d)) if d.size else math.nan, " s")],
        [f"median overshoot {la} vs {lb}",
         f"{_fmt(float(np.nanmedian(c['overshoot_m'][ia])), ' m')} vs "
         f"{_fmt(float(np.nanmedian(c['overshoot_m'][ib])), ' m')}"],
        [f"median RMS error after settling {la} vs {lb}",
         f"{_fmt(float(np.nanmedian(c['rms_error_m'][ia[both]])) if both.any() else math.nan)}"
         f" vs {_fmt(float(np.nanmedian(c['rms_error_m'][ib[both]])) if both.any() else math.nan)}"
         " m"],
    ]
    return _table(["paired on identical parameter sets", "value"], rows)


def satisfied(c, column: str) -> np.ndarray:
    """Per run: True where the run is ok and its robustness in ``column`` is > 0 (a failed
    run, a diverged one among them, does not satisfy; NaN is not > 0)."""
    return (np.asarray(c[column], dtype=float) > 0) & (c["status"] == "ok")


def requirements_section(c, systems, labels, reqs) -> str:
    """Per requirement and system: satisfied runs (robustness > 0; failed runs count as not
    satisfied) with a 95 % Wilson interval, the median and lowest robustness."""
    rows = []
    for r in reqs:
        col = c.get(f"req.{r['name']}")
        if col is None:
            continue
        for s in systems:
            sel = c["system"] == s
            n = int(sel.sum())
            rob = col[sel]
            ok = np.isfinite(rob)
            k = int(satisfied(c, f"req.{r['name']}")[sel].sum())
            lo, hi = wilson(k, n) if n else (math.nan, math.nan)
            if ok.any():
                low = int(np.argmin(rob[ok]))
                worst = f"{rob[ok][low]:.4g} (set {int(c['sample'][sel][ok][low])})"
            else:
                worst = "–"
            rows.append([f"`{r['name']}`", labels.get(s, s), str(n),
                         f"{k / max(n, 1):.1%} [{lo:.1%}, {hi:.1%}]",
                         _fmt(float(np.median(rob[ok])) if ok.any() else math.nan),
                         worst, str(n - int(ok.sum()))])
    formulas = "\n".join(f"* `{r['name']}`: `{r['stl']}`" + (f" ({r['description']})"
                                                              if r.get("description") else "")
                         + _fallback(r["stl"]) for r in reqs)
    return formulas + "\n\n" + _table(
        ["requirement", "system", "runs", "satisfied [95 % CI]", "median robustness",
         "lowest robustness", "not evaluated (failed)"], rows)


def _fallback(stl: str) -> str:
    """The note of a formula the array evaluator does not take: rtamt evaluated it."""
    why = fallback_reason(stl)
    return f"; evaluated by rtamt, run by run (outside the array evaluator's fragment: {why})" \
        if why else ""


def _plot_robustness(c, systems, labels, reqs, path: Path) -> bool:
    import matplotlib.pyplot as plt

    reqs = [r for r in reqs if f"req.{r['name']}" in c]
    if not reqs:
        return False
    fig, axes = plt.subplots(1, len(reqs), figsize=(4.6 * len(reqs), 3.4), squeeze=False)
    for ax, r in zip(axes.flat, reqs, strict=True):
        col = c[f"req.{r['name']}"]
        finite = col[np.isfinite(col)]
        if not finite.size:
            continue
        bins = np.linspace(float(finite.min()), float(finite.max()) + 1e-12, 41)
        for s in systems:
            v = col[(c["system"] == s) & np.isfinite(col)]
            ax.hist(v, bins=bins, alpha=0.55, label=labels.get(s, s))
        ax.axvline(0.0, color="k", lw=0.8, ls="--")
        ax.set_title(r["name"], fontsize=10)
        ax.set_xlabel("robustness (> 0: satisfied)")
    axes.flat[0].set_ylabel("runs")
    axes.flat[0].legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return True


def index_outputs(c, meta) -> tuple[dict, list[str]]:
    """The columns with a satisfaction output per requirement (``sat.NAME``: 1.0 where
    :func:`satisfied`, else 0.0), and the outputs that get Sobol' indices: each
    requirement's robustness, its satisfaction, then the metrics."""
    robust = [f"req.{r['name']}" for r in meta.get("requirements", [])
              if f"req.{r['name']}" in c]
    # a failed run has no robustness, so one diverged run takes the indices of every
    # robustness away; whether a run satisfies the requirement (0 or 1) exists for every run
    sat = {f"{SAT}{o.removeprefix('req.')}": satisfied(c, o).astype(float) for o in robust}
    return {**c, **sat}, [*robust, *sat, *(m for m in METRICS if m in c)]


def sensitivity_section(directory: Path, c, meta, systems, labels, figs: Path) -> list[str]:
    """The Sobol' indices of every output (requirements first, then the metrics) per system:
    DIR/sensitivity.parquet, a bar chart, and the two largest total indices of each; a row
    whose intervals cannot rank the factors is withheld with the reason
    (:func:`sensitivity.withheld`). SALib's warnings become one line of the report and one
    logged warning."""
    factors = meta["factors"]
    base = int(meta["samples"])
    c, outputs = index_outputs(c, meta)
    got, skipped = sensitivity.campaign_outputs(c, systems, outputs, int(meta["points"]))
    notes: dict[str, int] = {}
    rows, why = sensitivity.table(got, factors, int(meta.get("seed", 0)), notes)
    skipped.update(why)
    sensitivity.write(directory, rows)
    parts = [f"Saltelli's design: {base} base points × ({len(factors)} + 2) = "
             f"{meta['points']} parameter sets, one run of each per system. S1: first-order "
             "index (the factor alone), ST: total index (with its interactions), ± the "
             "half-width of a 95 % bootstrap interval (SALib). All of them: "
             "`sensitivity.parquet`. A row is shown only where its intervals can rank the "
             f"factors: at least {sensitivity.MIN_BASE_POINTS} base points and every "
             f"half-width at most ± {sensitivity.MAX_HALF_WIDTH:g} (the indices lie in "
             "[0, 1]); otherwise it says how many base points would do (the half-width "
             f"shrinks as 1/√N). `{SAT}NAME`: 1 where the run satisfies requirement NAME, 0 "
             "where it violates it or fails, so it has indices when failed runs take those "
             "of the robustness away (what decides whether the requirement holds, rather "
             "than by how much)."]
    table, shown = [], set()
    for o in outputs:
        for s in systems:
            top = sensitivity.largest_total(rows, s, o)
            reason = sensitivity.withheld(top, base) if top else None
            if top and reason is None:
                cells = [f"{f} ({st:.2f} ± {conf:.2f})" for f, st, conf in top]
                shown.add((s, o))
            else:
                cells = [f"– ({reason or skipped.get((s, o), 'no indices')})", ""]
            table.append([f"`{o}`", labels.get(s, s), *cells, *([""] * (2 - len(cells)))])
    parts.append(_table(["output", "system", "largest ST", "second ST"], table))
    if notes:
        line = "; ".join(f"{n} {what}" for what, n in notes.items())
        parts.append(f"Note from SALib's estimators: {line} (an index from such resamples "
                     "is less certain than its interval says).")
        logging.getLogger("quadtrack.campaigns").warning(
            "Sobol' indices: SALib reported %s (see the report's Sensitivity section)", line)
    plotted = [r for r in rows if (r["system"], r["output"]) in shown]
    if _plot_indices(plotted, outputs, systems, labels, factors, figs / "sensitivity.png"):
        parts.append("![Sobol' indices](figures/sensitivity.png)")
    for prefix, what in (("req.", "a requirement's robustness"),
                         (SAT, "a requirement's satisfaction")):
        widest = [(r[f"{k}_conf"], k, r["system"], r["output"], r["factor"]) for r in rows
                  for k in ("S1", "ST") if r["output"].startswith(prefix)
                  and math.isfinite(r[f"{k}_conf"])]
        if widest:
            w, k, s_, o, f = max(widest)
            met = "met" if w <= sensitivity.TARGET_HALF_WIDTH else "not met"
            parts.append(f"Widest 95 % half-width of {what} indices (S1 and ST) at {base} "
                         f"base points: ± {w:.3f} ({k}, {labels.get(s_, s_)}, `{o}`, {f}); "
                         f"the target ± {sensitivity.TARGET_HALF_WIDTH:g} is {met}.")
    reqs = [o for o in outputs if o.startswith(("req.", SAT)) and any(k[1] == o for k in got)]
    if base > sensitivity.CONVERGENCE_START and reqs and _plot_convergence(
            got, reqs, systems, labels, factors, int(meta.get("seed", 0)), base,
            figs / "sensitivity_convergence.png"):
        parts.append("The total indices of each requirement against the number of base "
                     "points N (prefixes of the same design), with their 95 % intervals: "
                     "where the curves have flattened and the bars are short, N is enough.\n\n"
                     "![Sobol' indices against N](figures/sensitivity_convergence.png)")
    return parts


def _legend(axes) -> None:
    """The legend on the first panel with labelled curves (the first may be empty: an output
    without indices for that system); matplotlib warns on a panel without any."""
    ax = next((a for a in axes.flat if a.get_legend_handles_labels()[0]), None)
    if ax is not None:
        ax.legend(fontsize=7)


def _plot_convergence(got, reqs, systems, labels, factors, seed, base, path: Path) -> bool:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(reqs), len(systems), squeeze=False, sharex=True,
                             figsize=(4.4 * len(systems), 2.6 * len(reqs) + 0.6))
    drawn = False
    for i, o in enumerate(reqs):
        for j, s in enumerate(systems):
            ax = axes[i, j]
            rows = sensitivity.convergence(got[(s, o)], factors, seed, base) \
                if (s, o) in got else []
            for k, f in enumerate(factors):
                sel = [r for r in rows if r["factor"] == f]
                if sel:
                    drawn = True
                    ax.errorbar([r["N"] for r in sel], [r["ST"] for r in sel],
                                yerr=[r["ST_conf"] for r in sel], color=f"C{k}", marker="o",
                                ms=3, capsize=2, label=f)
            ax.set_xscale("log", base=2)
            ax.set_ylim(-0.1, 1.1)
            if i == 0:
                ax.set_title(labels.get(s, s), fontsize=10)
            if j == 0:
                ax.set_ylabel(f"ST: {o.removeprefix('req.')}", fontsize=8)
            if i == len(reqs) - 1:
                ax.set_xlabel("base points N")
    if not drawn:
        plt.close(fig)
        return False
    _legend(axes)
    fig.tight_layout()
    save_figure(fig, path, dpi=100)
    plt.close(fig)
    return True


def _plot_indices(rows, outputs, systems, labels, factors, path: Path) -> bool:
    import matplotlib.pyplot as plt

    shown = [o for o in outputs if any(r["output"] == o for r in rows)]
    if not shown:
        return False
    fig, axes = plt.subplots(len(shown), len(systems), squeeze=False, sharey=True,
                             figsize=(0.9 * len(factors) * len(systems) + 2.5,
                                      2.3 * len(shown) + 0.6))
    x = np.arange(len(factors))
    for i, o in enumerate(shown):
        for j, s in enumerate(systems):
            ax = axes[i, j]
            got = {r["factor"]: r for r in rows if r["system"] == s and r["output"] == o}
            if got:
                for k, (key, dx) in enumerate((("S1", -0.2), ("ST", 0.2))):
                    v = [got[f][key] for f in factors]
                    e = [got[f][f"{key}_conf"] for f in factors]
                    ax.bar(x + dx, v, 0.4, yerr=e, capsize=2, color=f"C{k}", label=key)
            ax.set_ylim(-0.1, 1.1)
            ax.set_xlim(-0.6, len(factors) - 0.4)
            ax.set_xticks(x, factors if i == len(shown) - 1 else [""] * len(factors),
                          rotation=30, ha="right", fontsize=7)
            if i == 0:
                ax.set_title(labels.get(s, s), fontsize=10)
            if j == 0:
                ax.set_ylabel(o.removeprefix("req."), fontsize=8)
    _legend(axes)
    fig.tight_layout()
    save_figure(fig, path, dpi=100)
    plt.close(fig)
    return True


def samples_note(meta: dict) -> str | None:
    """The report's line on its sample count N: the design, N, and the counts the folder
    grew from (campaign.json "grown_from"); None for a folder that names no count."""
    n, method = meta.get("samples"), meta.get("method", "?")
    if n is None:
        return None
    what = (f"N = {n} base points of Saltelli's design ({meta.get('points', '?')} parameter "
            "sets)" if method == "saltelli" else f"N = {n} samples of the {method} design")
    grown = [int(k) for k in meta.get("grown_from", ())]
    steps = (f"; this folder grew {' → '.join(map(str, [*grown, n]))} (`quadtrack campaign "
             f"--samples`), the same runs as a fresh campaign of {n}" if grown else "")
    return f"Samples: {what}, seed {meta.get('seed', '?')}{steps}."


def write_campaign_report(directory) -> Path:
    """Write DIR/report.md, DIR/report.html (the same, for a browser) and the figures
    (DIR/figures/); returns the Markdown report's path."""
    import matplotlib

    matplotlib.use("Agg")
    directory = Path(directory)
    table = store.read_runs(directory)
    meta = store.read_meta(directory) or {}
    c = _columns(table)
    names, stored = table.column_names, table.num_rows
    # the arrays of c are all the report reads: the table (what of it c does not share) and
    # the pool's cached pages go back before the phases that allocate (Sobol', envelopes)
    del table
    store.pa.default_memory_pool().release_unused()
    systems = meta.get("systems") or sorted(set(c["system"]))
    labels = meta.get("labels", {})
    params = [n for n in names if n not in _FIXED and not n.startswith("req.")]
    shown = meta.get("factor_columns") or params
    goal = float(meta.get("settle_goal_s", 2.0))
    rho_d = float(meta.get("rho_d_m", 2.0))
    figs = directory / "figures"
    figs.mkdir(exist_ok=True)
    parts = [f"# Campaign {meta.get('name', directory.name)}",
             f"{len(set(c['sample'].astype(int)))} parameter sets × {len(systems)} system(s), "
             f"{stored} runs stored; stop time {meta.get('stop_time_s', '?')} s; "
             f"settling: |ρ − {rho_d:g} m| ≤ {meta.get('band_m', 0.02):g} m held to the end "
             "(and for at least 1 s).",
             *filter(None, [samples_note(meta)]),
             "## Success and settling", success_section(c, systems, labels, goal)]
    if meta.get("values"):
        parts += ["## What the runs had", scenario.values_section(
            meta["values"], meta.get("parameters", ()), labels, meta.get("scenario"))]
    reqs = meta.get("requirements") or []
    if reqs:
        parts += ["## Requirements", "Robustness > 0: the run satisfies the formula by that "
                  "margin (discrete time at the output interval, docs/campaigns.md). "
                  + ("With Saltelli's design the rows of a base point are not independent "
                     "draws: the intervals are approximate. "
                     if meta.get("method") == "saltelli" else ""),
                  requirements_section(c, systems, labels, reqs)]
        if _plot_robustness(c, systems, labels, reqs, figs / "robustness.png"):
            parts.append("![robustness](figures/robustness.png)")
    if meta.get("method") == "grid" and len(meta.get("factors", ())) == 2 and reqs:
        parts += ["## Envelope map", *envelope.section(c, meta, systems, labels, figs)[0]]
    if meta.get("method") == "saltelli":
        parts += ["## Sensitivity (Sobol' indices)",
                  *sensitivity_section(directory, c, meta, systems, labels, figs)]
    _plot_settle(c, systems, labels, goal, figs / "settle_time.png",
                 float(meta.get("band_m", 0.02)))
    parts += ["## Settle time: histogram and CDF",
              "Unsettled and failed runs count in the CDF's denominator.",
              "![settle time](figures/settle_time.png)"]
    if shown:
        ceiling = float(meta.get("stop_time_s", np.nanmax(c["settle_time_s"], initial=1.0)))
        _plot_vs_params(c, systems, labels, shown, ceiling, figs / "settle_vs_parameters.png")
        parts += ["## Settle time against each varied parameter",
                  f"Crosses at {ceiling:g} s: not settled or failed.",
                  "![settle vs parameters](figures/settle_vs_parameters.png)"]
    parts.append("## Percentile envelopes of ρ(t)")
    if _plot_envelopes(directory, c, systems, labels, rho_d, figs / "rho_envelopes.png"):
        parts.append(f"Percentiles {', '.join(map(str, PERCENTILES))} over the ok runs (at "
                     f"most {ENVELOPE_RUNS:,} a system: past that, every k-th ok run in "
                     "sample order, the title says how many).\n\n"
                     "![rho envelopes](figures/rho_envelopes.png)")
    else:
        parts.append("No ρ(t) stored (no rho.parquet and no traces).")
    parts += ["## Worst parameter sets", "set: the parameter set's number (the `sample` "
              "column of runs.parquet).", worst_section(c, systems, labels, params)]
    pair = meta.get("paired") or (systems if len(systems) == 2 else [])
    if len(pair) == 2:
        parts += [f"## Paired comparison: {labels.get(pair[0], pair[0])} vs "
                  f"{labels.get(pair[1], pair[1])}", paired_section(c, pair, labels, goal)]
    failed = [str(e).splitlines()[0] for e, st in zip(c["error"], c["status"], strict=True)
              if st != "ok"]
    if failed:
        parts += ["## Failure reasons", "Failures that differ only in their numbers (a time, a "
                  "step) count as one kind; the example is its first run's line.",
                  failure_kinds(failed)]
    return html_report.write_report(directory / "report.md", "\n\n".join(parts) + "\n")


#: A number in a failure's line (a time, a step, a value): kinds differ by their words.
_NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def failure_kinds(lines: list[str]) -> str:
    """The table of failure kinds: the first lines with their numbers left out, most
    frequent first, each with its count and its first line as the example."""
    kinds: dict[str, list] = {}
    for line in lines:
        kind = kinds.setdefault(_NUMBER.sub("#", line), [0, line])
        kind[0] += 1
    rows = [[k[:120].replace("|", "/"), str(n), ex[:160].replace("|", "/")]
            for k, (n, ex) in sorted(kinds.items(), key=lambda kv: -kv[1][0])]
    return _table(["kind (# a number)", "runs", "example"], rows)
