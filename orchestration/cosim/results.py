"""Simulation results: named columns over time, written as CSV with time first.

Files are written safely (:func:`~.output.write_atomic`): into a temporary file next to the
target, flushed to disk, then renamed over the target, so a reader only ever sees the old file
or the complete new one, and two writers never mix (the last rename wins); a device, FIFO or
socket is written through in place, never replaced. Results of a run that did not reach its
stop time go to ``<stem>.partial.csv`` (:func:`partial_path`), never over a complete result.
"""

from __future__ import annotations

import csv
import difflib
import html
import json
import math
import warnings
from pathlib import Path

import numpy as np

from quadtrack.contract.errors import UsageError

from .output import is_stream, write_atomic, write_text

#: The keys of ``Results.meta`` that say what made a run (:func:`quadtrack.simulate` sets
#: them); results that carry them keep them beside their CSV file (:func:`meta_path`).
RUN_KEYS = ("system", "source", "parameters", "start_values", "start_time", "stop_time",
            "step", "output_interval", "mode", "stepper", "versions")


#: The signals a repr shows first: what tells whether the tracking worked.
HEADLINE = ("rho", "x", "y", "z", "phi", "theta", "psi", "U1", "U2", "U3", "U4")


def close_names(name: str, names, n: int = 3) -> list[str]:
    """The ``n`` names of ``names`` closest to ``name`` (difflib's ratio, case ignored)."""
    lowered = {str(x).lower(): x for x in names}
    return [lowered[m] for m in difflib.get_close_matches(str(name).lower(), lowered, n=n,
                                                          cutoff=0.6)]


def did_you_mean(name: str, names) -> str:
    """``" (did you mean 'rho'?)"`` for the names close to ``name``, or ``""``: the one
    wording of every unknown name, in the CLI and the API."""
    near = close_names(name, names)
    return f" (did you mean {' or '.join(repr(x) for x in near)}?)" if near else ""


class UnknownSignal(UsageError, KeyError):
    """A column that the results do not hold: a KeyError (``res["rhoo"]`` as with a dict or a
    DataFrame) that names the nearest columns."""

    def __str__(self) -> str:  # KeyError's own str() would quote the whole sentence
        return str(self.args[0]) if self.args else ""


