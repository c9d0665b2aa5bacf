"""The rate section of the report (orchestration/analysis/rates.py, issue 32), the pure part:
which blocks get which rate, the paper's claims read from report.CLAIMS, the table and the
slowest rates that still meet a claim, from given figures."""

from __future__ import annotations

import math

from quadtrack.orchestration.analysis import rates
from quadtrack.orchestration.analysis.report import TOLERANCE


def fig(settle, overshoot=0.05, att=0.1):
    return {"settle_time_s": settle, "overshoot_m": overshoot,
            "max_attitude_error_settled_rad": att}


def test_the_blocks_of_each_controller_get_their_loops_rates():
    assert rates.loop_rates("pcstsm", 50.0, 250.0) == {"APFPCPositionController": 50.0,
                                                       "STSMAttitudeController": 250.0}
    assert rates.loop_rates("smc2", 50.0, 250.0) == {"SMC2Controller": 250.0}
    planned = rates.plan(5.0)
    assert [(c, p) for c, p, _, _ in planned] == [
        (c, p) for c in ("pcstsm", "smc2") for p in rates.RATE_PAIRS]
    assert all(sc.case == "ground" and sc.variation == "nominal" and sc.stop_time == 5.0
               and sc.controller == c for c, _, sc, _ in planned)
    # the attitude loops of the table: 1000, 500, 250, 100 Hz, each a whole multiple of 1 ms
    assert [a for _, a in rates.RATE_PAIRS] == [1000.0, 500.0, 250.0, 100.0]


def test_the_claims_are_the_reports():
    assert rates.claimed_time("pcstsm") == 1.8 and rates.claimed_time("smc2") == 3.8
    assert rates.meets_claim("pcstsm", 1.8 * (1 + TOLERANCE))
    assert not rates.meets_claim("pcstsm", 1.8 * (1 + TOLERANCE) + 1e-9)
    assert rates.meets_claim("smc2", 0.5) and not rates.meets_claim("smc2", math.nan)


def test_the_table_and_the_slowest_rates_meeting_the_claims():
    rows = [("pcstsm", (1000.0, 1000.0), fig(1.50)), ("pcstsm", (100.0, 500.0), fig(1.52)),
            ("pcstsm", (50.0, 250.0), fig(2.90)), ("pcstsm", (20.0, 100.0), fig(1.6)),
            ("smc2", (1000.0, 1000.0), fig(5.0)), ("smc2", (100.0, 500.0), fig(3.0)),
            ("smc2", (50.0, 250.0), "stopped: MasterError: diverged"),
            ("smc2", (20.0, 100.0), fig(math.nan, math.nan, 2.0))]
    # a slower pair that meets the claim after a faster one missed it does not count
    assert rates.slowest_meeting(rows) == {"pcstsm": (100.0, 500.0), "smc2": None}
    text = rates.table(rows)
    lines = text.splitlines()
    assert len(lines) == 2 + 8
    assert lines[2] == "| PC&STSM | 1000 / 1000 Hz | 1.5 s | 5 cm | 0.1 rad | 1.8 s: holds |"
    assert lines[4] == "| PC&STSM | 50 / 250 Hz | 2.9 s | 5 cm | 0.1 rad | 1.8 s: misses |"
    assert lines[8] == ("| 2-SMC | – / 250 Hz | stopped: MasterError: diverged | | | "
                        "3.8 s: misses |")
    assert lines[9] == "| 2-SMC | – / 100 Hz | – | – | 2 rad | 3.8 s: misses |"
    title, body = rates.section(rows, 20.0)
    assert title == "Controllers at an autopilot's rates"
    assert text in body
    assert "- PC&STSM: the claim (1.8 s) holds down to 100 Hz position / 500 Hz attitude " \
           "loop." in body
    assert "- 2-SMC: the paper's claim (3.8 s) is missed even at 1 kHz." in body


def test_an_error_row_keeps_its_first_line():
    assert rates.row("smc2", (20.0, 100.0), None, "MasterError: x\n  the log") == (
        "smc2", (20.0, 100.0), "stopped: MasterError: x")
