"""``quadtrack verify``: the paper's claims, each checked by runs, with a verdict and its
evidence in a claims table (docs/campaigns.md, "Verify").

The claims (our summary of the paper's Section 4) and how each is checked:

* ``ground_convergence``: on the ground case (nominal), PC&STSM converges in 1.8 s and 2-SMC
  in 3.8 s: one run of each (deterministic), the convergence time of the reproduce report
  (|ρ − ρd| ≤ 2 cm for good) against the paper's value with its tolerance
  (:func:`~..analysis.rates.meets_claim`), PC&STSM the faster.
* ``robust_convergence``: PC&STSM's position converges within 2 s under ±30 % m and I with
  the paper's disturbances: claim.toml's box and its ``converges`` requirement.
* ``aerial_overshoot``: in the aerial case the STSM's attitude overshoot stays within
  0–0.09 rad: aerial.toml's box and its ``attitude_overshoot`` requirement.
* ``keeps_distance``: never closer to the target than ρmin: the ``keeps_distance``
  requirement on the boxes of robustness.toml (ground) and aerial.toml (aerial).

A box claim gets ``samples`` uniform random parameter sets of its spec's box (independent
draws, so the satisfaction rate k/n has a Wilson 95 % interval), its requirement falsified by
the ARCH-COMP protocol (:func:`falsifier`: ``runs`` seeded runs of the optimizer and of random
sampling), and, in the aerial case, the envelope map ``mass-radius``
of aerial.toml (envelope.py; the folder of ``quadtrack envelope aerial --map mass-radius``
when it holds that map at the same points, else DIR/envelope-mass-radius-pN-pcstsm, the map
of PC&STSM alone). Verdict:
*holds* when no sample and no falsifier's point (the counterexample of every falsified run of
both methods, and the optimizer's worst) violates it; *holds outside region R* when
every violating point lies in the box R of the map's violated cells (mass/inertia scale ×
helix radius scale); *fails* otherwise. Every run is stored under DIR (campaign folders: the
same command resumes), the table as data in DIR/claims.json and as Markdown in
DIR/claims.md.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cosim import write_text
from . import envelope, store
from .engine import run_campaign
from .report import _columns, satisfied, wilson
from .spec import CampaignSpec, load_spec

#: Random parameter sets per box claim, the falsifier's budget, the map's levels per axis.
SAMPLES = 200
BUDGET = 30
#: the falsifier's seeded runs per method (the ARCH-COMP protocol, falsify.arch_protocol)
RUNS = 10
POINTS = 32
#: The system the paper's claims are about.
SYSTEM = "pcstsm"
MAP = "mass-radius"
VERDICTS = ("holds", "holds outside region R", "fails")


@dataclass
class ClaimResult:
    """One row of the claims table: the claim, the verdict (:data:`VERDICTS`) and the
    evidence as data (an HTML writer renders the same fields)."""

    name: str
    claim: str
    verdict: str
    evidence: dict = field(default_factory=dict)

    def cells(self) -> list[str]:
        """claim, verdict, samples, satisfaction, falsifier, worst case, envelope."""
        e = self.evidence
        boxes = e.get("boxes", [])
        samples = "; ".join(f"{b['spec']}: {b['n']}" for b in boxes) or e.get("samples", "")
        rate = "; ".join(f"{b['spec']}: {b['k']}/{b['n']} ({100 * b['rate']:.1f} %, 95 % "
                         f"[{100 * b['low']:.1f}, {100 * b['high']:.1f}] %)" for b in boxes)
        fals = "; ".join(_falsifier_cell(f) for f in e.get("falsifier", []))
        worst = "; ".join(f"{f['spec']}: " + ", ".join(f"{k} = {v:.4g}" for k, v in
                                                        f["worst"].items())
                          for f in e.get("falsifier", []))
        region = e.get("region")
        env = (f"![map]({e['figure']})" if e.get("figure") else "") + (
            f" R: {region}" if region else "")
        return [self.claim, self.verdict, str(samples), rate or e.get("measured", ""),
                fals, worst, env.strip()]


HEADER = ["claim", "verdict", "samples", "satisfaction rate (Wilson 95 %)",
          "falsifier (ARCH-COMP protocol)", "worst case", "envelope"]


def _falsifier_cell(f: dict) -> str:
    """FR of the optimizer and of random sampling, at R runs of the budget each."""
    runs = f.get("runs", 1)
    k, rk = f.get("k", int(f["found"])), f.get("random_k")
    median = f.get("median_simulations", math.nan)
    text = (f"{f['spec']}: FR {k}/{runs}" + (f" (median {median:g} simulations)"
                                              if k and median == median else "")
            + (f", random {rk}/{runs}" if rk is not None else "")
            + f" at {f['budget']} simulations a run; lowest robustness {f['lowest']:.4g}"
            + f" (random {f['random_lowest']:.4g})")
    if f.get("validated") is False:
        text += "; a counterexample did NOT replay to its robustness"
    return text


def random_spec(spec: CampaignSpec, samples: int, seed: int) -> CampaignSpec:
    """``spec``'s box on :data:`SYSTEM` alone, ``samples`` independent uniform draws."""
    ref = spec.system(SYSTEM)
    raw = {**spec.raw, "name": f"verify-{spec.name}",
           "sampling": {"method": "random", "samples": samples, "seed": seed},
           "system": [ref.words()], "paired": []}
    return dataclasses.replace(spec, name=raw["name"], systems=(ref,), method="random",
                               samples=samples, seed=seed, paired=(), raw=raw,
                               values={SYSTEM: spec.values[SYSTEM]})


