"""The sensed systems (issue 12): the controllers see the target through a sensor and an
estimator instead of exactly.

* ``pcstsm-sensed.ssd``, ``smc2-sensed.ssd`` (ground case) and ``…-sensed-aerial.ssd``: the
  systems ``pcstsm-sensed`` and ``smc2-sensed`` of the block registry (fmus/blocks.py): the
  target feeds the TargetSensor, the sensor the TargetEstimator, and the estimator's
  ``target_x … target_az`` feed the controller; the true target is still recorded (as
  ``TargetTrajectory.target_x``…), so the metrics use the true distance.
* ``sensor-<grade>.ssv``: the sensor grades of :data:`GRADES`, each with the estimator tuned to
  it (its measurement noise is the sensor's σ, floored at 0.1 mm for the noise-free grade).

:func:`run_sensed` runs one of them (our master over the FMUs, or the models in process);
:func:`grade_table` and :func:`report_section` give the report's table and figure.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from quadtrack.contract.signals import TARGET
from quadtrack.fmus import blocks as registry

from . import metrics
from .results import Results

#: grade -> (sensor parameters, estimator parameters). The estimator's jerk density was chosen
#: per grade as the value that minimises the ground target's RMS position error (docs/model.md §11).
GRADES: dict[str, tuple[dict[str, float], dict[str, float]]] = {
    "ideal": ({"rate_hz": 1000.0, "sigma_m": 0.0, "latency_s": 0.0, "dropout": 0.0},
              {"sigma_meas": 1e-4, "jerk_psd": 1e8}),
    "good": ({"rate_hz": 100.0, "sigma_m": 0.01, "latency_s": 0.0, "dropout": 0.0},
             {"sigma_meas": 0.01, "jerk_psd": 0.1}),
    "typical": ({"rate_hz": 30.0, "sigma_m": 0.05, "latency_s": 0.05, "dropout": 0.0},
                {"sigma_meas": 0.05, "jerk_psd": 0.1}),
    "poor": ({"rate_hz": 10.0, "sigma_m": 0.1, "latency_s": 0.1, "dropout": 0.1},
             {"sigma_meas": 0.1, "jerk_psd": 0.3}),
}

#: The controllers with a sensed system; its blocks and links are in fmus/blocks.py.
CONTROLLERS = ("pcstsm", "smc2")
SENSOR, ESTIMATOR, TRUE_SOURCE = "TargetSensor", "TargetEstimator", "TargetTrajectory"
#: The true target's columns in a sensed system's record (two blocks output target_*).
TRUE_TARGET = tuple(f"{TRUE_SOURCE}.{n}" for n in TARGET)


def sensed_system(controller: str) -> str:
    """The registered sensed system of ``controller`` (pcstsm | smc2)."""
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}; choose from "
                         f"{', '.join(CONTROLLERS)}")
    return f"{controller}-sensed"


def sensed_name(controller: str, case: str) -> str:
    return f"{sensed_system(controller)}{'' if case == 'ground' else '-aerial'}"


def grade_files() -> dict[str, str]:
    """File name -> text of the grade .ssv files (the sensed .ssd files come from the
    registry with the other systems, orchestration/systems.py)."""
    from .ssp import ssv_text
    from .systems import _flat

    return {f"sensor-{grade}.ssv": ssv_text(f"sensor-{grade}",
                                             _flat({SENSOR: sensor, ESTIMATOR: estimator}))
            for grade, (sensor, estimator) in GRADES.items()}


def system_file(controller: str, case: str = "ground") -> Path:
    """The sensed .ssd of ``controller`` (pcstsm | smc2) and ``case`` (ground | aerial)."""
    from .systems import SYSTEMS_DIR

    return SYSTEMS_DIR / f"{sensed_name(controller, case)}.ssd"


def grade_file(grade: str) -> Path:
    from .systems import SYSTEMS_DIR

    if grade not in GRADES:
        raise ValueError(f"unknown sensor grade {grade!r}; choose from {', '.join(GRADES)}")
    return SYSTEMS_DIR / f"sensor-{grade}.ssv"


def run_sensed(controller: str, grade: str, *, case: str = "ground", seed: int = 1,
               stop_time: float = 20.0, step: float = 1e-3, output_interval: float = 1e-2,
               route: str = "master", fmu_dir=None) -> Results:
    """One sensed run with the true target as ``TargetTrajectory.target_*`` and the estimate
    as ``TargetEstimator.target_*``. ``route``: ``master`` (our master over the FMUs) or
    ``inprocess`` (the models, wired as the registry's sensed system)."""
    grade_file(grade)  # ValueError for an unknown grade
    name = sensed_system(controller)
    sensor, estimator = GRADES[grade]
    if route == "master":
        from .master import System, simulate

        system = System.load(system_file(controller, case), [grade_file(grade)],
                             start_values={f"{SENSOR}.seed": seed}, fmu_dir=fmu_dir)
        res = simulate(system, stop_time, step=step, output_interval=output_interval)
    elif route == "inprocess":
        from .inprocess import run
        from .scenarios import scenario

        sc = scenario(case, "nominal", controller, stop_time)
        params = {**sc.params, SENSOR: {**sensor, "seed": seed}, ESTIMATOR: dict(estimator)}
        models = [e.model_class(**params.get(e.name, {})) for e in registry.system(name)]
        res = run(sc, step=step, output_interval=output_interval, models=models, system=name)
    else:
        raise ValueError(f"unknown route {route!r} (master | inprocess)")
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
    """Figures of one sensed run (true distance): ``settle_s`` (last exit from |ρ − ρd| ≤
    ``band``, inf if it never settles), ``rms_m`` and ``max_m`` of |ρ − ρd| after settling
    (from ``settle_s``; over the last ``window`` s if it does not settle), ``band_m`` (max
    |ρ − ρd| over the last ``window`` s: the narrowest band the run stays in at the end),
    ``att_peak_rad`` (max ‖Θ − Θd‖∞ over the whole run) and ``att_peak_settled_rad`` (after
    settling, same window)."""
    v = true_view(res)
    t = v.time
    err = metrics.distance_error(v, rho_d)
    settle = metrics.settling_time(t, err, band)
    start = settle if math.isfinite(settle) else t[-1] - window
    after = t >= start
    e_att = np.max(np.abs(metrics.attitude_error(v)), axis=1)
    rms = float(np.sqrt(np.trapezoid(err[after] ** 2, t[after]) / (t[after][-1] - t[after][0])))
    return {"settle_s": settle, "rms_m": rms, "max_m": float(np.max(np.abs(err[after]))),
            "band_m": metrics.tail_max(t, err, window),
            "att_peak_rad": float(np.max(e_att)),
            "att_peak_settled_rad": float(np.max(e_att[after]))}


def grade_table(rows: dict[tuple[str, str], dict[str, float]],
                band: float = metrics.RHO_BAND) -> str:
    """The markdown table of :func:`grade_row` figures by (controller, grade), and the verdict:
    per controller, the first grade at which the ``band`` is not reached and the band it
    holds instead."""
    lines = ["| controller | grade | settle (2 cm) | RMS \\|ρ − ρd\\| after | "
             "max \\|ρ − ρd\\| after | band held (last 5 s) | peak attitude error | "
             "peak after settling |", "|---|---|---|---|---|---|---|---|"]
    for (controller, grade), r in rows.items():
        settle = "not settled" if math.isinf(r["settle_s"]) else f"{r['settle_s']:.2f} s"
        lines.append(f"| {controller} | {grade} | {settle} | {r['rms_m'] * 100:.2f} cm | "
                     f"{r['max_m'] * 100:.2f} cm | {r['band_m'] * 100:.2f} cm | "
                     f"{r['att_peak_rad']:.3f} rad | {r['att_peak_settled_rad']:.4f} rad |")
    lines.append("")
    for controller in dict.fromkeys(c for c, _ in rows):
        lost = [(g, r) for (c, g), r in rows.items() if c == controller
                and math.isinf(r["settle_s"])]
        if lost:
            g, r = lost[0]
            lines.append(f"- {controller}: the {band * 100:g} cm band is first not reached at "
                         f"the **{g}** grade; it holds |ρ − ρd| ≤ {r['band_m'] * 100:.1f} cm "
                         "there (max over the last 5 s).")
        else:
            lines.append(f"- {controller}: the {band * 100:g} cm band is reached at every grade.")
    return "\n".join(lines) + "\n"


def write_figure(results: dict[tuple[str, str], Results], path: Path) -> Path:
    """|ρ − ρd| (true distance) against time, one panel per controller, a line per grade."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    controllers = list(dict.fromkeys(c for c, _ in results))
    fig, axes = plt.subplots(1, len(controllers), figsize=(6 * len(controllers), 4),
                             squeeze=False, sharey=True)
    for ax, controller in zip(axes[0], controllers, strict=True):
        for (c, grade), res in results.items():
            if c == controller:
                v = true_view(res)
                ax.semilogy(v.time, np.abs(metrics.distance_error(v)) + 1e-6, label=grade,
                            lw=0.8)
        ax.axhline(metrics.RHO_BAND, color="k", ls="--", lw=0.8)
        ax.set_title(controller)
        ax.set_xlabel("t (s)")
        ax.legend()
    axes[0][0].set_ylabel("|ρ − ρd| (m), true target")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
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
            except Exception as exc:  # noqa: BLE001 - a diverged run is a result too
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
    return "Target seen through a sensor (issue 12)", body
