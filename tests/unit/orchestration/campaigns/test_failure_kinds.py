"""The report's failure reasons count kinds, not lines: aerial.toml's 2379 divergences of
PC&STSM differ only in their time and made a table of 220 rows, one per millisecond."""

from __future__ import annotations

from quadtrack.orchestration.campaigns.report import failure_kinds


def test_lines_that_differ_only_in_numbers_are_one_kind_with_its_first_line():
    lines = [f"MasterError: s: stopped at t={t} s: QuadrotorPlant answered Discard to "
             f"fmi2DoStep({t}, 0.001) at t={t}" for t in ("0.389", "0.4", "1.078")]
    lines += ["RunError: value -3.5e-05 of b2 | out", "RunError: value 7 of b2 | out"]
    rows = [r.strip("| ").split(" | ") for r in failure_kinds(lines).splitlines()[2:]]
    assert [r[1:3] for r in rows] == [["3", "MasterError: s: stopped at t=0.389 s: "
                                       "QuadrotorPlant answered Discard to fmi2DoStep(0.389, "
                                       "0.001) at t=0.389"],
                                      ["2", "RunError: value -3.5e-05 of b2 / out"]]
    assert rows[0][0].endswith("fmi2DoStep(#, #) at t=#")  # fmi2 is a name, not a number
