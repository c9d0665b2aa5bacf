"""The paper's Tables 1–4, regenerated from our results (the originals were lost).

The paper's text says Tables 1 and 2 compare the convergence time and overshoot of the position
and of the attitude for the ground target, and Tables 3 and 4 do the same for the aerial target,
PC&STSM against 2-SMC. We rebuild them with the metrics of
:mod:`quadtrack.orchestration.analysis.metrics`, one row per (variation, controller) that was
run, including the ±30 % runs.

Input: a mapping scenario name -> :class:`~quadtrack.orchestration.cosim.Results`, with names as
:attr:`quadtrack.orchestration.catalog.scenarios.Scenario.name` gives them
(``ground-nominal-pcstsm`` …).
Names that do not parse are ignored; missing scenarios are simply left out of the tables.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from quadtrack.orchestration.analysis import metrics
from quadtrack.orchestration.catalog.scenarios import CASES, CONTROLLERS, VARIATIONS
from quadtrack.orchestration.cosim import Results, write_atomic, write_text

#: the orders of the tables: the catalog's (each name is defined once, there)
VARIATION_ORDER = tuple(VARIATIONS)
CONTROLLER_ORDER = CONTROLLERS

CASE_LABEL = {"ground": "ground target", "aerial": "aerial target"}
VARIATION_LABEL = {
    "nominal": "nominal",
    "disturbed": "d1, d2",
    "heavy": "+30 % m, I; d1, d2",
    "light": "−30 % m, I; d1, d2",
}
CONTROLLER_LABEL = {"pcstsm": "PC&STSM", "smc2": "2-SMC"}

NOT_SETTLED = "not settled"


def parse_name(name: str) -> tuple[str, str, str] | None:
    """``"ground-nominal-pcstsm"`` -> ``("ground", "nominal", "pcstsm")``; None if not a name."""
    parts = name.split("-")
    if len(parts) != 3 or parts[0] not in CASES or parts[2] not in CONTROLLER_ORDER:
        return None
    return parts[0], parts[1], parts[2]


def select(results_by_name: Mapping[str, Results], case: str) -> list[tuple[str, str, Results]]:
    """(variation, controller, results) of ``case``, in table order (known variations first)."""
    found = {}
    for name, res in results_by_name.items():
        p = parse_name(name)
        if p is not None and p[0] == case and res is not None and len(res) > 0:
            found[(p[1], p[2])] = res
    order = {v: i for i, v in enumerate(VARIATION_ORDER)}
    keys = sorted(found, key=lambda k: (order.get(k[0], len(order)), k[0],
                                         CONTROLLER_ORDER.index(k[1])))
    return [(v, c, found[(v, c)]) for v, c in keys]


@dataclass
class Column:
    """One table column: the row key, its header (with unit) and a number format."""

    key: str
    header: str
    fmt: str = "{:.3f}"


@dataclass
class Table:
    """A regenerated table: number, title, columns, rows (dicts) and explanatory notes."""

    number: int
    title: str
    columns: list[Column]
    rows: list[dict] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def stem(self) -> str:
        return f"table{self.number}"


_ID_COLUMNS = [Column("variation", "variation", "{}"), Column("controller", "controller", "{}")]


def _id(variation, controller, name):
    return {"scenario": name, "variation": VARIATION_LABEL.get(variation, variation),
            "controller": CONTROLLER_LABEL.get(controller, controller)}


def position_rows(results_by_name: Mapping[str, Results], case: str, *,
                  rho_d: float = metrics.RHO_D,
                  band: float = metrics.RHO_BAND, band_wide: float = metrics.RHO_BAND_WIDE,
                  window: float = 5.0) -> list[dict]:
    """Rows of the position table of ``case``: distance convergence, overshoot, steady RMS.

    Keys: ``scenario variation controller`` and ``tconv_s`` (band ``band`` m), ``tconv_wide_s``
    (band ``band_wide`` m), ``overshoot_m``, ``overshoot_pct``, ``rms_m``, ``ss_max_m`` (last
    ``window`` s), ``t_end_s``. Convergence times are ``inf`` when not settled.
    """
    rows = []
    for v, c, res in select(results_by_name, case):
        s = metrics.summary(res, rho_d, rho_band=band, rho_band_wide=band_wide, window=window)
        row = _id(v, c, f"{case}-{v}-{c}")
        row.update(tconv_s=s["rho_tconv_s"], tconv_wide_s=s["rho_tconv_wide_s"],
                   overshoot_m=s["rho_overshoot_m"], overshoot_pct=s["rho_overshoot_pct"],
                   rms_m=s["rho_rms_m"], ss_max_m=s["rho_ss_max_m"], t_end_s=s["t_end_s"])
        rows.append(row)
    return rows


def attitude_rows(results_by_name: Mapping[str, Results], case: str, *,
                  band: float = metrics.ATT_BAND, band_wide: float = metrics.ATT_BAND_WIDE,
                  t_ignore: float = 0.0,
                  window: float = 5.0) -> list[dict]:
    """Rows of the attitude table of ``case``: convergence time, per-axis overshoot, RMS.

    Keys: ``scenario variation controller`` and ``tconv_s`` (‖e‖∞ ≤ ``band`` rad),
    ``tconv_wide_s`` (‖e‖∞ ≤ ``band_wide`` rad), ``os_phi_rad os_theta_rad os_psi_rad``,
    ``rms_rad`` (of ‖e‖₂) and ``ss_max_rad`` (max ‖e‖∞) over the last ``window`` s, ``t_end_s``.
    """
    rows = []
    for v, c, res in select(results_by_name, case):
        s = metrics.summary(res, att_band=band, att_band_wide=band_wide,
                            att_t_ignore=t_ignore, window=window)
        row = _id(v, c, f"{case}-{v}-{c}")
        row.update(tconv_s=s["att_tconv_s"], tconv_wide_s=s["att_tconv_wide_s"],
                   os_phi_rad=s["att_overshoot_phi_rad"],
                   os_theta_rad=s["att_overshoot_theta_rad"],
                   os_psi_rad=s["att_overshoot_psi_rad"], rms_rad=s["att_rms_norm_rad"],
                   ss_max_rad=s["att_ss_max_rad"], t_end_s=s["t_end_s"])
        rows.append(row)
    return rows


def _end_notes(rows) -> list[str]:
    if not rows:
        return ["No runs of this case were given."]
    t_max = max(r["t_end_s"] for r in rows)
    notes = [f"Record length {t_max:g} s."]
    for r in rows:
        if r["t_end_s"] < t_max - 1e-9:
            notes.append(f"`{r['scenario']}` ended early, at t = {r['t_end_s']:g} s "
                         "(the simulation stopped); its metrics cover only that span.")
    return notes


def build_tables(results_by_name: Mapping[str, Results], *, rho_d: float = metrics.RHO_D,
                 rho_band: float = metrics.RHO_BAND, rho_band_wide: float = metrics.RHO_BAND_WIDE,
                 att_band: float = metrics.ATT_BAND, att_band_wide: float = metrics.ATT_BAND_WIDE,
                 att_t_ignore: float = 0.0,
                 window: float = 5.0) -> list[Table]:
    """Tables 1–4: (ground position, ground attitude, aerial position, aerial attitude)."""
    pos_cols = [
        *_ID_COLUMNS,
        Column("tconv_s", f"t_conv, |ρ−ρd| ≤ {rho_band * 100:g} cm (s)", "{:.2f}"),
        Column("tconv_wide_s", f"t_conv, ≤ {rho_band_wide * 100:g} cm (s)", "{:.2f}"),
        Column("overshoot_m", "overshoot (m)", "{:.3f}"),
        Column("overshoot_pct", "overshoot (% of |ρ0−ρd|)", "{:.1f}"),
        Column("rms_m", f"RMS ρ−ρd, last {window:g} s (m)", "{:.4f}"),
        Column("ss_max_m", f"max |ρ−ρd|, last {window:g} s (m)", "{:.4f}"),
    ]
    att_cols = [
        *_ID_COLUMNS,
        Column("tconv_s", f"t_conv, ‖e‖∞ ≤ {att_band:g} rad (s)", "{:.2f}"),
        Column("tconv_wide_s", f"t_conv, ≤ {att_band_wide:g} rad (s)", "{:.2f}"),
        Column("os_phi_rad", "overshoot φ (rad)", "{:.3f}"),
        Column("os_theta_rad", "overshoot θ (rad)", "{:.3f}"),
        Column("os_psi_rad", "overshoot ψ (rad)", "{:.3f}"),
        Column("rms_rad", f"RMS ‖e‖, last {window:g} s (rad)", "{:.4f}"),
        Column("ss_max_rad", f"max ‖e‖∞, last {window:g} s (rad)", "{:.4f}"),
    ]
    settle = (f"{NOT_SETTLED}: outside the band at the end of the record, or back inside it for "
              f"less than {metrics.MIN_HOLD:g} s (see docs/metrics.md).")
    pos_note = (f"ρ = ‖P − P_d‖, ρd = {rho_d:g} m. t_conv: time of the last exit from the band. "
                "Overshoot: the largest excursion of ρ past ρd on the far side from ρ(0). "
                + settle)
    att_note = ("e = Θ − Θd per axis; Θd are the recorded references (PC&STSM: raw output of the "
                "position controller; 2-SMC: its implied references). t_conv: last exit of "
                "‖e‖∞ from the band"
                + (f", ignoring the first {att_t_ignore:g} s" if att_t_ignore else "")
                + ". Overshoot: per axis, the largest error of the sign opposite to the initial "
                "error. " + settle)
    tables = []
    for i, case in enumerate(CASES):
        prow = position_rows(results_by_name, case, rho_d=rho_d, band=rho_band,
                             band_wide=rho_band_wide, window=window)
        arow = attitude_rows(results_by_name, case, band=att_band, band_wide=att_band_wide,
                             t_ignore=att_t_ignore, window=window)
        label = CASE_LABEL[case]
        tables.append(Table(2 * i + 1, f"Position (distance) convergence and overshoot, {label}",
                            pos_cols, prow, [pos_note, *_end_notes(prow)]))
        tables.append(Table(2 * i + 2, f"Attitude convergence and overshoot, {label}",
                            att_cols, arow, [att_note, *_end_notes(arow)]))
    return tables


def format_value(value, fmt: str) -> str:
    """A cell for Markdown: ``inf`` -> "not settled", NaN/None -> "–"."""
    if isinstance(value, float):
        if math.isinf(value):
            return NOT_SETTLED
        if math.isnan(value):
            return "–"
    if value is None:
        return "–"
    return fmt.format(value)


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def to_markdown(table: Table, *, heading_level: int = 3) -> str:
    """The table as Markdown: heading, pipe table, notes."""
    lines = [f"{'#' * heading_level} Table {table.number}. {table.title}", ""]
    if table.rows:
        lines.append("| " + " | ".join(_cell(c.header) for c in table.columns) + " |")
        lines.append("|" + "|".join("---" if i < 2 else "---:"
                                    for i, _ in enumerate(table.columns)) + "|")
        for r in table.rows:
            lines.append("| " + " | ".join(_cell(format_value(r.get(c.key), c.fmt))
                                           for c in table.columns) + " |")
        lines.append("")
    lines.append("\n\n".join(f"*{n}*" for n in table.notes))
    return "\n".join(lines) + "\n"


def write_csv(table: Table, path) -> Path:
    """The table as CSV: header = the row keys (units in their suffixes: ``_s``, ``_m``,
    ``_rad``, ``_pct``), a ``scenario`` column first; unsettled times are written ``inf``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    keys = ["scenario"] + [c.key for c in table.columns]

    def rows(f):
        w = csv.writer(f)
        w.writerow(keys)
        for r in table.rows:
            w.writerow([r[k] if isinstance(r[k], str) else f"{float(r[k]):.6g}" for k in keys])
    return write_atomic(path, rows)


def write_tables(results_by_name: Mapping[str, Results], outdir, **kwargs) -> list[Path]:
    """Write ``table1.md/.csv`` … ``table4.md/.csv`` and ``tables.md`` (all four) in ``outdir``.

    ``kwargs`` go to :func:`build_tables` (bands, ρd, window). Returns the paths written.
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = []
    md_all = []
    for t in build_tables(results_by_name, **kwargs):
        md = to_markdown(t)
        md_all.append(md)
        p = write_text(outdir / f"{t.stem}.md", md)
        paths.append(p)
        paths.append(write_csv(t, outdir / f"{t.stem}.csv"))
    paths.append(write_text(outdir / "tables.md", "\n".join(md_all)))
    return paths


__all__ = ["Column", "Table", "attitude_rows", "build_tables", "parse_name", "position_rows",
           "select", "to_markdown", "write_csv", "write_tables"]
