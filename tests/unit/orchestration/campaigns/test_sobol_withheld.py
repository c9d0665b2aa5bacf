"""The Sobol' table says when its intervals mean nothing (issue 33): the rule (at least 8 base
points, every shown half-width at most 0.2), the base points it would take (1/sqrt(N)), and
SALib's warnings counted into one line instead of reaching the user with site-packages paths."""

from __future__ import annotations

import logging
import math
import warnings

import numpy as np

from quadtrack.orchestration.campaigns import report, sensitivity

FACTORS = ["x1", "x2", "x3"]


def ishigami(u: np.ndarray) -> np.ndarray:
    x = -math.pi + 2 * math.pi * u
    return np.sin(x[:, 0]) + 7.0 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])


def test_base_points_needed_follows_one_over_sqrt_n():
    # half-width 0.4 with 64 base points: (0.4 / 0.2)^2 = 4 times as many, 256
    assert sensitivity.base_points_needed(64, 0.4) == 256
    # not a power of 2: rounded up (64 * (0.3 / 0.2)^2 = 144 -> 256)
    assert sensitivity.base_points_needed(64, 0.3) == 256
    # already narrow enough: the floor of the rule
    assert sensitivity.base_points_needed(4, 0.05) == sensitivity.MIN_BASE_POINTS
    assert sensitivity.base_points_needed(8, math.inf) == 32


def test_the_rule_withholds_small_designs_and_wide_intervals():
    narrow = [("x1", 0.55, 0.05), ("x2", 0.44, 0.04)]
    assert sensitivity.withheld(narrow, 64) is None
    assert sensitivity.withheld(narrow, 4) == ("withheld: 4 base points are too few for a "
                                               "bootstrap interval, about 8 needed")
    # the "79.46 ± 26696.10" of issue 33: not shown, and no absurd size suggested either
    assert sensitivity.withheld([("m", 79.46, 26696.10)], 4) == (
        "withheld: 4 base points are too few for a bootstrap interval, more than 4096 needed")
    assert sensitivity.withheld([("m", 0.6, 0.4), ("x", 0.1, 0.01)], 16) == (
        "withheld: interval ± 0.4, wider than ± 0.2; about 64 base points needed")


def _columns(y_by_system: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    systems = [s for s, y in y_by_system.items() for _ in y]
    samples = [i for y in y_by_system.values() for i in range(len(y))]
    return {"system": np.array(systems, dtype=object),
            "sample": np.array(samples, dtype=float),
            "overshoot_m": np.concatenate(list(y_by_system.values()))}


def _section(tmp_path, n: int, y_by_system, caplog):
    meta = {"factors": FACTORS, "samples": n, "points": n * 5, "seed": 7, "requirements": []}
    figs = tmp_path / "figures"
    figs.mkdir(exist_ok=True)
    c = _columns(y_by_system)
    with caplog.at_level(logging.WARNING, logger="quadtrack.campaigns"):
        parts = report.sensitivity_section(tmp_path, c, meta, list(y_by_system), {}, figs)
    return "\n\n".join(parts), figs / "sensitivity.png"


def test_a_large_design_is_shown_a_small_one_withheld(tmp_path, caplog):
    big = ishigami(sensitivity.saltelli_design(3, 1024, seed=7))
    text, figure = _section(tmp_path, 1024, {"f": big}, caplog)
    # the total indices of Ishigami's function: x1 0.558, x2 0.442 (analytic)
    row = next(line for line in text.splitlines() if line.startswith("| `overshoot_m` | f |"))
    st1 = float(row.split("x1 (")[1].split(" ±")[0])
    st2 = float(row.split("x2 (")[1].split(" ±")[0])
    assert abs(st1 - 0.558) < 0.04 and abs(st2 - 0.442) < 0.04, row
    assert "1024 base points × (3 + 2) = 5120 parameter sets" in text
    assert figure.stat().st_size > 5000

    small = ishigami(sensitivity.saltelli_design(3, 4, seed=7))
    (tmp_path / "small").mkdir()
    text, _ = _section(tmp_path / "small", 4, {"f": small}, caplog)
    assert ("| `overshoot_m` | f | – (withheld: 4 base points are too few for a bootstrap "
            "interval, ") in text
    assert "samples" not in text  # parameter sets and base points, the words of the docs
    # the indices are still stored, every one of them
    import pyarrow.parquet as pq

    assert pq.read_table(tmp_path / "small" / "sensitivity.parquet").num_rows == 3


def test_salib_warnings_become_one_line(tmp_path, caplog):
    # an output that is constant but for one run: most bootstrap resamples are constant,
    # which SALib warns about once per resample, with its own file's path
    y = np.zeros(64 * 5)
    y[3] = 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any warning escaping the section fails the test
        text, _ = _section(tmp_path, 64, {"f": y}, caplog)
    notes = [line for line in text.splitlines() if line.startswith("Note from SALib")]
    assert len(notes) == 1 and "bootstrap resamples with constant values" in notes[0]
    count = int(notes[0].split(": ")[1].split(" ")[0])
    assert count >= 1
    logged = [r.getMessage() for r in caplog.records if r.name == "quadtrack.campaigns"]
    assert logged == [f"Sobol' indices: SALib reported {count} bootstrap resamples with "
                      "constant values (see the report's Sensitivity section)"]
    assert "site-packages" not in text and "site-packages" not in logged[0]
