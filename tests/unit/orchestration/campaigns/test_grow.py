"""Growing a campaign folder (issue 30): which designs are prefix-stable, checked on the
designs themselves; the key that says two specs differ only in their sample count, computed
from a folder's campaign.json as it is; and the folder check that accepts a growth and
refuses a shrink, a design that cannot grow, or another spec, before anything is written."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from quadtrack.orchestration.campaigns import store
from quadtrack.orchestration.campaigns.engine import (
    _check_meta,
    check_folder,
    growing,
    held_samples,
)
from quadtrack.orchestration.campaigns.report import samples_note
from quadtrack.orchestration.campaigns.sampling import GROWS, growth_problem, unit_design
from quadtrack.orchestration.campaigns.sensitivity import rows_per_base
from quadtrack.orchestration.campaigns.spec import (
    METHODS,
    CampaignSpec,
    Factor,
    fingerprint,
    growth_key,
)
from quadtrack.orchestration.campaigns.store import CampaignFolderError

DIMS = 3


def _rows(method: str, n: int) -> int:
    """The unit-design rows of ``n`` samples (CampaignSpec.points without a spec)."""
    return {"saltelli": n * rows_per_base(DIMS), "grid": n ** DIMS}.get(method, n)


def test_every_design_is_classified():
    assert set(GROWS) == set(METHODS)
    with pytest.raises(ValueError, match="unknown sampling method 'halton'"):
        growth_problem("halton")


@pytest.mark.parametrize("method", METHODS)
def test_a_design_grows_exactly_when_its_first_points_stay(method):
    """GROWS is a claim about each design: the first points of n samples are (or, for the
    designs refused, are not) the first points of 2n, bit for bit."""
    small = unit_design(method, DIMS, 4, seed=7)
    big = unit_design(method, DIMS, 8, seed=7)
    assert small.shape == (_rows(method, 4), DIMS) and big.shape == (_rows(method, 8), DIMS)
    same = np.array_equal(small, big[:len(small)])
    assert same == (growth_problem(method) is None), method


def _spec(samples: int = 8, method: str = "saltelli", seed: int = 3,
          ssd: str = "/x/s.ssd") -> CampaignSpec:
    """A spec as load_spec makes one, without loading any FMU: ``raw`` is what the
    fingerprint and the growth key read."""
    factor = Factor("P.a", "uniform", 0.0, 1.0, ("P.a",), (0.5,))
    raw = {"name": "g", "stop_time": 1.0,
           "sampling": {"samples": samples, "seed": seed, "method": method},
           "parameters": {"P.a": {"uniform": [0.0, 1.0]}},
           "system": [{"name": "s", "ssd": ssd, "ssv": [], "fmu_dir": None,
                       "label": "s"}]}
    return CampaignSpec(name="g", path="/x/g.toml", systems=(), factors=(factor,),
                        samples=samples, seed=seed, method=method, stop_time=1.0,
                        step=1e-3, output_interval=0.01, raw=raw)


def _old_folder(tmp_path, spec: CampaignSpec):
    """A folder as main's code wrote them before folders could grow: its campaign.json has
    no "grown_from", and its fingerprint covers the sample count."""
    out = tmp_path / "out"
    out.mkdir()
    store.write_meta(out, {"name": spec.name, "fingerprint": spec.fingerprint(),
                           "spec": spec.raw, "samples": spec.samples, "points": spec.points,
                           "method": spec.method, "seed": spec.seed, "files": {}})
    return out


def _state(folder) -> dict:
    """Every file of ``folder`` with its size and modification time (ns)."""
    return {p.name: (p.stat().st_size, p.stat().st_mtime_ns) for p in folder.iterdir()}


def test_the_growth_key_ignores_only_the_sample_count():
    a, b = _spec(8), _spec(32)
    assert a.fingerprint() != b.fingerprint() and a.growth_key() == b.growth_key()
    assert _spec(8, seed=4).growth_key() != a.growth_key()
    assert _spec(8, method="sobol").growth_key() != a.growth_key()
    # a folder's stored spec went through JSON: the same hashes as the spec's own
    stored = json.loads(json.dumps(a.raw, indent=2, sort_keys=True))
    assert fingerprint(stored) == a.fingerprint() and growth_key(stored) == a.growth_key()
    # a spec without its count (a default) and one with it: the same study
    bare = {k: v for k, v in a.raw.items() if k != "sampling"}
    assert growth_key(bare) == growth_key({**bare, "sampling": {"samples": 5}})


def test_an_old_folder_grows_and_remembers_what_it_held(tmp_path):
    out = _old_folder(tmp_path, _spec(8))
    big = _spec(32)
    check_folder(big, out)  # accepted
    assert growing(big, out) == 8 and growing(_spec(8), out) is None
    _check_meta(big, out)
    meta = store.read_meta(out)
    assert (meta["samples"], meta["grown_from"], meta["fingerprint"]) == (32, [8],
                                                                          big.fingerprint())
    assert held_samples(meta) == 32
    _check_meta(big, out)  # a resume of the growth keeps the history as it is
    assert store.read_meta(out)["grown_from"] == [8]
    _check_meta(_spec(64), out)
    meta = store.read_meta(out)
    assert meta["grown_from"] == [8, 32]
    assert samples_note(meta) == ("Samples: N = 64 base points of Saltelli's design (192 "
                                  "parameter sets), seed 3; this folder grew 8 → 32 → 64 "
                                  "(`quadtrack campaign --samples`), the same runs as a fresh "
                                  "campaign of 64.")


def test_a_fresh_folder_says_its_n_and_no_history(tmp_path):
    (tmp_path / "out").mkdir()  # as the campaign's lock makes it
    _check_meta(_spec(16, method="sobol"), tmp_path / "out")
    meta = store.read_meta(tmp_path / "out")
    assert meta["grown_from"] == []
    assert samples_note(meta) == "Samples: N = 16 samples of the sobol design, seed 3."
    assert samples_note({}) is None  # a folder that names no count: no line


@pytest.mark.parametrize("spec, message", [
    (_spec(4), "holds this spec at --samples 8; a folder only grows, never shrinks to 4: "
               "give --samples 8 or more"),
    (_spec(32, seed=4), "of another spec"),
    # the same spec read in another checkout: its systems' absolute paths differ
    (_spec(32, ssd="/y/s.ssd"), "of this spec with its systems' files elsewhere "
                                r"\(/x/s.ssd, here /y/s.ssd\): run it from there"),
])
def test_a_shrink_or_another_spec_is_refused_untouched(tmp_path, spec, message):
    out = _old_folder(tmp_path, _spec(8))
    before = _state(out)
    with pytest.raises(CampaignFolderError, match=message):
        check_folder(spec, out)
    assert _state(out) == before


@pytest.mark.parametrize("method", [m for m in METHODS if growth_problem(m)])
def test_a_design_that_cannot_grow_is_refused_in_one_line(tmp_path, method):
    out = _old_folder(tmp_path, _spec(4, method=method))
    before = _state(out)
    with pytest.raises(CampaignFolderError) as e:
        check_folder(_spec(8, method=method), out)
    text = str(e.value)
    assert "\n" not in text and f"a {method} design cannot grow to 8" in text
    assert text.endswith("run --samples 8 into another --out")
    assert _state(out) == before and os.listdir(out) == [store.META]
