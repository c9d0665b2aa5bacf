"""The claims table of quadtrack verify (verify.py) as data and as Markdown: every field of
the evidence in its cell, the verdicts named, the data readable back."""

from quadtrack.orchestration.campaigns.verify import (
    HEADER,
    VERDICTS,
    ClaimResult,
    read_table,
    write_tables,
)


def test_the_claims_table_holds_the_evidence(tmp_path):
    box = {"spec": "claim-ground", "k": 196, "n": 200, "rate": 0.98, "low": 0.9497,
           "high": 0.9922}
    fals = {"spec": "claim-ground", "requirement": "converges", "budget": 30, "runs": 10,
            "k": 3, "random_k": 1, "median_simulations": 17.0, "fisher_p": 0.58, "found": True,
            "lowest": -0.00124, "random_lowest": 0.0065, "replayed": -0.00124,
            "validated": True, "worst": {"QuadrotorPlant.m": 0.41}, "folder": "x"}
    rows = [ClaimResult("a", "ground: converges | fast", "fails",
                        {"boxes": [box], "falsifier": [fals]}),
            ClaimResult("b", "aerial overshoot", "holds outside region R",
                        {"boxes": [box], "falsifier": [fals], "figure": "env/envelope.png",
                         "region": "violated on 3 cells"})]
    assert all(r.verdict in VERDICTS for r in rows)
    cells = rows[0].cells()
    assert len(cells) == len(HEADER)
    assert cells[3] == "claim-ground: 196/200 (98.0 %, 95 % [95.0, 99.2] %)"
    assert cells[4] == ("claim-ground: FR 3/10 (median 17 simulations), random 1/10 at 30 "
                        "simulations a run; lowest robustness -0.00124 (random 0.0065)")
    bad = ClaimResult("c", "x", "fails", {"falsifier": [{**fals, "validated": False}]})
    assert bad.cells()[4].endswith("; a counterexample did NOT replay to its robustness")
    assert cells[5] == "claim-ground: QuadrotorPlant.m = 0.41"
    md = write_tables(tmp_path, rows, {"samples": 200, "budget": 30, "runs": 10, "points": 32,
                                       "wall_s": 12.0}).read_text(encoding="utf-8")
    assert ("the falsifier by the ARCH-COMP protocol, 10 seeded runs of differential "
            "evolution and as many of random sampling, 30 simulations each") in md
    assert "ground: converges \\| fast" in md  # a | in a cell is escaped
    assert "![map](env/envelope.png) R: violated on 3 cells" in md
    back = read_table(tmp_path)
    assert [c["verdict"] for c in back["claims"]] == ["fails", "holds outside region R"]
    assert back["claims"][0]["evidence"]["boxes"][0]["k"] == 196


def test_every_counterexample_of_both_methods_is_a_violation_the_verdict_places():
    from quadtrack.orchestration.campaigns import arch
    from quadtrack.orchestration.campaigns.verify import counterexamples

    de = arch.MethodStats("de", 30, (arch.RunSummary(3, -0.1, 1.0, {"m": 0.4}),
                                     arch.RunSummary(None, 0.2, 3.0, None)))
    rnd = arch.MethodStats("random", 30, (arch.RunSummary(None, 0.1, 3.0, None),
                                          arch.RunSummary(7, -0.3, 2.0, {"m": 0.45})))
    assert counterexamples([de, rnd]) == [{"m": 0.4}, {"m": 0.45}]
