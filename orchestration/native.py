"""The all-native systems and the assembled native FMU (issue 13).

* ``pcstsm-native-all.ssd``, ``smc2-native-all.ssd``: ``pcstsm.ssd`` and ``smc2.ssd`` with every
  component's ``source`` pointing at its C twin (``<Block>C.fmu``, fmus/native/), nothing else
  changed; written by ``python -m quadtrack.orchestration.systems`` with the other system files.
* ``QuadrotorTrackingNative.fmu``: fmpy's container FMU (a C library) around the native PC&STSM
  blocks, so the whole loop runs without Python in any FMI 2.0 importer:
  ``python -m quadtrack.orchestration.native [-d DIR]`` (``quadtrack build`` does it where gcc is
  found).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from quadtrack.fmus.native.build import TWIN_BY_NAME

ROOT = Path(__file__).resolve().parent.parent
NAME = "QuadrotorTrackingNative"
SOURCE = 'source="../../fmus/build/{}.fmu"'  # as orchestration/systems.py writes it


def native_all_text(ssd_text: str, blocks) -> str:
    """``ssd_text`` with the source of every component of ``blocks`` replaced by its twin's."""
    for b in blocks:
        old = SOURCE.format(b.name)
        new = SOURCE.format(TWIN_BY_NAME[b.name].model_identifier)
        if ssd_text.count(old) != 1:
            raise ValueError(f"{b.name}: {ssd_text.count(old)} occurrences of {old}, expected 1")
        ssd_text = ssd_text.replace(old, new)
    return ssd_text


def native_system_file(controller: str) -> Path:
    """The all-native .ssd of ``controller`` (pcstsm | smc2), ground case."""
    from .systems import SYSTEMS_DIR

    return SYSTEMS_DIR / f"{controller}-native-all.ssd"


def build_native_container(fmu_dir: Path, out: Path | None = None) -> Path:
    """``QuadrotorTrackingNative.fmu`` from the twins in ``fmu_dir`` (PC&STSM, ground case)."""
    from .container import build_container
    from .master import System

    system = System.load(native_system_file("pcstsm"), fmu_dir=fmu_dir)
    out = Path(out) if out is not None else Path(fmu_dir) / f"{NAME}.fmu"
    return build_container(system, out, name=NAME,
                           description="PC&STSM quadrotor target tracking from the native C "
                                       "twins of every block, in one container (no Python)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m quadtrack.orchestration.native",
                                 description="build QuadrotorTrackingNative.fmu")
    ap.add_argument("-d", "--dest", type=Path, default=ROOT / "fmus" / "build",
                    help="folder with the native twins; the FMU is written there")
    args = ap.parse_args(argv)
    print(f"built {build_native_container(args.dest)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
