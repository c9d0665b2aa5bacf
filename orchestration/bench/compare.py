"""Before and after: one route of :mod:`.routes` in this checkout against another checkout
(an older commit in a git worktree with its own venv and built FMUs), alternating one run of
each so that the machine's slow phases hit both, medians and their ratio printed.

    git worktree add /tmp/before REV && make -C /tmp/before fmus
    python -m quadtrack.orchestration.bench.compare /tmp/before --route master --rounds 9

``--other-module`` names the other checkout's benchmark module if it differs (before the
layout of subpackages it was ``quadtrack.orchestration.bench``). Figures, never asserted.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

from quadtrack.paths import ROOT


def _run(python: Path, module: str, route: str, cwd: Path) -> float:
    out = subprocess.run([str(python), "-m", module, "--one", route], cwd=cwd,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])["wall"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m quadtrack.orchestration.bench.compare",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("other", type=Path, help="the other checkout (with .venv/ and its FMUs)")
    ap.add_argument("--route", default="master", choices=("inprocess", "master", "container"))
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--other-module", default="quadtrack.orchestration.bench.routes")
    args = ap.parse_args(argv)
    other_py = args.other / ".venv" / "bin" / "python"
    here, there = [], []
    for _ in range(args.rounds):
        here.append(_run(Path(sys.executable), "quadtrack.orchestration.bench.routes",
                         args.route, ROOT))
        there.append(_run(other_py, args.other_module, args.route, args.other))
    a, b = statistics.median(here), statistics.median(there)
    print(f"route {args.route}, {args.rounds} alternating rounds: this checkout {a:.3f} s, "
          f"{args.other} {b:.3f} s (medians); ratio {a / b:.3f}; fastest {min(here):.3f} s "
          f"against {min(there):.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
