"""Reproducible FMU archives: the same sources give the same bytes.

Every FMU ``quadtrack build`` makes is written through :func:`write_archive`, so two builds of
the same inputs differ in nothing, whatever the clock or the temporary folder:

* every member has the same time (:func:`build_epoch`), permissions and compression, and the
  members are in name order (a folder walk's order is the file system's);
* ``generationDateAndTime`` in modelDescription.xml is that same time (:func:`generation_time`);
* a GUID or instantiation token is a digest of what the FMU is made of
  (``fmus/native/build.py`` ``digest_guid``, the twins' rule), never a random or time-based one.

The time is ``SOURCE_DATE_EPOCH`` (seconds since 1970, UTC; the reproducible-builds.org
convention) when that is set, else :data:`FIXED_EPOCH`. The compiled libraries need nothing
here: without ``-g`` gcc writes no path of the temporary folder into them, and the GNU build
id is a hash of the rest, so it is the same too (tests/fmus/test_reproducible.py checks).
"""

from __future__ import annotations

import os
import time
import zipfile
from collections.abc import Iterable
from pathlib import Path

#: the build time when SOURCE_DATE_EPOCH is not set: 2021-01-01T00:00:00Z, the paper's year
#: (a constant: the time says nothing about the sources, so no clock may change the bytes)
FIXED_EPOCH = 1609459200
#: the environment variable that overrides it (reproducible-builds.org)
EPOCH_VARIABLE = "SOURCE_DATE_EPOCH"
#: a zip archive cannot hold a time before 1980-01-01 (local DOS time)
ZIP_EPOCH = 315532800
#: the permissions of every member (rw-r--r--, a regular file), as Unix ``external_attr`` bits
MEMBER_MODE = 0o100644


def build_epoch() -> int:
    """The build time in seconds since 1970 (UTC): ``SOURCE_DATE_EPOCH`` if set, else
    :data:`FIXED_EPOCH`. ValueError on a value that is not a whole number of seconds ≥ 0."""
    text = os.environ.get(EPOCH_VARIABLE)
    if text is None or text.strip() == "":
        return FIXED_EPOCH
    try:
        epoch = int(text)
    except ValueError:
        raise ValueError(f"{EPOCH_VARIABLE}={text!r}: not a whole number of seconds") from None
    if epoch < 0:
        raise ValueError(f"{EPOCH_VARIABLE}={text!r}: before 1970")
    return epoch


def epoch_text() -> str:
    """The build time as the FMU fingerprints hold it (fmus/fingerprint.py): a build with
    another SOURCE_DATE_EPOCH makes other bytes, so its FMUs are not current."""
    return f"epoch {build_epoch()}"


def generation_time() -> str:
    """``generationDateAndTime`` of every FMU: the build time as ISO 8601 UTC,
    ``2021-01-01T00:00:00Z``."""
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(build_epoch()))


def member(name: str) -> zipfile.ZipInfo:
    """The header of archive member ``name``: the build time (UTC; 1980 at the earliest, the
    zip format's limit), regular file rw-r--r--, deflated."""
    info = zipfile.ZipInfo(name, time.gmtime(max(build_epoch(), ZIP_EPOCH))[:6])
    info.external_attr = MEMBER_MODE << 16
    info.create_system = 3  # Unix, so the mode bits above are read as such
    info.compress_type = zipfile.ZIP_DEFLATED
    return info


def write_archive(dest: Path, members: Iterable[tuple[str, bytes]]) -> Path:
    """Write the zip archive ``dest`` of ``members`` ((name, bytes); names unique) in name
    order, each with :func:`member`'s header; returns ``dest``. ValueError on a repeated
    name (a zip may hold two; an FMU must not)."""
    items = sorted(members, key=lambda m: m[0])
    names = [n for n, _ in items]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(f"{dest}: members {', '.join(repeated)} given twice")
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in items:
            z.writestr(member(name), data, compresslevel=9)
    return Path(dest)


def read_members(path: Path) -> list[tuple[str, bytes]]:
    """Every member of the archive ``path`` as (name, bytes), folders left out (a zip's
    folder entries are only names; :func:`write_archive` writes files)."""
    with zipfile.ZipFile(path) as z:
        return [(i.filename, z.read(i.filename)) for i in z.infolist() if not i.is_dir()]


def normalize(path: Path) -> Path:
    """Rewrite the archive ``path`` in place through :func:`write_archive` (by a temporary
    ``.part`` beside it, replaced at once); returns ``path``."""
    path = Path(path)
    part = path.with_name(path.name + ".part")
    write_archive(part, read_members(path))
    part.replace(path)
    return path
