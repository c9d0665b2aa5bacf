"""``python -m quadtrack.orchestration.bench.recheck DIR SPEC``: what ``--recheck-files``
would find on the campaign folder DIR with this checkout's files, and how long it takes;
figures printed, DIR only read.

It runs :func:`quadtrack.orchestration.campaigns.recheck.recheck` alone (no campaign follows,
nothing is written): up to ``--runs`` stored runs of each system again, on ``--engine`` and
``--workers``, every value compared bit for bit. SPEC is the spec the folder was made of, at
its sample count (``--samples``); a folder made from another checkout names that checkout's
files, so the comparison of the design ignores where the systems are (the runs use this
checkout's: that is the question it answers). Exit 0 if every value is the same, 1 with the
first difference.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from quadtrack.orchestration.campaigns import store
from quadtrack.orchestration.campaigns.engine import Runner, task
from quadtrack.orchestration.campaigns.recheck import RECHECK_RUNS, recheck
from quadtrack.orchestration.campaigns.spec import growth_key, load_spec
from quadtrack.orchestration.campaigns.store import CampaignFolderError


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m quadtrack.orchestration.bench.recheck",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("folder", type=Path, help="a campaign folder (only read)")
    ap.add_argument("spec", help="the spec it was made of (a shipped name or a .toml)")
    ap.add_argument("--samples", type=int, default=None, help="the folder's sample count")
    ap.add_argument("--runs", type=int, default=RECHECK_RUNS, help="stored runs per system")
    ap.add_argument("--engine", choices=("batch", "fmu"), default="batch")
    ap.add_argument("--workers", type=int, default=0, help="0: in this process")
    args = ap.parse_args(argv)
    from quadtrack.orchestration.catalog import spec_path

    meta = store.read_meta(args.folder)
    if meta is None:
        print(f"error: {args.folder} holds no campaign", file=sys.stderr)
        return 2
    spec = load_spec(spec_path(args.spec), samples=args.samples)
    if growth_key({**meta["spec"], "system": None}) != growth_key({**spec.raw, "system": None}):
        print(f"error: {args.folder} holds another design than {args.spec}", file=sys.stderr)
        return 2
    print(f"{os.uname().nodename}: load {os.getloadavg()[0]:.2f}, folder {args.folder} "
          f"({meta.get('points')} parameter sets x {len(meta.get('systems', []))} systems)")
    t0 = time.perf_counter()

    def run(todo):
        with Runner(args.workers) as runner:
            return runner(todo)

    try:
        counts = recheck(spec, args.folder, run,
                         lambda *a: task(*a, engine=args.engine), args.runs)
    except CampaignFolderError as exc:
        print(f"different: {exc}")
        return 1
    wall = time.perf_counter() - t0
    per = ", ".join(f"{k} {v}" for k, v in counts.items())
    print(f"rechecked {sum(counts.values())} runs ({per}) on the {args.engine} engine in "
          f"{wall:.1f} s: every value the same bit for bit")
    return 0


if __name__ == "__main__":
    sys.exit(main())