def falsifier(spec: CampaignSpec, requirement: str, out: Path, budget: int,
              workers: int | None, runs: int = RUNS, recheck_files: bool = False) -> dict:
    """The ARCH-COMP protocol on ``requirement`` of :data:`SYSTEM` (falsify.arch_protocol:
    ``runs`` seeded runs of the optimizer and as many of uniform random sampling, ``budget``
    simulations each, every counterexample simulated again through the Python FMUs), as
    evidence: both falsification rates, the optimizer's median simulations to a violation,
    Fisher's p, the lowest robustness and its parameter values, whether every counterexample
    replayed to the same robustness. ``recheck_files``: a folder made with other files is
    rechecked, not refused (falsify.py)."""
    from .falsify import RANDOM, arch_protocol

    got = arch_protocol(spec, requirement, out, runs=runs, budget=budget, system=SYSTEM,
                        workers=workers, recheck_files=recheck_files)
    opt, rnd = got.stats[got.optimizer], got.stats[RANDOM]
    best = float(got.search.values[got.search.best])
    return {"spec": spec.name, "requirement": requirement, "budget": budget, "runs": runs,
            "k": opt.k, "random_k": rnd.k, "median_simulations": opt.median_simulations,
            "fisher_p": got.comparison.fisher_p, "found": bool(got.found), "lowest": best,
            "random_lowest": float(min(rnd.best)), "replayed": got.replayed,
            "validated": all(v.agrees for v in got.validations),
            "worst": {k: float(v) for k, v in got.worst.items()},
            # every run's first violating point, of both methods: each is a violation the
            # verdict must place (inside region R or not), not only the worst one
            "counterexamples": counterexamples(got.stats.values()), "folder": str(out)}


def counterexamples(stats) -> list[dict[str, float]]:
    """The first violating point of every falsified run of the methods' ``stats``
    (:class:`~.arch.MethodStats`), in order."""
    return [{k: float(v) for k, v in r.values.items()} for st in stats for r in st.runs
            if r.falsified]


def _rate(c: dict, column: str) -> dict:
    ok = satisfied(c, column)
    k, n = int(ok.sum()), int(ok.size)
    low, high = wilson(k, n)
    return {"k": k, "n": n, "rate": k / n if n else math.nan, "low": low, "high": high}


def _violating(c: dict, column: str) -> list[dict]:
    bad = ~satisfied(c, column)
    names = [k for k in c if "." in k and not k.startswith("req.")]
    return [{k: float(c[k][i]) for k in names} for i in np.nonzero(bad)[0]]


