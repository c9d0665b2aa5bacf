"""Metrics on synthetic signals with known answers, and the table/figure/report writers."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from quadtrack.orchestration.analysis import metrics
from quadtrack.orchestration.analysis.tables import (
    build_tables,
    parse_name,
    to_markdown,
    write_tables,
)
from quadtrack.orchestration.cosim import Results

RHO_D = 2.0
COLUMNS = ("time", "target_x", "target_y", "target_z", "x", "y", "z",
           "phi", "theta", "psi", "phi_d", "theta_d", "psi_d")


def make_results(t, rho=None, e=None, *, direction=(0.0, 0.0, 1.0), refs=(0.1, -0.2, 1.0)):
    """Results whose distance is ``rho(t)`` (along ``direction``) and attitude error ``e``.

    The target moves on a line; ``e`` is (samples, 3) or None (zero error).
    """
    t = np.asarray(t, dtype=float)
    n = t.size
    rho = np.full(n, RHO_D) if rho is None else np.asarray(rho, dtype=float)
    e = np.zeros((n, 3)) if e is None else np.asarray(e, dtype=float)
    u = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    target = np.stack([t, np.sin(t), np.zeros(n)], axis=1)
    pos = target + rho[:, None] * u
    theta_d = np.stack([np.full(n, r) for r in refs], axis=1)
    data = np.column_stack([t, target, pos, theta_d + e, theta_d])
    return Results(COLUMNS, data)


def second_order(t, amp, zeta, wn):
    """Error of an underdamped 2nd-order step response starting at −amp."""
    wd = wn * math.sqrt(1.0 - zeta * zeta)
    return -amp * np.exp(-zeta * wn * t) * (np.cos(wd * t)
                                            + zeta / math.sqrt(1 - zeta * zeta) * np.sin(wd * t))


# -- settling time ----------------------------------------------------------------------------


@pytest.mark.parametrize("dt", [1e-3, 0.05])
def test_exponential_distance_settling_time_and_no_overshoot(dt):
    tau, e0, band = 0.5, 0.5, 0.02
    t = np.arange(0.0, 10.0 + dt / 2, dt)
    res = make_results(t, RHO_D - e0 * np.exp(-t / tau))
    expected = tau * math.log(e0 / band)  # 1.609 s
    tol = 1e-4 if dt < 0.01 else 5e-3  # linear interpolation of a convex curve
    assert metrics.distance_convergence_time(res, RHO_D, band) == pytest.approx(expected, abs=tol)
    assert metrics.distance_overshoot(res, RHO_D) == 0.0
    np.testing.assert_allclose(metrics.distance(res), RHO_D - e0 * np.exp(-t / tau), atol=1e-12)


def test_damped_oscillation_overshoot_and_settling_time():
    amp, zeta, wn, band = 0.5, 0.3, 2.0, 0.02
    t = np.arange(0.0, 20.0, 1e-3)
    err = second_order(t, amp, zeta, wn)
    res = make_results(t, RHO_D + err)
    expected_os = amp * math.exp(-math.pi * zeta / math.sqrt(1 - zeta * zeta))
    assert metrics.distance_overshoot(res) == pytest.approx(expected_os, rel=1e-4)
    # reference: brute force on a 100x finer grid
    tf = np.arange(0.0, 20.0, 1e-5)
    last_out = tf[np.flatnonzero(np.abs(second_order(tf, amp, zeta, wn)) > band)[-1]]
    assert metrics.distance_convergence_time(res, band=band) == pytest.approx(last_out, abs=2e-4)
    s = metrics.summary(res)
    assert s["rho_overshoot_pct"] == pytest.approx(100 * expected_os / amp, rel=1e-4)
    assert s["rho_tconv_s"] == pytest.approx(last_out, abs=2e-4)


def test_overshoot_from_above():
    t = np.linspace(0.0, 20.0, 4001)
    res = make_results(t, RHO_D - second_order(t, 0.3, 0.5, 3.0))  # starts at ρd + 0.3
    expected = 0.3 * math.exp(-math.pi * 0.5 / math.sqrt(0.75))
    assert metrics.distance_overshoot(res) == pytest.approx(expected, rel=1e-3)


def test_never_settles_is_inf():
    t = np.linspace(0.0, 20.0, 2001)
    res = make_results(t, RHO_D + 0.1 * np.sin(t))
    assert metrics.distance_convergence_time(res) == math.inf
    drifting = make_results(t, RHO_D - 0.5 + 0.05 * t)  # still outside at the end
    assert metrics.distance_convergence_time(drifting) == math.inf
    assert metrics.summary(drifting)["rho_tconv_s"] == math.inf


def test_reentry_just_before_the_end_needs_min_hold():
    t = np.linspace(0.0, 10.0, 10001)
    err = np.where(t < 9.5, 0.1, 0.0)
    assert metrics.settling_time(t, err, 0.02) == math.inf
    assert metrics.settling_time(t, err, 0.02, min_hold=0.0) == pytest.approx(9.5, abs=1e-3)


def test_inside_from_start_and_t_ignore():
    t = np.linspace(0.0, 5.0, 501)
    assert metrics.settling_time(t, np.zeros_like(t), 0.01) == 0.0
    spike = np.where((t > 0.1) & (t < 0.2), 0.5, 0.0)
    assert metrics.settling_time(t, spike, 0.01) == pytest.approx(0.2, abs=0.011)
    assert metrics.settling_time(t, spike, 0.01, t_ignore=0.5) == 0.5
    assert metrics.settling_time(t, spike, 0.01, t_ignore=0.15) == pytest.approx(0.2, abs=0.011)


# -- attitude ---------------------------------------------------------------------------------


def test_attitude_error_convergence_and_overshoot():
    t = np.arange(0.0, 10.0, 1e-3)
    e_phi = 0.2 * np.exp(-t / 0.2)  # settles to 0.01 rad at 0.2 ln 20 = 0.599 s
    e_theta = -second_order(t, 0.1, 0.4, 8.0)  # starts at +0.1, overshoots below zero
    e_psi = -0.5 * np.exp(-t / 0.1)  # settles at 0.1 ln 50 = 0.391 s
    res = make_results(t, e=np.stack([e_phi, e_theta, e_psi], axis=1))
    np.testing.assert_allclose(metrics.attitude_error(res)[:, 1], e_theta, atol=1e-12)
    t_phi = 0.2 * math.log(20.0)
    assert metrics.attitude_convergence_time(res, axis="phi") == pytest.approx(t_phi, abs=1e-4)
    assert metrics.attitude_convergence_time(res, axis="psi") == pytest.approx(
        0.1 * math.log(50.0), abs=1e-4)
    tf = np.arange(0.0, 10.0, 1e-5)
    t_theta = tf[np.flatnonzero(np.abs(second_order(tf, 0.1, 0.4, 8.0)) > 0.01)[-1]]
    assert metrics.attitude_convergence_time(res, axis="theta") == pytest.approx(t_theta,
                                                                                 abs=2e-4)
    assert metrics.attitude_convergence_time(res) == pytest.approx(max(t_phi, t_theta), abs=2e-4)
    os_ = metrics.attitude_overshoot(res)
    assert os_["phi"] == 0.0 and os_["psi"] == 0.0
    assert os_["theta"] == pytest.approx(0.1 * math.exp(-math.pi * 0.4 / math.sqrt(0.84)),
                                         rel=1e-3)
    s = metrics.summary(res)
    assert s["att_overshoot_max_rad"] == os_["theta"]
    assert s["att_e0_psi_rad"] == pytest.approx(-0.5)


def test_attitude_error_wraps():
    t = np.linspace(0.0, 1.0, 11)
    res = make_results(t, e=np.zeros((11, 3)), refs=(0.0, 0.0, -math.pi + 0.01))
    res.data[:, res.names.index("psi")] = math.pi - 0.01
    assert metrics.attitude_error(res)[:, 2] == pytest.approx(np.full(11, -0.02))


# -- steady-state RMS -------------------------------------------------------------------------


def test_steady_state_rms():
    t = np.arange(0.0, 20.0 + 1e-9, 1e-3)
    res = make_results(t, RHO_D + np.where(t < 10, 1.0, 0.03 * np.sin(2 * np.pi * t)),
                       e=np.stack([0.004 * np.ones_like(t), 0.003 * np.ones_like(t),
                                   np.zeros_like(t)], axis=1))
    assert metrics.distance_rms(res, window=5.0) == pytest.approx(0.03 / math.sqrt(2), rel=1e-3)
    att = metrics.attitude_rms(res)
    assert att["phi"] == pytest.approx(0.004) and att["norm"] == pytest.approx(0.005)
    # unevenly spaced samples are weighted by time
    tu = np.array([0.0, 1.0, 1.5, 2.0])
    assert metrics.rms(tu, np.array([1.0, 1.0, 1.0, 1.0]), None) == pytest.approx(1.0)


# -- tables on synthetic runs -----------------------------------------------------------------


def test_tables_show_not_settled_and_rows(tmp_path):
    t = np.linspace(0.0, 10.0, 1001)
    good = make_results(t, RHO_D - 0.5 * np.exp(-t / 0.3))
    bad = make_results(t, RHO_D + 0.2 * np.sin(t))
    runs = {"ground-nominal-pcstsm": good, "ground-heavy-smc2": bad,
            "aerial-nominal-pcstsm": good, "unrelated": good}
    assert parse_name("ground-heavy-smc2") == ("ground", "heavy", "smc2")
    assert parse_name("unrelated") is None
    tables = build_tables(runs)
    assert [t.number for t in tables] == [1, 2, 3, 4]
    t1 = tables[0]
    assert [r["scenario"] for r in t1.rows] == ["ground-nominal-pcstsm", "ground-heavy-smc2"]
    assert t1.rows[1]["tconv_s"] == math.inf
    md = to_markdown(t1)
    assert "| +30 % m, I; d1, d2 | 2-SMC | not settled |" in md
    paths = write_tables(runs, tmp_path)
    assert {p.name for p in paths} >= {"table1.md", "table1.csv", "table4.csv", "tables.md"}
    with (tmp_path / "table1.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert rows[1]["scenario"] == "ground-heavy-smc2" and rows[1]["tconv_s"] == "inf"
    assert float(rows[0]["tconv_s"]) == pytest.approx(0.3 * math.log(25.0), abs=1e-3)


# -- the real ground scenarios, end to end ----------------------------------------------------


@pytest.fixture(scope="module")
def ground_runs():
    from quadtrack.orchestration.catalog import run_scenario, scenario

    runs = (scenario("ground", "nominal", c, stop_time=6.0) for c in ("pcstsm", "smc2"))
    return {sc.name: run_scenario(sc, "inprocess") for sc in runs}


def test_ground_nominal_end_to_end(ground_runs, tmp_path):
    from quadtrack.orchestration.analysis.plots import write_figures
    from quadtrack.orchestration.analysis.report import write_report

    pc, smc = ground_runs["ground-nominal-pcstsm"], ground_runs["ground-nominal-smc2"]
    t_pc = metrics.distance_convergence_time(pc, 2.0, 0.02)
    t_smc = metrics.distance_convergence_time(smc, 2.0, 0.05)
    assert t_pc < 2.0
    assert t_pc < t_smc < math.inf
    # a coarser output interval (as a co-simulation master may record) gives the same answer
    coarse = Results(pc.names, pc.data[::50])
    assert metrics.distance_convergence_time(coarse, 2.0, 0.02) == pytest.approx(t_pc, abs=0.01)

    table_paths = write_tables(ground_runs, tmp_path / "tables")
    assert table_paths and all(p.stat().st_size > 0 for p in table_paths)
    t1 = (tmp_path / "tables" / "table1.md").read_text(encoding="utf-8")
    assert "| nominal | PC&STSM |" in t1 and "| nominal | 2-SMC |" in t1
    t2 = (tmp_path / "tables" / "table2.md").read_text(encoding="utf-8")
    assert "| nominal | PC&STSM |" in t2 and "| nominal | 2-SMC |" in t2

    figs = write_figures(ground_runs, tmp_path / "figures")
    assert [p.name for p in figs] == ["fig5a_ground_paths.png", "fig5b_ground_position.png",
                                      "fig5c_ground_attitude.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000
               for p in figs)

    report = write_report(ground_runs, tmp_path / "out", extra_sections=[("Extra", "hello")],
                          figures=figs)
    text = report.read_text(encoding="utf-8")
    assert report.name == "report.md" and report.stat().st_size > 0
    assert "### Table 1." in text and "| nominal | PC&STSM |" in text
    assert "1.8 s" in text and "3.8 s" in text
    assert f"{t_pc:.2f} s" in text
    assert "fig5a_ground_paths.png" in text
    assert text.rstrip().endswith("hello") and "## Extra" in text
    assert (tmp_path / "out" / "tables" / "table3.md").exists()
