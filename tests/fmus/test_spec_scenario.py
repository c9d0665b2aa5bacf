"""Every shipped spec runs what it says (issue 30 item 0): its [scenario] against the values its
runs get, its words against its [scenario], the batched runner's start table against the
values the report lists, and the record of the claim's run carrying the paper's disturbance."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from quadtrack.orchestration.campaigns import scenario
from quadtrack.orchestration.campaigns.spec import SpecError, load_spec
from quadtrack.orchestration.catalog.specs import shipped_specs
from quadtrack.orchestration.cosim import batch
from quadtrack.plant.disturbance import paper_disturbance

SPECS = sorted(shipped_specs().items())


def _words(path: Path) -> str:
    """The spec's comments and its [scenario].description, lower case."""
    text = path.read_text(encoding="utf-8")
    comments = " ".join(m.group(1) for m in re.finditer(r"#(.*)", text))
    desc = re.search(r'^description\s*=\s*"(.*)"', text.split("[scenario]")[1], re.M)
    return f"{comments} {desc.group(1) if desc else ''}".lower()


@pytest.mark.parametrize("name,path", SPECS, ids=[n for n, _ in SPECS])
def test_a_shipped_spec_states_the_scenario_its_runs_have(name, path):
    spec = load_spec(path)  # refused if [scenario] and the runs' values disagree
    assert spec.scenario is not None, f"{name} states no [scenario]"
    for values in spec.values.values():
        assert scenario.disturbance(values, spec.columns) == spec.scenario["disturbance"]
        scale = values["PaperDisturbance.scale"]
        expected = {"paper": 1.0, "off": 0.0}.get(spec.scenario["disturbance"])
        if expected is not None:
            assert scale[0] == expected and scale[1] in ("case", "spec")
        else:
            assert "PaperDisturbance.scale" in spec.columns
    words = _words(path)
    if "paper's disturbance" in words:
        assert spec.scenario["disturbance"] == "paper", f"{name}'s words claim the disturbance"
    if "without disturbance" in words:
        assert spec.scenario["disturbance"] == "off"
    if "aerial" in words or "helix" in words:
        assert spec.scenario["case"] == "aerial" or "ground" not in words
    assert spec.scenario["case"] in words


def test_claim_runs_with_the_paper_disturbance_and_the_batch_starts_from_the_listed_values():
    spec = load_spec(shipped_specs()["claim"])
    ref = spec.systems[0]
    system = ref.load()
    if batch.why_not(system):
        pytest.skip(batch.why_not(system))
    plan = batch.plan(system)
    listed = spec.values[ref.name]
    for b, comp in enumerate(system.order):
        for name in plan.names[b]:
            key = f"{comp}.{name}"
            if key in listed:  # the runner's start table is the report's table
                assert plan.base[plan.index(b, name)] == listed[key][0], key
    assert listed["PaperDisturbance.scale"][:2] == [1.0, "spec"]
    got = batch.run_batch(system, [{}], 0.5, 1e-3, 0.01, threads=1).outcomes[0]
    cols = ("d1_x", "d1_y", "d1_z", "d2_phi", "d2_theta", "d2_psi")
    recorded = np.column_stack([got[c] for c in cols])
    # the record is the paper's d1, d2 at scale 1 (ground.ssv alone gave zeros throughout)
    paper = np.array([paper_disturbance(t, 1.0) for t in got.time])
    assert np.allclose(recorded, paper, rtol=0, atol=1e-12)
    assert np.min(np.abs(recorded[:, 3:])) > 0.05


def test_a_scenario_that_the_runs_do_not_have_is_refused(tmp_path):
    text = shipped_specs()["claim"].read_text(encoding="utf-8")
    bad = tmp_path / "claim.toml"
    bad.write_text(text.replace('parameters = ["disturbed.ssv"]\n', ""), encoding="utf-8")
    with pytest.raises(SpecError, match=r"disturbance = 'paper'.*PaperDisturbance.scale = 0"):
        load_spec(bad)
    bad.write_text(text.replace('case = "ground"\ndisturbance', 'case = "aerial"\ndisturbance'),
                   encoding="utf-8")
    with pytest.raises(SpecError, match=r"\[scenario\].case = 'aerial'.*case ground"):
        load_spec(bad)
    bad.write_text(text.replace('target = "ground"', 'target = "sideways"'), encoding="utf-8")
    with pytest.raises(SpecError, match=r"\[scenario\].target: expected one of"):
        load_spec(bad)


@pytest.mark.slow
def test_a_falsification_of_the_claim_reports_the_values_of_its_runs(tmp_path):
    """claim.toml's runs have the paper's disturbance (disturbed.ssv, a parameter set of the
    spec's): falsify.json carries every value of the falsified system, and the report's "What
    the runs had" gives the scale 1 with its source."""
    from quadtrack.orchestration.campaigns import falsify, falsify_report
    from quadtrack.orchestration.campaigns.worker import drop_all

    spec = load_spec(shipped_specs()["claim"], stop_time=0.2)
    got = falsify.arch_protocol(spec, "converges", tmp_path, runs=2, budget=3, seed=5,
                                system="pcstsm", workers=0)
    drop_all()
    meta = json.loads((tmp_path / falsify.META).read_text(encoding="utf-8"))
    assert meta["values"] == {"pcstsm": spec.values["pcstsm"]}
    assert meta["scenario"]["disturbance"] == "paper"
    text = falsify_report.write_report(tmp_path).read_text(encoding="utf-8")
    assert "| `PaperDisturbance.scale` |  | 1 | spec |" in text
    assert "PC&STSM: disturbance paper, target ground." in text
    # a 0.2 s run has not converged: every run falsifies at its first simulation
    assert got.stats["de"].simulations == [1, 1] and "| differential evolution | 2/2 |" in text
