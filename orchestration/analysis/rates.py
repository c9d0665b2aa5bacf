"""What the controllers' sample rates do to the paper's results: the rate section of the
report (``quadtrack reproduce``).

The paper's ground scenario (nominal) with the plant at the base step (1 kHz) and each
controller's loops at an autopilot's rates (:data:`RATE_PAIRS`, position / attitude Hz),
through our master's multi-rate systems (docs/fmus.md, "Multi-rate systems"). PC&STSM has a
block per loop (APF&PC position, STSM attitude); 2-SMC is one block for both, so it runs at
the attitude rate. For each run: the convergence time (|ρ − ρd| ≤ 2 cm for good), the
overshoot of ρ − ρd and the largest attitude error ‖Θ − Θd‖∞ once converged (the largest
over the whole run is the initial one, the same at every rate; :func:`~.metrics.figures`),
and whether the paper's convergence claim (:data:`~.report.CLAIMS`) still holds; then the
slowest pair at which it does.
"""

from __future__ import annotations

import math

from ..catalog import scenario
from . import metrics
from .report import CLAIMS, TOLERANCE

RATE_PAIRS = ((1000.0, 1000.0), (100.0, 500.0), (50.0, 250.0), (20.0, 100.0))
"""(position loop, attitude loop) rates of the table, Hz, fastest first; the plant at 1 kHz."""

#: the paper's convergence claim of each controller: the start of its text in report.CLAIMS
_CLAIM_OF = {"pcstsm": "Ground, nominal: APF&PC reaches null position error in",
             "smc2": "Ground, nominal: 2-SMC reaches steady state in"}
_NAMES = {"pcstsm": "PC&STSM", "smc2": "2-SMC"}


def loop_rates(controller: str, position_hz: float, attitude_hz: float) -> dict[str, float]:
    """``{component: Hz}`` of ``controller``'s blocks (pcstsm | smc2) at these loop rates."""
    if controller == "pcstsm":
        return {"APFPCPositionController": position_hz, "STSMAttitudeController": attitude_hz}
    return {"SMC2Controller": attitude_hz}  # one block for both loops: the faster one's rate


def claimed_time(controller: str) -> float:
    """The convergence time (s) the paper claims for ``controller``, read from its claim."""
    claim = next(c for c in CLAIMS if c.text == _CLAIM_OF[controller])
    return float(claim.paper.removesuffix(" s"))


def meets_claim(controller: str, settle_s: float) -> bool:
    """True if a convergence time ``settle_s`` (s) is within the report's tolerance of the
    paper's claim for ``controller``, or faster."""
    return math.isfinite(settle_s) and settle_s <= claimed_time(controller) * (1 + TOLERANCE)


def plan(stop_time: float = 20.0):
    """The runs of the table: ``[(controller, (position Hz, attitude Hz), scenario, rates)]``
    (``rates``: ``{component: Hz}``)."""
    return [(controller, pair, scenario("ground", "nominal", controller, stop_time),
             loop_rates(controller, *pair))
            for controller in ("pcstsm", "smc2") for pair in RATE_PAIRS]


def row(controller: str, pair, results=None, error: str | None = None):
    """One row of :func:`table`: the run's figures, or the line of the error it stopped
    with."""
    if error is not None:
        return controller, pair, f"stopped: {error.splitlines()[0]}"
    return controller, pair, metrics.figures(results)


def _fmt(x: float, unit: str, scale: float = 1.0, digits: str = ".3g") -> str:
    return "–" if not math.isfinite(x) else f"{x * scale:{digits}} {unit}"


def table(rows) -> str:
    """The Markdown table of ``rows``: ``[(controller, (pos Hz, att Hz), figures or an error
    line)]`` (figures: :func:`~.metrics.figures`)."""
    lines = ["| controller | position / attitude loop | convergence (2 cm) | overshoot | "
             "attitude error once converged | paper's claim |", "|---|---|---|---|---|---|"]
    for controller, (pos, att), fig in rows:
        loops = f"{pos:g} / {att:g} Hz" if controller == "pcstsm" else f"– / {att:g} Hz"
        claim = f"{claimed_time(controller):g} s"
        if isinstance(fig, str):
            lines.append(f"| {_NAMES[controller]} | {loops} | {fig} | | | {claim}: misses |")
            continue
        ts = fig["settle_time_s"]
        verdict = "holds" if meets_claim(controller, ts) else "misses"
        lines.append(f"| {_NAMES[controller]} | {loops} | {_fmt(ts, 's')} | "
                     f"{_fmt(fig['overshoot_m'], 'cm', 100)} | "
                     f"{_fmt(fig['max_attitude_error_settled_rad'], 'rad')} | {claim}: {verdict} |")
    return "\n".join(lines) + "\n"


def slowest_meeting(rows) -> dict[str, tuple[float, float] | None]:
    """Each controller's slowest rate pair of ``rows`` (as :func:`table`) whose run meets
    the paper's claim, with every faster pair meeting it too; None if the fastest misses."""
    out = {}
    for controller in _NAMES:
        best = None
        for c, pair, fig in rows:  # fastest first, as RATE_PAIRS
            if c != controller:
                continue
            if isinstance(fig, str) or not meets_claim(controller, fig["settle_time_s"]):
                break
            best = pair
        out[controller] = best
    return out


def section(rows, stop_time: float) -> tuple[str, str]:
    """(title, markdown) of the rate section from ``rows`` (as :func:`table`)."""
    slowest = slowest_meeting(rows)
    notes = []
    for controller, pair in slowest.items():
        name = _NAMES[controller]
        if pair is None:
            notes.append(f"- {name}: the paper's claim ({claimed_time(controller):g} s) is "
                         "missed even at 1 kHz.")
        elif controller == "pcstsm":
            notes.append(f"- {name}: the claim ({claimed_time(controller):g} s) holds down to "
                         f"{pair[0]:g} Hz position / {pair[1]:g} Hz attitude loop.")
        else:
            notes.append(f"- {name}: the claim ({claimed_time(controller):g} s) holds down to "
                         f"{pair[1]:g} Hz.")
    body = (f"Ground case, nominal, {stop_time:g} s; the plant at 1 kHz, each controller's "
            "blocks at their own rate (their inputs sampled at their steps, their outputs "
            "held between them). 2-SMC is one block: it runs at the attitude rate. The "
            "convergence time is when |ρ − ρd| enters 2 cm for good; the claim holds within "
            f"{TOLERANCE:.0%} of the paper's time or faster.\n\n" + table(rows) + "\n"
            + "\n".join(notes) + "\n")
    return "Controllers at an autopilot's rates", body


__all__ = ["RATE_PAIRS", "claimed_time", "loop_rates", "meets_claim", "plan", "row", "section",
           "slowest_meeting", "table"]
