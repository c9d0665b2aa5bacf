"""The table of what a campaign's runs had (scenario.py), and its reading of a scenario."""

import pytest

from quadtrack.orchestration.campaigns import falsify_report, scenario


def test_the_values_table_marks_sources_and_varied_parameters():
    values = {"a": {"P.m": [1.0, "nominal", "kg"], "P.k": [2.0, "case", ""]},
              "b": {"P.m": [1.2, "spec", "kg"], "P.k": [3.0, "case", ""]}}
    rows = scenario.values_rows(values, ["P.k"])
    assert rows == [["P.m", "kg", "1", "1.2", "nominal, spec"], ["P.k", "", "varied", "varied",
                                                               "varied"]]
    text = scenario.values_section(values, ["P.k"], {"a": "A"})
    assert "| `P.m` | kg | 1 | 1.2 | nominal, spec |" in text
    assert "| parameter | unit | A | b | source |" in text


def test_disturbance_and_target_are_read_from_the_values():
    helix = {f"TargetTrajectory.{k}": [v, "case", "m"] for k, v in
             {"x_rate": 0.0, "x_amp": 1.0, "y_amp": 1.0, "z_rate": 0.5, "z_amp": 0.0,
              "x_phase": 1.5707963267948966}.items()}
    assert scenario.target(helix) == "helix"
    assert scenario.target(helix, ["TargetTrajectory.x_amp"]) == "varied"
    assert scenario.disturbance({"PaperDisturbance.scale": [0.0, "case", ""]}) == "off"
    assert scenario.disturbance({"PaperDisturbance.scale": [0.5, "spec", ""]}) is None
    bad = scenario.problems({"case": "aerial", "disturbance": "paper", "target": "helix"},
                            {"s": {**helix, "PaperDisturbance.scale": [0.0, "case", ""]}},
                            [], {"s": "aerial"})
    assert len(bad) == 1 and "PaperDisturbance.scale = 0" in bad[0]


@pytest.mark.parametrize("entry,word", [({"case": "ground"}, "disturbance"),
                                        ({"case": "x", "disturbance": "off", "target": "helix"},
                                         "case"), ("text", "table")])
def test_a_malformed_scenario_is_named(entry, word):
    _, bad = scenario.stated(entry)
    assert bad and word in bad[0]


def test_a_falsification_report_lists_the_values_its_runs_had():
    """falsify_report's "What the runs had": the disturbance's scale with its source, the
    searched parameters marked varied, the stated scenario; nothing for a falsify.json from
    before the values were stored."""
    values = {"smc2": {"PaperDisturbance.scale": [1.0, "spec", ""],
                       "QuadrotorPlant.m": [0.5, "nominal", "kg"]}}
    meta = {"system": "smc2", "label": "2-SMC", "parameters": ["QuadrotorPlant.m"],
            "values": values, "scenario": {"case": "ground", "disturbance": "paper",
                                           "target": "ground"}}
    head, text = falsify_report.runs_had_section(meta)
    assert head == "## What the runs had"
    assert "| parameter | unit | 2-SMC | source |" in text
    assert "| `PaperDisturbance.scale` |  | 1 | spec |" in text
    assert "| `QuadrotorPlant.m` | kg | varied | varied |" in text
    assert "2-SMC: disturbance paper" in text and "disturbance **paper**" in text
    assert falsify_report.runs_had_section({"system": "smc2"}) == []