def _ground_convergence() -> ClaimResult:
    from quadtrack.paths import BUILD_DIR

    from ..analysis import metrics
    from ..analysis.rates import claimed_time, meets_claim
    from ..catalog import system_file
    from ..cosim import System, batch

    times = {}
    for ctrl in ("pcstsm", "smc2"):
        system = System.load(system_file(ctrl, "ground"), fmu_dir=BUILD_DIR)
        res = batch.run_batch(system, [{}], 10.0, 1e-3, 0.01, threads=1).outcomes[0]
        if isinstance(res, Exception):
            raise res
        times[ctrl] = float(metrics.summary(res)["rho_tconv_s"])
    holds = (meets_claim("pcstsm", times["pcstsm"]) and meets_claim("smc2", times["smc2"])
             and times["pcstsm"] < times["smc2"])
    claim = (f"ground, nominal: PC&STSM converges in {claimed_time('pcstsm'):g} s against "
             f"2-SMC's {claimed_time('smc2'):g} s")
    measured = (f"PC&STSM {times['pcstsm']:.2f} s, 2-SMC {times['smc2']:.2f} s "
                "(|ρ − ρd| ≤ 2 cm for good; one deterministic run each)")
    return ClaimResult("ground_convergence", claim, "holds" if holds else "fails",
                       {"samples": "1 per controller", "measured": measured, "times": times})


def _in_box(point: dict, region: dict, tx: str, ty: str, nominal: dict, half: tuple) -> bool:
    """True if ``point``'s two map factors (as scales of their nominal values) lie in
    ``region``'s box of cell centres widened by ``half`` a cell on each axis."""
    x = point[tx] / nominal[tx][0]
    y = point[ty] / nominal[ty][0]
    return (region["x"][0] - half[0] <= x <= region["x"][1] + half[0]
            and region["y"][0] - half[1] <= y <= region["y"][1] + half[1])


