"""Simulation results: named columns over time, written as CSV with time first.

Files are written safely (:func:`~.output.write_atomic`): into a temporary file next to the
target, flushed to disk, then renamed over the target, so a reader only ever sees the old file
or the complete new one, and two writers never mix (the last rename wins); a device, FIFO or
socket is written through in place, never replaced. Results of a run that did not reach its
stop time go to ``<stem>.partial.csv`` (:func:`partial_path`), never over a complete result.
"""

from __future__ import annotations

import csv
import warnings
from pathlib import Path

import numpy as np

from quadtrack.contract.errors import UsageError

from .output import is_stream, write_atomic


class Results:
    """Recorded signals. ``names[0]`` is ``time``; ``data`` is (samples, len(names)).

    ``results["rho"]`` gives one column as a 1-D array.
    """

    def __init__(self, names, data, *, meta=None):
        if isinstance(names, str):  # one name's letters are not the columns
            raise UsageError(f"Results: names must be a list of column names, not the str "
                             f"{names!r}")
        self.names = tuple(names)
        bad = next((n for n in self.names if not isinstance(n, str) or not n), None)
        if bad is not None or not self.names:
            raise UsageError(f"Results: every column needs a name (a non-empty str), got "
                             f"{bad!r}" if self.names else "Results: no column names")
        if len(set(self.names)) != len(self.names):
            twice = next(n for n in self.names if self.names.count(n) > 1)
            raise UsageError(f"Results: the column name {twice!r} appears twice")
        self.data = np.asarray(data, dtype=float)
        if self.data.size == 0:  # no samples: an empty record of these columns
            self.data = self.data.reshape(0, len(self.names))
        if self.data.ndim != 2 or self.data.shape[1] != len(self.names):
            raise UsageError(f"Results: {len(self.names)} names for data of shape "
                             f"{self.data.shape} (expected (samples, {len(self.names)}))")
        self.meta = dict(meta or {})
        self._index = {n: i for i, n in enumerate(self.names)}

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, self._index[name]]

    def __contains__(self, name: str) -> bool:
        return name in self._index

    def __len__(self) -> int:
        return self.data.shape[0]

    @property
    def time(self) -> np.ndarray:
        """The recorded times (s), shape (samples,)."""
        return self.data[:, 0]

    def to_pandas(self):
        """A pandas DataFrame with one column per name (``time`` first, in s; the other
        signals in their units, docs/interfaces.md); :attr:`meta` as its ``attrs``."""
        import pandas as pd

        frame = pd.DataFrame(self.data, columns=list(self.names))
        frame.attrs.update(self.meta)
        return frame

    def to_structured(self) -> np.ndarray:
        """A numpy structured array of float64 fields named as the columns (``time`` first),
        shape (samples,): the form fmpy's ``simulate_fmu`` returns."""
        out = np.empty(len(self), dtype=[(n, np.float64) for n in self.names])
        for i, n in enumerate(self.names):
            out[n] = self.data[:, i]
        return out

    def _write_rows(self, f) -> None:
        """The CSV text into the open text file ``f``: a header of names, then one row per
        sample (shortest exact repr), in blocks so that no second copy of a large record
        is built in memory."""
        w = csv.writer(f)
        w.writerow(self.names)
        for i in range(0, len(self.data), 4096):
            w.writerows(self.data[i:i + 4096].tolist())

    def write_csv(self, path) -> Path:
        """Write to ``path`` atomically (see :func:`write_atomic`); OSError if that fails, in
        which case an existing file at ``path`` is unchanged."""
        path = Path(path)
        if not is_stream(path):
            path.parent.mkdir(parents=True, exist_ok=True)
        return write_atomic(path, self._write_rows)

    @classmethod
    def read_csv(cls, path) -> Results:
        """Read a file written by :meth:`write_csv`; ``meta["partial"]`` tells whether it is
        the result of a run that stopped early (its name ends in ``.partial.csv``)."""
        path = Path(path)
        try:
            with path.open(encoding="utf-8") as f:
                names = [n.strip().strip('"') for n in next(csv.reader(f), [])]
        except (UnicodeDecodeError, csv.Error):
            names = []
        if not names or names[0] != "time" or len(names) < 2:
            raise UsageError(f"{path} is not a results file: its first line must name the "
                             f"columns, 'time' first (found {names[:3] or 'nothing'})")
        try:
            # numpy's own parser: floats only (4_9 and 0x10 refused, as parse_number does)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # a header without rows
                data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, encoding="utf-8")
        except ValueError as exc:
            raise UsageError(f"{path} is not a results file: {exc}") from None
        if data.size == 0:
            data = data.reshape(0, len(names))
        if data.shape[1] != len(names):
            raise UsageError(f"{path} is not a results file: {data.shape[1]} values a row for "
                             f"{len(names)} columns")
        return cls(names, data, meta={"partial": str(path).endswith(PARTIAL_SUFFIX)})


PARTIAL_SUFFIX = ".partial.csv"


def partial_path(path) -> Path:
    """Where the results of a run that stopped early go: ``out/r.csv`` -> ``out/r.partial.csv``
    (next to the complete result, which is never overwritten by a partial one). A stream
    (``/dev/null``, a FIFO, a socket: :func:`~.output.is_stream`) takes its partial results
    itself: there is no file beside it to put them in (``/dev/null.partial.csv`` would be a
    new file in /dev)."""
    path = Path(path)
    if is_stream(path):
        return path
    return path.with_name(path.stem + PARTIAL_SUFFIX if path.suffix == ".csv"
                          else path.name + PARTIAL_SUFFIX)
