"""The sensed runs of the report: the controllers see the target through a sensor and an
estimator instead of exactly (the systems and grades: :mod:`quadtrack.orchestration.catalog`).

:func:`run_sensed` runs one of them (our master over the FMUs, or the models in process);
:func:`grade_row`, :func:`grade_table` and :func:`report_section` give the report's table and
figure, from the true distance.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from quadtrack.contract.errors import QuadtrackError
from quadtrack.contract.signals import TARGET
from quadtrack.paths import BUILD_DIR

from ..catalog import (
    CONTROLLERS,
    ESTIMATOR,
    GRADES,
    SENSOR,
    TRUE_TARGET,
    grade_file,
    run_scenario,
    scenario,
    sensed_file,
    sensed_system,
)
from ..cosim import Results, System, check_route, run, save_figure
from . import metrics


def run_sensed(controller: str, grade: str, *, case: str = "ground", seed: int = 1,
               stop_time: float = 20.0, step: float = 1e-3, output_interval: float = 1e-2,
               route: str = "master", fmu_dir=None) -> Results:
    """One sensed run with the true target as ``TargetTrajectory.target_*`` and the estimate
    as ``TargetEstimator.target_*``. ``route``: ``master`` (our master over the FMUs, from
    ``fmu_dir``, default BUILD_DIR) or ``inprocess`` (the models, wired as the registry's
    sensed system)."""
    grade_file(grade)  # UsageError for an unknown grade
    check_route(route)
    name = sensed_system(controller)
    sensor, estimator = GRADES[grade]
    if route == "master":
        system = System.load(sensed_file(controller, case), [grade_file(grade)],
                             start_values={f"{SENSOR}.seed": seed}, fmu_dir=fmu_dir or BUILD_DIR)
        res = run(system, stop_time, step, output_interval)
    else:
        from quadtrack.fmus import blocks as registry

        sc = scenario(case, "nominal", controller, stop_time)
        params = {**sc.params, SENSOR: {**sensor, "seed": seed}, ESTIMATOR: dict(estimator)}
        models = [e.model_class(**params.get(e.name, {})) for e in registry.system(name)]
        res = run_scenario(sc, "inprocess", step, output_interval, models=models, system=name)
    res.meta.update({"grade": grade, "seed": seed, "controller": controller, "case": case})
    return res


def true_view(res: Results) -> Results:
    """``res`` with the true target under the contract names, for orchestration.metrics."""
    rename = dict(zip(TRUE_TARGET, TARGET, strict=True))
    names = [rename.get(n, n) for n in res.names if n not in TARGET]
    keep = [i for i, n in enumerate(res.names) if n not in TARGET]
    return Results(names, res.data[:, keep], meta=res.meta)


# -- the report ---------------------------------------------------------------------------------
def grade_row(res: Results, band: float = metrics.RHO_BAND, window: float = metrics.WINDOW,
              rho_d: float = metrics.RHO_D) -> dict[str, float]:
    """The run figures (:func:`~.metrics.figures`) of one sensed run, of the true distance."""
    return metrics.figures(true_view(res), rho_d, band, window)


def grade_table(rows: dict[tuple[str, str], dict[str, float]],
                band: float = metrics.RHO_BAND) -> str:
    """The markdown table of :func:`grade_row` figures by (controller, grade), and the verdict:
    per controller, the first grade at which the ``band`` is not reached and the band it
    holds instead."""
    lines = ["| controller | grade | settle (2 cm) | RMS \\|ρ − ρd\\| after | "
             "max \\|ρ − ρd\\| after | band held (last 5 s) | peak attitude error | "
             "peak after settling |", "|---|---|---|---|---|---|---|---|"]
    def cm(x):
        return "—" if math.isnan(x) else f"{x * 100:.2f} cm"

    for (controller, grade), r in rows.items():
        settled = not math.isnan(r["settle_time_s"])
        settle = f"{r['settle_time_s']:.2f} s" if settled else "not settled"
        after = f"{r['max_attitude_error_settled_rad']:.4f} rad" if settled else "—"
        lines.append(f"| {controller} | {grade} | {settle} | {cm(r['rms_error_m'])} | "
                     f"{cm(r['max_error_m'])} | {cm(r['final_band_m'])} | "
                     f"{r['max_attitude_error_rad']:.3f} rad | {after} |")
    lines.append("")
    for controller in dict.fromkeys(c for c, _ in rows):
        lost = [(g, r) for (c, g), r in rows.items() if c == controller
                and math.isnan(r["settle_time_s"])]
        if lost:
            g, r = lost[0]
            lines.append(f"- {controller}: the {band * 100:g} cm band is first not reached at "
                         f"the **{g}** grade; it holds |ρ − ρd| ≤ "
                         f"{r['final_band_m'] * 100:.1f} cm there (max over the last 5 s).")
        else:
            lines.append(f"- {controller}: the {band * 100:g} cm band is reached at every grade.")
    return "\n".join(lines) + "\n"


def write_figure(results: dict[tuple[str, str], Results], path: Path) -> Path:
    """|ρ − ρd| (true distance) against time, one panel per controller, a line per grade."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from .tables import CONTROLLER_LABEL

    controllers = list(dict.fromkeys(c for c, _ in results))
    fig = Figure(figsize=(6 * len(controllers), 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(controllers), squeeze=False, sharey=True)[0]
    for ax, controller in zip(axes, controllers, strict=True):
        for (c, grade), res in results.items():
            if c == controller:
                v = true_view(res)
                ax.semilogy(v.time, np.abs(metrics.distance_error(v)) + 1e-6, lw=0.8,
                            label=f"{grade} sensor")
        ax.axhline(metrics.RHO_BAND, color="k", ls="--", lw=0.8,
                   label=f"{metrics.RHO_BAND * 100:g} cm band")
        ax.set_title(CONTROLLER_LABEL.get(controller, controller))
        ax.set_xlabel("time (s)")
        ax.grid(True, which="major", alpha=0.3)
        ax.legend(loc="lower left", fontsize="small")
    axes[0].set_ylabel("|ρ − ρd| to the true target (m)")
    fig.suptitle("Ground target seen through a sensor and an estimator, by sensor grade")
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=120)
    return path


