"""``python -m quadtrack.orchestration.bench.reproducible``: every FMU ``quadtrack build``
makes, built twice from the same sources into two new folders (``--force``), compared byte for
byte (fmus/reproducible.py); figures printed: how many files are the same, each build's wall
time, the load.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from quadtrack.orchestration.build.pipeline import build


def compare(a: Path, b: Path) -> tuple[list[str], list[str]]:
    """(the same, the different): the names of the FMUs and libraries of ``a`` against
    ``b``'s."""
    names = sorted(p.name for p in a.iterdir() if p.suffix in (".fmu", ".so"))
    same = [n for n in names if (b / n).is_file() and (a / n).read_bytes() == (b / n).read_bytes()]
    return same, [n for n in names if n not in same]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m quadtrack.orchestration.bench.reproducible",
                                 description=__doc__.split("\n")[0])
    ap.parse_args(argv)
    print(f"load {os.getloadavg()[0]:.2f}, SOURCE_DATE_EPOCH "
          f"{os.environ.get('SOURCE_DATE_EPOCH', 'unset')}", flush=True)
    with tempfile.TemporaryDirectory(prefix="quadtrack_repro_") as t:
        folders = [Path(t) / "a", Path(t) / "b"]
        for d in folders:
            t0 = time.perf_counter()
            build(d, force=True, quiet=True)
            print(f"built {d.name}: {time.perf_counter() - t0:.1f} s", flush=True)
        same, different = compare(*folders)
    print(f"{len(same)} of {len(same) + len(different)} files the same bytes"
          + (f"; different: {', '.join(different)}" if different else ""))
    print(f"load {os.getloadavg()[0]:.2f}")
    return 1 if different else 0


if __name__ == "__main__":
    sys.exit(main())
