"""Where quadtrack's files are: the one definition of every folder the package uses.

It lives at the package's root, below every layer, because fmus/ (the build) and
orchestration/ both need the FMU folder, and fmus/ never imports orchestration/.

Two kinds of install:

* a **checkout** (``pip install -e .`` of the repository, as ``make`` does): the FMUs are built
  into ``fmus/build/`` and reports go to ``out/`` at the repository's root;
* a **wheel** (``pip install quadtrack``): nothing is written inside site-packages. The FMUs
  go to a per-user cache folder, ``$QUADTRACK_HOME/fmus`` (default
  ``$XDG_CACHE_HOME/quadtrack`` or ``~/.cache/quadtrack``), and reports to ``./out`` under the
  current folder.

``QUADTRACK_HOME`` overrides the FMU folder of both kinds.
"""

from __future__ import annotations

import os
from pathlib import Path

#: the folder of the ``quadtrack`` package's own ``__init__.py``
PACKAGE = Path(__file__).resolve().parent
#: True in a checkout of the repository (its subpackages' folders sit beside ``quadtrack/``)
CHECKOUT = (PACKAGE.parent / "pyproject.toml").is_file() and (PACKAGE.parent / "fmus").is_dir()
#: where the subpackages' folders are (contract/, plant/, controllers/, fmus/, orchestration/)
ROOT = PACKAGE.parent if CHECKOUT else PACKAGE
#: the shipped system files (.ssd, .ssv)
SYSTEMS_DIR = ROOT / "orchestration" / "systems"
#: the shipped campaign specs (.toml)
SPECS_DIR = ROOT / "orchestration" / "campaigns"
#: the sources the FMUs are built from, for the staleness check of ``quadtrack build``
SOURCE_DIRS = tuple(ROOT / d for d in ("contract", "plant", "controllers", "fmus", "fmus/native",
                                       "fmus/shim"))


def _home() -> Path | None:
    home = os.environ.get("QUADTRACK_HOME")
    return Path(home).expanduser() if home else None


def _cache() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "quadtrack"


#: where the FMUs are built and read from
BUILD_DIR = (_home() / "fmus" if _home() else
             ROOT / "fmus" / "build" if CHECKOUT else _cache() / "fmus")
#: the default folder of reports (``quadtrack reproduce``, ``quadtrack linearize``)
OUT_DIR = ROOT / "out" if CHECKOUT else Path("out")

__all__ = ["BUILD_DIR", "CHECKOUT", "OUT_DIR", "PACKAGE", "ROOT", "SOURCE_DIRS", "SPECS_DIR",
           "SYSTEMS_DIR"]
