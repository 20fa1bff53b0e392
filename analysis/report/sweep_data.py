"""Reading a sweep file for the report: the CSV written by ``rmfac sweep`` and the JSON beside it.

The sweep CSV has a header row and one row per grid point: ``point``, one column per swept gain
(among eta, rho, lambda, mu, l1..l8), then the columns of :data:`REQUIRED_COLUMNS` after ``point``
(the contract is defined once, in :mod:`rmfac.analysis.sweeps`). Empty cells are NaN; ``inf`` is allowed.

Examples
--------
>>> import os, tempfile
>>> from rmfac.analysis.report.sweep_data import REQUIRED_COLUMNS, read_sweep
>>> p = os.path.join(tempfile.mkdtemp(), "s.csv")
>>> with open(p, "w") as fh:
...     _ = fh.write(",".join(["point", "mu"] + list(REQUIRED_COLUMNS[1:])) + "\\n")
...     _ = fh.write("0,1.0,0,1,1,1,0.5,1,0.1,inf,0.3,0.2,0.4,0.1,0.3,,0\\n")
>>> s = read_sweep(p)
>>> s.gains, float(s.columns["bound_estimate"][0]), s.settings is None
(['mu'], inf, True)
"""
from __future__ import annotations

import csv
import json
import math
import os

import numpy as np
from rmfac.analysis.sweeps import COLUMNS, GAINS, SWEEP_PASS

__all__ = ["Sweep", "read_sweep", "REQUIRED_COLUMNS", "N_BEST"]


GAIN_NAMES = GAINS
REQUIRED_COLUMNS = ("point",) + COLUMNS

# every row has these (a sweep check's column is empty where the check does not apply to the scheme)
_INT_COLUMNS = ("point", "seeds", SWEEP_PASS)

#: the number of best points listed
N_BEST = 10


class Sweep:
    """A sweep file read by :func:`read_sweep`.

    Attributes
    ----------
    path : str
        The CSV file.
    gains : list of str
        The swept gains, in column order.
    columns : dict of str to ndarray
        Every column by name (floats; NaN for empty cells).
    settings : dict or None
        ``settings`` of the JSON file beside the CSV (None when missing or unreadable).
    settings_note : str
        Why the settings are unknown ("" when they are known).
    """

    def __init__(self, path, gains, columns, settings, settings_note):
        self.path = path
        self.gains = gains
        self.columns = columns
        self.settings = settings
        self.settings_note = settings_note

    @property
    def n_points(self):
        return len(self.columns["point"])

    def gain_values(self, name):
        """The sorted distinct values of one gain."""
        return np.unique(self.columns[name])

    @property
    def diverged(self):
        """Boolean mask: some seed diverged at the point."""
        d = self.columns["diverged"]
        return ~(d == 0)  # NaN counts as diverged

    @property
    def passes(self):
        """Boolean mask: the point passes the sweep checks (:data:`rmfac.analysis.verdicts.SWEEP_PASS`)."""
        return self.columns[SWEEP_PASS] == 1

    def best(self, n=N_BEST):
        """Row indices of the ``n`` non-diverged points with the smallest finite tail_mean_xi."""
        v = self.columns["tail_mean_xi"]
        ok = np.flatnonzero(~self.diverged & np.isfinite(v))
        return ok[np.argsort(v[ok], kind="stable")][:n]

    def edges_of(self, row):
        """The swept gains (with more than 2 values) where grid point ``row`` lies on the edge of the grid:
        a list of (gain, "min" or "max", value)."""
        out = []
        for g in self.gains:
            vals = self.gain_values(g)
            v = self.columns[g][row]
            if vals.size > 2 and v in (vals[0], vals[-1]):
                out.append((g, "min" if v == vals[0] else "max", float(v)))
        return out


def _parse(text, path, line, col):
    t = text.strip()
    if t == "" or t.lower() in ("nan", "none", "null"):
        return math.nan
    try:
        return float(t)
    except ValueError:
        raise ValueError(f"{path}: line {line}, column {col!r}: {text!r} is not a number") from None


