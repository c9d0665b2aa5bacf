"""The recheck's choice of runs and its bit-for-bit comparison (orchestration/campaigns/
recheck.py), without any run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadtrack.orchestration.campaigns import store
from quadtrack.orchestration.campaigns.recheck import (
    RECHECK_RUNS,
    chosen,
    first_difference,
    history_entry,
    rho_difference,
    same,
    spread,
)


def test_spread_takes_evenly_spaced_samples_with_both_ends_and_all_of_a_few():
    assert spread(range(10), 4) == [0, 3, 6, 9]
    assert spread([5, 1, 3, 3], 32) == [1, 3, 5]  # fewer than k: all, sorted, once
    picked = spread(range(16384 * 7), RECHECK_RUNS)  # the robustness-n16384 folder's sets
    assert len(set(picked)) == RECHECK_RUNS == 32 and picked[0] == 0 and picked[-1] == 114687
    gaps = np.diff(picked)
    assert gaps.min() >= 3698 and gaps.max() <= 3700  # (114688 - 1) / 31 = 3699.6
    assert spread(range(10), 1) == [0]
    with pytest.raises(ValueError, match="at least 1"):
        spread(range(3), 0)


def test_same_compares_floats_by_their_bits():
    assert same(math.nan, float("nan")) and same(None, None) and same("ok", "ok")
    assert not same(0.0, -0.0)  # equal as numbers, another result bit for bit
    assert not same(1.0, math.nextafter(1.0, 2.0))
    assert same(3, 3.0) and not same(None, math.nan) and not same("1.0", 1.0)


def test_first_difference_skips_the_wall_time_and_names_the_column():
    old = {"sample": 2, "system": "pcstsm", "status": "ok", "error": None,
           "settle_s": 1.25, "req.keeps_distance": 0.5, "wall_s": 0.1}
    new = dict(old, wall_s=0.7)
    assert first_difference(old, new, old) is None
    new["req.keeps_distance"] = math.nextafter(0.5, 1.0)
    assert first_difference(old, new, old) == ("req.keeps_distance", 0.5, new[
        "req.keeps_distance"])
    assert first_difference(old, dict(old, status="failed"), old)[0] == "status"


def test_rho_difference_says_where_rho_first_differs():
    rho = np.linspace(2.0, 1.5, 11)
    row = {"_rho_dt": 0.1, "_rho": list(rho)}
    assert rho_difference((0.1, rho.copy()), row) is None
    assert rho_difference(None, {}) is None
    moved = rho.copy()
    moved[4] = math.nextafter(moved[4], 0.0)
    assert rho_difference((0.1, moved), row).startswith("ρ(t) at t = 0.4 s (point 4) was ")
    assert "step was 0.05 s, now 0.1 s" in rho_difference((0.05, rho), row)
    assert "had 10 points, now 11" in rho_difference((0.1, rho[:10]), row)
    assert "was not stored" in rho_difference(None, row)
    assert "has none" in rho_difference((0.1, rho), {})


def test_history_entry_records_each_changed_file_and_the_runs():
    old = {"a.fmu": "d1", "b.ssv": "d2", "gone.ssv": "d3"}
    now = {"a.fmu": "d9", "b.ssv": "d2", "new.fmu": "d4"}
    assert store.changed_files(old, now) == ["a.fmu", "gone.ssv", "new.fmu"]
    entry = history_entry(old, now, {"pcstsm": 32, "smc2": 7}, when=0.0)
    assert entry == {"when": "1970-01-01T00:00:00Z",
                     "files": {"a.fmu": {"was": "d1", "now": "d9"},
                               "gone.ssv": {"was": "d3", "now": None},
                               "new.fmu": {"was": None, "now": "d4"}},
                     "runs": {"pcstsm": 32, "smc2": 7}, "total_runs": 39}


def test_a_folder_without_runs_has_nothing_to_recheck(tmp_path):
    assert chosen(tmp_path) == {}