def verify(out, *, samples: int = SAMPLES, budget: int = BUDGET, points: int = POINTS,
           runs: int = RUNS, workers: int | None = None, seed: int = 20250,
           progress=None, recheck_files: bool = False) -> list[ClaimResult]:
    """Run every claim's evidence into the folder ``out`` and return the claims table rows;
    ``progress(text)`` gets a line per step; ``recheck_files``: a folder of ``out`` made with
    other files is rechecked (a sample of its runs again), not refused."""
    from ..catalog import shipped_specs

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda text: None)
    specs = {n: load_spec(p) for n, p in shipped_specs().items()
             if n in ("claim", "robustness", "aerial")}
    t0 = time.perf_counter()
    say("ground convergence: one run per controller")
    rows = [_ground_convergence()]
    columns = {}
    for name in ("claim", "robustness", "aerial"):
        rs = random_spec(specs[name], samples, seed)
        folder = out / f"random-{name}"
        say(f"{name}: {samples} random parameter sets on {SYSTEM} into {folder}")
        run_campaign(rs, folder, workers=workers, recheck_files=recheck_files)
        columns[name] = _columns(store.read_runs(folder))
    aerial = specs["aerial"]
    env = envelope.map_spec(aerial, MAP, points)
    env_dir = envelope.default_out(aerial, MAP, points)
    if not (env_dir.is_dir() and store.read_meta(env_dir)):
        # no `quadtrack envelope` map of both systems here: the claims' system alone
        ref = aerial.system(SYSTEM)
        env = dataclasses.replace(env, systems=(ref,), paired=(),
                                  raw={**env.raw, "system": [ref.words()], "paired": []})
        env_dir = out / f"envelope-{MAP}-p{points}-{SYSTEM}"
    say(f"aerial envelope {MAP}: {points} x {points} on {len(env.systems)} systems")
    run_campaign(env, env_dir, workers=workers, recheck_files=recheck_files)
    from .report import write_campaign_report

    write_campaign_report(env_dir)
    meta = store.read_meta(env_dir)
    g = envelope.grids(_columns(store.read_runs(env_dir)), meta, [SYSTEM],
                       [f"req.{r.name}" for r in aerial.requirements])
    # the Markdown's link is relative to DIR/claims.md
    figure = os.path.relpath(env_dir / "figures" / "envelope.png", out)

    def box_claim(name, claim, req, box_specs, falsify_spec):
        boxes = [{"spec": specs[s].name, **_rate(columns[s], f"req.{req}")}
                 for s in box_specs]
        say(f"{name}: falsifier on {falsify_spec}.{req}, {runs} runs of {budget} per method")
        f = falsifier(specs[falsify_spec], req, out / f"falsify-{falsify_spec}-{req}", budget,
                      workers, runs, recheck_files)
        evidence = {"boxes": boxes, "falsifier": [f]}
        violating = [p for s in box_specs for p in _violating(columns[s], f"req.{req}")]
        violating += f["counterexamples"]
        if f["found"]:
            violating.append(f["worst"])
        if not violating:
            return ClaimResult(name, claim, "holds", evidence)
        verdict = "fails"
        if "aerial" in box_specs and SYSTEM in g["systems"]:
            r = envelope.region(g["x"], g["y"], g["systems"][SYSTEM][f"req.{req}"],
                                g["systems"][SYSTEM]["failed"])
            evidence["figure"] = figure
            if r["cells"]:
                tx, ty = meta["factor_columns"]
                half = ((g["x"][1] - g["x"][0]) / 2, (g["y"][1] - g["y"][0]) / 2)
                evidence["region"] = envelope.region_text(r, g["x_label"], g["y_label"])
                nominal = aerial.values[SYSTEM]
                aerial_only = [p for p in violating if ty in p and tx in p]
                if len(aerial_only) == len(violating) and all(
                        _in_box(p, r, tx, ty, nominal, half) for p in aerial_only):
                    verdict = "holds outside region R"
        evidence["violations"] = len(violating)
        return ClaimResult(name, claim, verdict, evidence)

    rows.append(box_claim("robust_convergence", "ground, ±30 % m and I (each on its own), "
                          "the paper's disturbances: PC&STSM's position converges within 2 s "
                          "(`converges`)", "converges", ["claim"], "claim"))
    rows.append(box_claim("aerial_overshoot", "aerial: the STSM's attitude overshoot stays "
                          "within 0–0.09 rad (`attitude_overshoot`)", "attitude_overshoot",
                          ["aerial"], "aerial"))
    rows.append(box_claim("keeps_distance", "never closer to the target than ρmin "
                          "(`keeps_distance`, ground and aerial boxes)", "keeps_distance",
                          ["robustness", "aerial"], "aerial"))
    wall = time.perf_counter() - t0
    write_tables(out, rows, {"samples": samples, "budget": budget, "runs": runs,
                             "points": points, "seed": seed, "wall_s": wall})
    return rows


def write_tables(out: Path, rows: list[ClaimResult], settings: dict) -> Path:
    """DIR/claims.json (the rows as data) and DIR/claims.md (the table); the .md's path."""
    store.write_json(out / "claims.json", {"settings": settings,
                                           "claims": [dataclasses.asdict(r) for r in rows]})
    lines = ["# The paper's claims, verified", "",
             f"{settings['samples']} uniform random parameter sets per box; the falsifier by "
             f"the ARCH-COMP protocol, {settings.get('runs', RUNS)} seeded runs of differential "
             f"evolution and as many of random sampling, {settings['budget']} simulations "
             f"each; the aerial envelope map on {settings['points']} × {settings['points']} "
             f"cells; {settings['wall_s']:.0f} s for this command (a resume takes the stored "
             "runs and replays the counterexamples again). "
             "Verdicts: holds (no sample, no falsifier point violates it), holds outside "
             "region R (every violating point lies in R, the box of the map's violated "
             "cells), fails. Robustness in the requirement's unit (m or rad).", "",
             "| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in r.cells()) + " |" for r in rows]
    return write_text(out / "claims.md", "\n".join(lines) + "\n")


def read_table(out) -> dict:
    """DIR/claims.json."""
    return json.loads((Path(out) / "claims.json").read_text(encoding="utf-8"))


__all__ = ["BUDGET", "ClaimResult", "HEADER", "POINTS", "SAMPLES", "VERDICTS", "counterexamples",
           "falsifier", "random_spec", "read_table", "verify", "write_tables"]