def report_section(outdir: Path, *, route: str = "master", stop_time: float = 20.0,
                   step: float = 1e-3, fmu_dir=None) -> tuple[str, str]:
    """(title, markdown) of the sensed-runs section: every grade with both controllers on the
    ground case (seed 1), its table and its figure (written under ``outdir``)."""
    results, failed = {}, []
    for c in CONTROLLERS:
        for g in GRADES:
            try:
                results[(c, g)] = run_sensed(c, g, stop_time=stop_time, step=step, route=route,
                                             fmu_dir=fmu_dir)
            except QuadtrackError as exc:  # a diverged run is a result too
                failed.append(f"- {c}, {g}: the run stopped ({str(exc).splitlines()[0]})")
    rows = {k: grade_row(r) for k, r in results.items()}
    fig = write_figure(results, Path(outdir) / "figures" / "sensed_grades.png")
    grades = "; ".join(f"{g}: {s['rate_hz']:g} Hz, σ = {s['sigma_m'] * 100:g} cm, "
                       f"{s['latency_s'] * 1000:g} ms, {s['dropout']:.0%} dropout"
                       for g, (s, _) in GRADES.items())
    body = (f"Ground case, {stop_time:g} s, the target seen through the TargetSensor and "
            f"the TargetEstimator (seed 1). Grades: {grades}. Distances are to the true "
            "target.\n\n" + grade_table(rows) +
            ("\n" + "\n".join(failed) + "\n" if failed else "") +
            f"\n![sensed grades]({fig.relative_to(Path(outdir)).as_posix()})\n")
    return "Target seen through a sensor", body
