"""A requirement's satisfaction (1 where the run is ok and its robustness > 0, else 0) has
Sobol' indices even where failed runs take the robustness's away (aerial.toml: PC&STSM
diverges in 8 % of the runs, and had no indices at all): the failed runs count as
violations, and the report's widest half-width covers S1 and ST of both kinds."""

from __future__ import annotations

import numpy as np
import pytest

from quadtrack.orchestration.campaigns import report, sensitivity

FACTORS = ["x1", "x2", "x3"]
N = 256


def test_satisfied_needs_an_ok_run_and_a_positive_robustness():
    c = {"req.r": np.array([0.5, 0.0, -1.0, np.nan, 2.0]),
         "status": np.array(["ok", "ok", "ok", "failed", "failed"], dtype=object)}
    np.testing.assert_array_equal(report.satisfied(c, "req.r"),
                                  [True, False, False, False, False])


@pytest.fixture(scope="module")
def campaign():
    u = sensitivity.saltelli_design(len(FACTORS), N, seed=3)
    rob = u[:, 0] - 0.3  # violated where x1 < 0.3
    failed = u[:, 1] > 0.9  # and the run fails where x2 > 0.9: robustness NaN
    rob[failed] = np.nan
    c = {"system": np.array(["a"] * len(rob), dtype=object),
         "sample": np.arange(len(rob), dtype=float),
         "status": np.where(failed, "failed", "ok").astype(object), "req.r": rob}
    meta = {"factors": FACTORS, "samples": N, "points": len(rob), "seed": 7,
            "requirements": [{"name": "r"}]}
    return c, meta, int(failed.sum())


def test_failed_runs_leave_the_satisfaction_indices(campaign):
    c, meta, failed = campaign
    cols, outputs = report.index_outputs(c, meta)
    assert outputs[:2] == ["req.r", "sat.r"]
    got, _ = sensitivity.campaign_outputs(cols, ["a"], outputs[:2], meta["points"])
    rows, skipped = sensitivity.table(got, FACTORS, 7)
    assert skipped == {("a", "req.r"): f"no value in {failed} of {meta['points']} runs"}
    st = {r["factor"]: r["ST"] for r in rows if r["output"] == "sat.r"}
    # the indicator depends on x1 and x2 only; x1's share is the larger (P = 0.3 vs 0.1)
    assert st["x1"] > st["x2"] > 0.1 and abs(st["x3"]) < 0.02


@pytest.mark.slow  # the figures (about 25 s on a loaded machine)
def test_the_report_shows_them_and_their_widest_half_width(campaign, tmp_path):
    c, meta, _ = campaign
    (tmp_path / "figures").mkdir()
    text = "\n\n".join(report.sensitivity_section(tmp_path, c, meta, ["a"], {},
                                                  tmp_path / "figures"))
    assert "| `sat.r` | a | x1 (" in text
    assert f"satisfaction indices (S1 and ST) at {N} base points" in text