def read_sweep(sweep_csv):
    """Read a sweep CSV and the settings of the JSON file beside it.

    Parameters
    ----------
    sweep_csv : str or path-like
        ``SWEEP.csv``; ``SWEEP.json`` beside it is optional.

    Returns
    -------
    Sweep

    Raises
    ------
    ValueError
        Naming the file: missing file, not a sweep CSV, missing columns, bad values.
    """
    path = os.fspath(sweep_csv)
    if not os.path.isfile(path):
        raise ValueError(f"{path}: no such file")
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except UnicodeDecodeError:
        hint = " (a result file: draw it with `rmfac plot`)" if path.endswith(".npz") else ""
        raise ValueError(f"{path}: not a sweep CSV: not UTF-8 text{hint}; expected the CSV written by rmfac sweep") \
            from None
    except csv.Error as e:
        raise ValueError(f"{path}: not a sweep CSV ({e})") from None
    if not rows or not rows[0]:
        raise ValueError(f"{path}: not a sweep CSV (empty file; expected a header row starting with 'point')")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        old = " (a sweep file of an older rmfac, with a 'certified' column: run rmfac sweep again)" \
            if "certified" in header else ""
        raise ValueError(f"{path}: not a sweep CSV: missing column(s) {', '.join(missing)}{old}")
    gains = [h for h in header if h in GAIN_NAMES]
    if not gains:
        raise ValueError(f"{path}: not a sweep CSV: missing gain column(s) (expected one or more of "
                         f"{', '.join(GAIN_NAMES)})")
    if len(set(header)) != len(header):
        dup = sorted({h for h in header if header.count(h) > 1})
        raise ValueError(f"{path}: duplicate column(s) {', '.join(dup)}")
    body = [r for r in rows[1:] if any(c.strip() for c in r)]
    if not body:
        raise ValueError(f"{path}: no grid points (only a header row)")
    wanted = [c for c in header if c in REQUIRED_COLUMNS or c in gains]
    idx = {c: header.index(c) for c in wanted}
    columns = {c: np.empty(len(body)) for c in wanted}
    for k, r in enumerate(body):
        if len(r) != len(header):
            raise ValueError(f"{path}: line {k + 2}: {len(r)} fields, expected {len(header)}")
        for c in wanted:
            columns[c][k] = _parse(r[idx[c]], path, k + 2, c)
    for c in _INT_COLUMNS + tuple(gains):
        bad = np.flatnonzero(~np.isfinite(columns[c]))
        if bad.size:
            raise ValueError(f"{path}: line {bad[0] + 2}, column {c!r}: expected a number, got an empty cell or inf")
    settings, note = _read_settings(os.path.splitext(path)[0] + ".json")
    return Sweep(path, gains, columns, settings, note)


#: the settings of a sweep JSON file: name -> (check, what is expected); unknown names are ignored
_SETTINGS = {
    "scenario": (lambda v: isinstance(v, dict), "a table (the scenario as run)"),
    "scenario_file": (lambda v: v is None or isinstance(v, str), "a file name (recorded only, never read)"),
    "grid": (lambda v: isinstance(v, dict) and all(isinstance(k, str) and isinstance(x, list) and all(
        isinstance(e, (int, float)) and not isinstance(e, bool) for e in x) for k, x in v.items()),
        "gain name -> list of numbers"),
    "seeds": (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0, "a whole number >= 0"),
    "margin": (lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and 0 <= v < 1, "a number in [0, 1)"),
    "dos_mean_on": (lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and v >= 1, "a number >= 1"),
    "dos_mean_off": (lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and v >= 1, "a number >= 1"),
    "version": (lambda v: isinstance(v, str), "a version string"),
    "elapsed_s": (lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and v >= 0, "seconds >= 0"),
    "checks": (lambda v: isinstance(v, dict) and all(isinstance(x, str) for x in v.values()),
               "check key -> 'applies' or 'does not apply: why'"),
}
#: a sweep JSON is rows and settings: far below this; anything larger is not read
MAX_JSON_BYTES = 256 * 2 ** 20


def _read_settings(json_path):
    """(settings or None, note). Only a regular file of at most MAX_JSON_BYTES is read; every known
    setting is checked (a bad one: the settings are ignored, and the note says which and why)."""
    name = os.path.basename(json_path)
    if not os.path.isfile(json_path):
        return None, f"{name} not found beside the CSV"
    if os.path.getsize(json_path) > MAX_JSON_BYTES:
        return None, f"{name} is larger than {MAX_JSON_BYTES // 2 ** 20} MiB: not read"
    try:
        with open(json_path, encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, ValueError, RecursionError) as e:
        return None, f"{name} could not be read ({str(e)[:200]})"
    s = data.get("settings") if isinstance(data, dict) else None
    if not isinstance(s, dict):
        return None, f"{name} has no 'settings' object"
    for key, (ok, expected) in _SETTINGS.items():
        if key in s and not ok(s[key]):
            shown = json.dumps(s[key])[:80]
            return None, f"{name}: settings.{key} = {shown}: expected {expected}; the settings are ignored"
    return s, ""