class Results:
    """Recorded signals. ``names[0]`` is ``time``; ``data`` is (samples, len(names)).

    ``results["rho"]`` gives one column as a 1-D array (an unknown name: :class:`UnknownSignal`,
    a KeyError naming the nearest); ``meta`` what made the run (:data:`RUN_KEYS`) and each
    column's unit (``meta["units"]``).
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
        try:
            return self.data[:, self._index[name]]
        except (KeyError, TypeError):
            raise UnknownSignal(f"no signal {name!r} in these results"
                                f"{did_you_mean(name, self.names)}; {len(self.names)} "
                                f"columns: {', '.join(self.names[:8])}"
                                f"{', ...' if len(self.names) > 8 else ''}") from None

    def select(self, signals) -> Results:
        """These columns only (``time`` first, always kept), the same meta; UnknownSignal for
        a name the results do not hold."""
        names = ["time"] + [n for n in dict.fromkeys(signals) if n != "time"]
        cols = [self[n] for n in names]
        return Results(names, np.column_stack(cols) if cols else self.data[:, :1],
                       meta=self.meta)

    @classmethod
    def from_pandas(cls, frame) -> Results:
        """Results from a DataFrame with a ``time`` column (s), e.g. one of
        :meth:`to_pandas` or ``pandas.read_csv`` of a result file; its ``attrs`` become the
        meta. UsageError without a time column or with a column that is not numeric."""
        names = [str(c) for c in frame.columns]
        if "time" not in names:
            raise UsageError("a DataFrame of results needs a 'time' column (s)"
                             f"{did_you_mean('time', names)}; it has "
                             f"{', '.join(names[:6]) or 'none'}")
        order = ["time"] + [n for n in names if n != "time"]
        try:
            data = frame[order].to_numpy(dtype=float)
        except (TypeError, ValueError) as exc:
            raise UsageError(f"a DataFrame of results holds numbers only: {exc}") from None
        return cls(order, data, meta=dict(getattr(frame, "attrs", {}) or {}))

    def _lines(self) -> list[tuple[str, str]]:
        """(what, value) pairs of the text and HTML reprs: the system, what made the run,
        the grid."""
        m, rows = self.meta, []
        system = m.get("source") or m.get("system") or m.get("scenario")
        if system:
            rows.append(("system", str(system)))
        if m.get("parameters"):
            rows.append(("parameter sets", ", ".join(map(str, m["parameters"]))))
        if m.get("start_values"):
            rows.append(("start values", ", ".join(f"{k} = {v:g}" if isinstance(v, float)
                                                   else f"{k} = {v}"
                                                   for k, v in m["start_values"].items())))
        if len(self):
            t = self.time
            grid = f"{t[0]:g} … {t[-1]:g} s, {len(self)} rows"
            if len(self) > 1:
                grid += f" every {float(t[1] - t[0]):.6g} s"
            if m.get("step"):
                grid += f", step {m['step']:g} s"
            rows.append(("grid", grid))
        else:
            rows.append(("grid", "no rows"))
        engine = ", ".join(str(m[k]) for k in ("mode", "stepper") if m.get(k))
        if engine:
            rows.append(("engine", engine))
        if m.get("partial"):
            rows.append(("partial", "the run stopped before its stop time"))
        return rows

    def _shown_first(self) -> list[str]:
        """The signals, those of the headline (the distance, the position, the attitude, the
        inputs) first, each in recording order otherwise."""
        rank = {v: i for i, v in enumerate(HEADLINE)}
        return sorted(self.names[1:], key=lambda n: rank.get(n.rsplit(".", 1)[-1], len(rank)))

    def _stats(self, limit: int = 12) -> list[tuple[str, str, float, float, float]]:
        """(name, unit, first, last, min..max as (min, max)) of the first ``limit`` signals."""
        units = self.meta.get("units") or {}
        out = []
        for n in self._shown_first()[:limit]:
            col = self[n]
            if not len(col):
                continue
            finite = col[np.isfinite(col)]
            lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (
                math.nan, math.nan)
            out.append((n, units.get(n, ""), float(col[0]), float(col[-1]), (lo, hi)))
        return out

    def __repr__(self) -> str:
        head = f"<Results: {len(self.names) - 1} signals over time>"
        lines = [head] + [f"  {what}: {value}" for what, value in self._lines()]
        stats = self._stats()
        if stats:
            width = max(len(n) for n, *_ in stats)
            lines.append(f"  {'signal'.ljust(width)}  {'first':>11} {'last':>11} "
                         f"{'min':>11} {'max':>11}  unit")
            lines += [f"  {n.ljust(width)}  {a:11.5g} {b:11.5g} {lo:11.5g} {hi:11.5g}  {u}"
                      for n, u, a, b, (lo, hi) in stats]
        rest = self._shown_first()[len(stats):]
        if rest:
            lines.append(f"  ... and {len(rest)} more: {', '.join(rest[:10])}"
                         f"{', ...' if len(rest) > 10 else ''}")
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        """A notebook's view: what made the run, then each signal's first, last, min and
        max with its unit (escaped: names and paths are the user's)."""
        e = html.escape
        parts = [f"<div><strong>Results</strong>: {len(self.names) - 1} signals over time",
                 "<table>"]
        parts += [f"<tr><th style='text-align:left'>{e(w)}</th><td style='text-align:left'>"
                  f"{e(v)}</td></tr>" for w, v in self._lines()]
        parts.append("</table><table><tr><th>signal</th><th>first</th><th>last</th>"
                     "<th>min</th><th>max</th><th>unit</th></tr>")
        parts += [f"<tr><td>{e(n)}</td><td>{a:.5g}</td><td>{b:.5g}</td><td>{lo:.5g}</td>"
                  f"<td>{hi:.5g}</td><td>{e(u)}</td></tr>"
                  for n, u, a, b, (lo, hi) in self._stats()]
        parts.append("</table>")
        rest = self._shown_first()[len(self._stats()):]
        if rest:
            parts.append(f"<p>... and {len(rest)} more: {e(', '.join(rest))}</p>")
        parts.append("</div>")
        return "".join(parts)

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

    def write_csv(self, path, *, meta: bool | None = None) -> Path:
        """Write to ``path`` atomically (see :func:`write_atomic`); OSError if that fails, in
        which case an existing file at ``path`` is unchanged. With ``meta`` (default: when
        the results say what made them, :data:`RUN_KEYS`) the meta also goes to
        :func:`meta_path` beside it as JSON, which :meth:`read_csv` reads back; the CSV stays
        plain (pandas, fmpy and spreadsheets read it as before)."""
        path = Path(path)
        if not is_stream(path):
            path.parent.mkdir(parents=True, exist_ok=True)
        written = write_atomic(path, self._write_rows)
        if meta is None:
            meta = "stop_time" in self.meta
        if meta and not is_stream(path):
            write_text(meta_path(path), json.dumps(_jsonable(self.meta), indent=1,
                                                   sort_keys=True) + "\n")
        return written

    @classmethod
    def read_csv(cls, path) -> Results:
        """Read a file written by :meth:`write_csv`, with the meta beside it when there is
        one not older than the file (:func:`meta_path`); ``meta["partial"]`` tells whether it
        is the result of a run that stopped early (its name ends in ``.partial.csv``).
        UsageError for a file that is not a results file."""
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
        meta = {}
        side = meta_path(path)
        # written after its CSV: a CSV written again since (by the CLI, say) is another run
        if side.is_file() and side.stat().st_mtime_ns >= path.stat().st_mtime_ns:
            try:
                meta = json.loads(side.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError, ValueError) as exc:
                raise UsageError(f"{side}: not the meta of a result file ({exc})") from None
        meta["partial"] = str(path).endswith(PARTIAL_SUFFIX)
        return cls(names, data, meta=meta)


def _jsonable(value):
    """``value`` with paths and numpy numbers made JSON types (meta is the user's too)."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, str | int | float | bool) or value is None:
        return value
    return str(value)


def meta_path(path) -> Path:
    """Where the meta of the result file ``path`` goes: ``r.csv`` -> ``r.meta.json``."""
    path = Path(path)
    stem = path.name.removesuffix(".csv") if path.suffix == ".csv" else path.name
    return path.with_name(f"{stem}.meta.json")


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
