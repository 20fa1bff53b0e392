"""Result objects: the arrays of the result file (docs/results.rst) by name, metrics,
``.save()`` (the ``.npz`` result file) and ``.plot()``.

Examples
--------
>>> import rmfac
>>> res = rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=300, attacks="none"))
>>> sorted(res.metrics)[:3]
['diverged_at', 'max_du', 'max_gamma_radius']
>>> res.diverged_at is None
True
"""
from __future__ import annotations

import json
import math
import os
import zipfile
import zlib

import numpy as np

from rmfac._checks import brief, check_positive, check_tail, is_integer, is_number, shape_text
from rmfac.defaults import DIVERGENCE_LIMIT, SETTLING_TOL, TAIL
from rmfac.errors import ResultFileError, ResultFileNotFoundError
from rmfac.files import write_atomic

__all__ = ["Result"]

PER_STEP = ("u", "y0", "xi", "xi_measured", "delta", "dos", "chi", "phi_hat", "reset",
            "chi_hat", "chi_tilde", "theta_hat", "d_hat", "delta_hat")
OBSERVER_ARRAYS = ("chi_hat", "chi_tilde", "theta_hat", "d_hat", "delta_hat")
MAX_META_BYTES = 1 << 28          # the largest ``meta`` entry Result.load decodes (256 MiB)


def divergence_step(y):
    """The first k with a non-finite entry of y(k) or one with |y| > 1e6, else None."""
    y = np.asarray(y)
    bad = ~np.all(np.isfinite(y) & (np.abs(y) <= DIVERGENCE_LIMIT), axis=tuple(range(1, y.ndim)))
    idx = np.flatnonzero(bad)
    return int(idx[0]) if idx.size else None


def mask_divergence(arrays: dict, k):
    """NaN from step k on in y and every per-step array (reset: False)."""
    if k is None:
        return
    for name, a in arrays.items():
        if name == "y" or name in PER_STEP:
            if a.dtype == bool:
                a[k:] = False
            else:
                a[k:] = np.nan


class Result:
    """One simulation run (what :func:`rmfac.simulate` returns and :meth:`Result.load` reads back).

    Parameters
    ----------
    arrays : dict of ndarray
        The arrays of docs/results.rst by name: ``y`` (T+1, N, n), ``u`` (T, N, m), ``xi``, ...
    meta : dict
        ``scenario`` (:meth:`rmfac.Scenario.to_dict`), ``source``, ``version``, ``engine``
        and ``diverged_at`` (a step or None).

    Attributes
    ----------
    arrays : dict of ndarray
        The arrays of docs/results.rst (``y``, ``u``, ``xi``, ...), also reachable
        as attributes (``res.y``).
    meta : dict
        The scenario as loaded, the package version, the engine and ``diverged_at``.

    Examples
    --------
    >>> import rmfac
    >>> res = rmfac.simulate(rmfac.paper_scenario("leaderless", steps=30))
    >>> res.y.shape, res.u.shape, res.xi.shape, res.steps, res.meta["engine"]
    ((31, 3, 2), (30, 3, 2), (30, 3, 2), 30, 'batch')
    >>> res.y is res.arrays["y"]
    True
    """

    def __init__(self, arrays: dict, meta: dict):
        self.arrays = arrays
        self.meta = meta

    def __getattr__(self, name):
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(f"Result has no array or attribute {name!r} (arrays: {sorted(arrays)})")

    def __repr__(self):
        T, N, n = self.arrays["xi"].shape
        return (f"<rmfac.Result scheme={self.meta['scenario']['controller']['scheme']!r} T={T} N={N} n={n} "
                f"engine={self.meta['engine']!r} diverged_at={self.diverged_at}>")

    @property
    def diverged_at(self):
        """The step k at which the run blew up (non-finite y or |y| > 1e6), or None.

        From that step on every per-step array holds NaN (``reset``: False).

        Examples
        --------
        >>> import rmfac
        >>> print(rmfac.simulate(rmfac.paper_scenario("leaderless", steps=30)).diverged_at)
        None
        """
        return self.meta["diverged_at"]

    @property
    def steps(self) -> int:
        """T, the number of steps (``u`` has T rows, ``y`` T + 1).

        Examples
        --------
        >>> import rmfac
        >>> rmfac.simulate(rmfac.paper_scenario("leaderless", steps=30)).steps
        30
        """
        return self.arrays["u"].shape[0]

    @property
    def leaderless(self) -> bool:
        """True for a run without a leader (there is no ``y0`` array).

        Examples
        --------
        >>> import rmfac
        >>> rmfac.simulate(rmfac.paper_scenario("leaderless", steps=30)).leaderless
        True
        """
        return "y0" not in self.arrays

    # ------------------------------------------------------------------ metrics
    def tracking_error(self):
        """The tracking error of every agent at every step.

        Returns
        -------
        ndarray, shape (T, N)
            ||y_i(k) - y0(k)|| with a leader, else the disagreement
            ||y_i(k) - mean_j y_j(k)|| (leaderless consensus), k = 0..T-1.

        Examples
        --------
        >>> import numpy as np, rmfac
        >>> res = rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=30))
        >>> e = res.tracking_error()
        >>> e.shape, bool(np.isclose(e[0, 0], np.hypot(1 - 5, 0.5 - 2)))   # y_0(0) = (1, 0.5), y0(0) = (5, 2)
        ((30, 6), True)
        """
        y = self.arrays["y"][:-1]
        with np.errstate(all="ignore"):         # huge or non-finite values: inf / NaN, no numpy warning
            ref = y.mean(axis=1, keepdims=True) if self.leaderless else self.arrays["y0"][:, None, :]
            return np.linalg.norm(y - ref, axis=-1)

    def metric_values(self, tail=TAIL, tol=SETTLING_TOL) -> dict:
        """Metrics of the run, computed from the stored arrays with NumPy.

        Parameters
        ----------
        tail : float in (0, 1]
            The tail is the last ``tail`` fraction of the steps
            (k >= floor(T (1 - tail))).
        tol : float
            Settling threshold on the largest tracking error over agents.

        Returns
        -------
        dict
            ``tail_max_xi``, ``tail_mean_xi``, ``tail_rms_xi`` (true ||xi_i||
            over the tail and all agents), the same for ||chi-tilde_i||
            (``*_chit``, NaN for the baselines) and for the tracking error
            (``*_tracking``), ``settling_step`` (first k after which the
            largest tracking error stays <= tol to the end, or None),
            ``diverged_at``, ``reset_count``, and over all steps and agents
            ``max_gamma_radius`` (spectral radius of gamma_i(k) = I - eta Phi
            Phi^T / (mu + ||Phi||^2), eq18), ``min_sigma_phi`` (smallest
            singular value of Phi_i(k)) and ``max_du`` (largest ||u_i(k) -
            u_i(k-1)||). Tail figures are NaN for a diverged run; the last three
            are NaN when ||Phi_i(k)||_F^2, gamma_i(k) or the input steps are not
            finite (for example a huge ``phi0`` whose square overflows), as in
            :func:`rmfac.simulate_batch`.

        Raises
        ------
        TypeError
            ``tail`` or ``tol`` is not a number.
        ValueError
            ``tail`` outside (0, 1], ``tol`` not a finite positive number.

        Examples
        --------
        >>> import numpy as np, rmfac
        >>> res = rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=100))
        >>> m = res.metric_values(tail=0.5)
        >>> m["diverged_at"], bool(np.isclose(m["tail_max_tracking"], res.tracking_error()[50:].max()))
        (None, True)
        """
        tail = check_tail(tail)
        tol = check_positive(tol, "tol")
        with np.errstate(all="ignore"):         # huge or non-finite values give inf / NaN, not numpy warnings
            return self._metric_values(tail, tol)

    def _metric_values(self, tail, tol):
        T = self.steps
        k0 = min(T - 1, int(np.floor(T * (1 - tail))))
        live = T if self.diverged_at is None else min(T, self.diverged_at)
        out = {}

        def tail_stats(name, values):
            v = values[k0:]
            out[f"tail_max_{name}"] = float(np.max(v))
            out[f"tail_mean_{name}"] = float(np.mean(v))
            out[f"tail_rms_{name}"] = float(np.sqrt(np.mean(v ** 2)))

        tail_stats("xi", np.linalg.norm(self.arrays["xi"], axis=-1))
        ct = self.arrays.get("chi_tilde")
        tail_stats("chit", np.full((T, 1), np.nan) if ct is None else np.linalg.norm(ct, axis=-1))
        te = self.tracking_error()
        tail_stats("tracking", te)
        worst = te.max(axis=1)
        above = np.flatnonzero(~(worst <= tol))
        settle = 0 if above.size == 0 else (int(above[-1]) + 1 if above[-1] + 1 < T else None)
        out["settling_step"] = None if self.diverged_at is not None else settle
        out["diverged_at"] = self.diverged_at
        out["reset_count"] = int(self.arrays["reset"].sum())
        c = self.meta["scenario"]["controller"]
        Ly = int(c.get("Ly", 0))
        m = self.arrays["u"].shape[-1]
        n = self.arrays["phi_hat"].shape[-2]
        phi = self.arrays["phi_hat"][:live, :, :, n * Ly:n * Ly + m]      # P = Phi_{Ly+1}, the block on du(k)
        eta = float(np.atleast_1d(c["eta"])[Ly])
        nan = float("nan")
        if live == 0:
            out.update(max_gamma_radius=nan, min_sigma_phi=nan, max_du=nan)
            return out
        # an estimate whose squares overflow (e.g. a huge phi0) or that is not finite makes these figures
        # NaN, as in the batched engine (which works with ||Phi||_F^2); NumPy's svd / eigvals would raise
        # LinAlgError on inf or NaN
        finite = bool(np.all(np.isfinite(np.sum(phi * phi, axis=(-2, -1)))))
        nrm = np.linalg.norm(phi, ord="fro" if c["matrix_norm"] == "fro" else 2, axis=(-2, -1)) \
            if finite else np.full(phi.shape[:-2], np.nan)
        gamma = np.eye(n) - eta * (phi @ np.swapaxes(phi, -1, -2)) / (c["mu"] + nrm ** 2)[..., None, None]
        out["max_gamma_radius"] = (float(np.max(np.abs(np.linalg.eigvals(gamma))))
                                   if finite and np.all(np.isfinite(gamma)) else nan)
        out["min_sigma_phi"] = float(np.min(np.linalg.svd(phi, compute_uv=False))) if finite else nan
        u = self.arrays["u"][:live]
        u_prev = np.concatenate([np.asarray(c["u_init"], dtype=float)[None], u[:-1]])
        du = float(np.max(np.linalg.norm(u - u_prev, axis=-1)))
        out["max_du"] = du if math.isfinite(du) else nan
        return out

    @property
    def metrics(self) -> dict:
        """:meth:`metric_values` with the default tail (20 %) and tolerance (0.2).

        Examples
        --------
        >>> import rmfac
        >>> res = rmfac.simulate(rmfac.paper_scenario("leaderless", steps=50))
        >>> res.metrics == res.metric_values(tail=0.2, tol=0.2), len(res.metrics)
        (True, 15)
        """
        return self.metric_values()

    # ------------------------------------------------------------------ files
    def save(self, path):
        """Write the ``.npz`` result file of docs/results.rst atomically (a temporary
        file in the same folder, renamed into place; nothing is left on failure).

        Parameters
        ----------
        path : str or os.PathLike
            The file to write (its folder must exist); an existing file is replaced.

        Returns
        -------
        str
            ``path``.

        Raises
        ------
        FileNotFoundError
            The folder does not exist.

        Examples
        --------
        >>> import os, tempfile, rmfac
        >>> res = rmfac.simulate(rmfac.paper_scenario("leaderless", steps=20))
        >>> path = res.save(os.path.join(tempfile.mkdtemp(), "run.npz"))
        >>> os.path.basename(path), os.path.getsize(path) > 0
        ('run.npz', True)
        """
        path = os.fspath(path)
        folder = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(folder):
            raise FileNotFoundError(f"{path}: folder {folder} does not exist")
        write_atomic(path, lambda fh: np.savez(fh, meta=np.array(json.dumps(self.meta)), **self.arrays))
        return path

    @classmethod
    def load(cls, path) -> "Result":
        """Read a result file written by :meth:`save`, checking it first.

        Nothing is decompressed before the names, the ``meta`` entry and every
        array's header (dtype and shape, against the sizes T, N, n, m of the
        meta's scenario) and size in the archive have been checked, so a
        doctored file cannot make it allocate more than the run it claims to
        hold; pickled (object) data is never loaded.

        Parameters
        ----------
        path : str or os.PathLike
            A ``.npz`` result file.

        Returns
        -------
        Result
            The same arrays and meta as the saved run.

        Raises
        ------
        ResultFileError
            The file cannot be read as a result file (not a zip archive, a truncated
            or damaged one, no or a foreign ``meta``, a missing, unexpected or
            mis-shaped array, an object array, ...): the message names the file and
            what is wrong. A missing file raises ``rmfac.errors.ResultFileNotFoundError``,
            a ResultFileError that is also a ``FileNotFoundError``.
        TypeError
            ``path`` is not a path.

        Examples
        --------
        >>> import os, tempfile, numpy as np, rmfac
        >>> res = rmfac.simulate(rmfac.paper_scenario("leaderless", steps=20))
        >>> back = Result.load(res.save(os.path.join(tempfile.mkdtemp(), "run.npz")))
        >>> bool(np.array_equal(back.y, res.y)), back.meta == res.meta
        (True, True)
        >>> Result.load(os.path.join(tempfile.mkdtemp(), "none.npz"))      # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        rmfac.errors.ResultFileNotFoundError: .../none.npz: no such file
        """
        arrays, meta = _read_result_file(path)
        return cls(arrays, meta)

    # ------------------------------------------------------------------ figures
    def plot(self, title=None):
        """Figures of the run (matplotlib; nothing is shown).

        Parameters
        ----------
        title : str, optional
            The start of every figure's title (default: the scheme's name).

        Returns
        -------
        dict of matplotlib.figure.Figure
            ``outputs`` (y_i against the leader or the consensus value),
            ``errors`` (||xi_i|| true and measured), ``attacks`` (DoS flags and
            the FDI's effect on xi) and, for the resilient scheme,
            ``estimation`` (chi-tilde).

        Examples
        --------
        >>> import matplotlib.pyplot as plt, rmfac
        >>> figs = rmfac.simulate(rmfac.paper_scenario("leaderless", steps=20)).plot(title="demo")
        >>> sorted(figs)
        ['attacks', 'errors', 'estimation', 'outputs']
        >>> for f in figs.values():
        ...     plt.close(f)
        """
        from rmfac.plot import figures as plotting

        with np.errstate(all="ignore"):         # NaN after a divergence: no numpy warnings
            return plotting.result_figures(self, title=title)


# ============================================================================ reading result files

_ZIP_ERRORS = (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, zlib.error, OSError, ValueError, KeyError,
               NotImplementedError, RuntimeError, OverflowError)
_METHOD_NAMES = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflated", zipfile.ZIP_BZIP2: "bzip2",
                 zipfile.ZIP_LZMA: "lzma"}


def _sniff(path):
    """Why a file that is not a zip archive is not a result file."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError as e:
        return f"cannot be read ({e.strerror or e})"
    if not head:
        return "is empty, not an .npz result file"
    if head.startswith(b"\x93NUMPY"):
        return "is a .npy file (one NumPy array), not an .npz result file"
    if head.startswith(b"PK\x03\x04"):
        return "is a truncated or damaged zip archive (an .npz result file cut short?)"
    try:
        head.decode("utf-8")
        text = b"\0" not in head
    except UnicodeDecodeError as e:
        text = e.start > len(head) - 4 and b"\0" not in head      # a character cut at the end of the sample
    if text:
        return "is a text file, not an .npz result file (written by rmfac simulate or Result.save)"
    return "is not an .npz result file (not a zip archive)"


def _read_header(zf, info):
    """(shape, fortran_order, dtype, data offset) of the .npy member ``info``: only its first bytes
    are decompressed."""
    with zf.open(info) as fp:
        version = np.lib.format.read_magic(fp)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(fp)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(fp)
        else:
            raise ValueError(f".npy format version {version[0]}.{version[1]} (expected 1.0 or 2.0)")
        return shape, fortran, dtype, fp.tell()


def _check_member(zf, info, name, shape, kind, path):
    """Check the header and the stored size of the array ``name`` against the expected ``shape``
    and dtype ``kind`` ("f": float64, "b": bool, "U": text) before anything is decompressed."""
    where = f"{path}: entry {name!r}"
    if info.flag_bits & 0x1:
        raise ResultFileError(f"{where} is encrypted", path)
    if info.compress_type not in _METHOD_NAMES:
        raise ResultFileError(f"{where} uses an unsupported zip compression method ({info.compress_type})", path)
    try:
        got, fortran, dtype, offset = _read_header(zf, info)
    except _ZIP_ERRORS as e:
        raise ResultFileError(f"{where}: not a NumPy array ({_why(e)})", path) from None
    if dtype.hasobject or dtype.fields is not None or dtype.subdtype is not None:
        raise ResultFileError(f"{where} holds Python objects or records (dtype {dtype}); a result file holds "
                              "numbers and one JSON text, and pickled data is never loaded", path)
    want = {"f": "float64", "b": "bool", "U": "text"}[kind]
    if dtype.kind != kind or (kind == "f" and dtype.itemsize != 8):
        raise ResultFileError(f"{where} has dtype {dtype}, expected {want}", path)
    if tuple(got) != tuple(shape):
        raise ResultFileError(f"{where} has shape {shape_text(got)}, expected {shape_text(shape)}"
                              + (" (one JSON text)" if name == "meta" else " (from T, N, n, m and the "
                                                                          "estimator of the meta's scenario)"), path)
    nbytes = math.prod(int(s) for s in got) * dtype.itemsize
    if kind == "U" and nbytes > MAX_META_BYTES:
        raise ResultFileError(f"{where} declares {nbytes} bytes of text (at most {MAX_META_BYTES} are read)", path)
    if info.file_size != offset + nbytes:
        raise ResultFileError(f"{where} is {info.file_size} bytes once decompressed, its header declares "
                              f"{offset + nbytes} (a damaged or doctored file)", path)
    return dtype


def _why(e):
    text = (str(e).strip().splitlines() or [""])[0]
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def _read_member(zf, info, name, path):
    try:
        with zf.open(info) as fp:
            return np.lib.format.read_array(fp, allow_pickle=False)
    except _ZIP_ERRORS as e:
        raise ResultFileError(f"{path}: entry {name!r} cannot be read, the file is damaged ({_why(e)})",
                              path) from None


def _matrix_shape(value, key, path):
    """The (rows, columns) of a non-empty rectangular list of lists of numbers in the meta."""
    ok = (isinstance(value, list) and value and all(isinstance(r, list) for r in value)
          and len({len(r) for r in value}) == 1 and value[0]
          and all(is_number(x) for r in value for x in r))
    if not ok:
        raise ResultFileError(f"{path}: meta {key}: expected a non-empty matrix of numbers (a list of equal "
                              f"rows), got {brief(value)}", path)
    return len(value), len(value[0])


def _meta_sizes(meta, path):
    """Check the meta's keys and types (what :meth:`Result.save` writes) and return the expected
    arrays {name: (shape, dtype kind)}."""
    def bad(what):
        return ResultFileError(f"{path}: meta {what} (not an rmfac result file, or a damaged one)", path)

    if not isinstance(meta, dict):
        kind = {list: "an array", str: "a string", bool: "a boolean", int: "a number", float: "a number",
                type(None): "null"}.get(type(meta), type(meta).__name__)
        raise bad(f"is {kind}, expected a JSON object with scenario, source, version, engine and diverged_at")
    missing = [k for k in ("scenario", "source", "version", "engine", "diverged_at") if k not in meta]
    if missing:
        raise bad(f"has no {', '.join(repr(k) for k in missing)}")
    for key, types, what in (("source", (str, type(None)), "a file name or null"),
                             ("version", (str,), "a version string"), ("engine", (str,), "an engine name"),
                             ("scenario", (dict,), "a scenario table")):
        if not isinstance(meta[key], types):
            raise bad(f"{key}: expected {what}, got {brief(meta[key])}")
    sc = meta["scenario"]
    T = sc.get("steps")
    if not is_integer(T) or T < 1:
        raise bad(f"scenario.steps: expected a positive integer, got {brief(T)}")
    c = sc.get("controller")
    if not isinstance(c, dict):
        raise bad(f"scenario.controller: expected a table, got {brief(c)}")
    for key in ("scheme", "matrix_norm"):
        if not isinstance(c.get(key), str):
            raise bad(f"scenario.controller.{key}: expected a string, got {brief(c.get(key))}")
    if not is_number(c.get("mu")):
        raise bad(f"scenario.controller.mu: expected a number, got {brief(c.get('mu'))}")
    n, L = _matrix_shape(c.get("phi0"), "scenario.controller.phi0", path)
    N, m = _matrix_shape(c.get("u_init"), "scenario.controller.u_init", path)
    Ly, Lu = c.get("Ly", 0), c.get("Lu", 1)
    if not (is_integer(Ly) and is_integer(Lu) and Ly >= 0 and Lu >= 1):
        raise bad(f"scenario.controller.Ly, Lu: expected integers >= 0 and >= 1, got {brief(Ly)}, {brief(Lu)}")
    if n * Ly + m * Lu != L:
        raise bad(f"scenario.controller.phi0: {n} x {L}, expected n x (n Ly + m Lu) = {n} x {n * Ly + m * Lu}")
    eta = c.get("eta")
    etas = eta if isinstance(eta, list) else [eta]
    if not (etas and all(is_number(x) for x in etas) and len(etas) in (1, Ly + Lu)):
        what = "a number" if Ly + Lu == 1 else f"a number or {Ly + Lu} numbers"
        raise bad(f"scenario.controller.eta: expected {what}, got {brief(eta)}")
    d = meta["diverged_at"]
    if d is not None and not (is_integer(d) and 0 <= d <= T):
        raise bad(f"diverged_at: expected null or a step 0..{T}, got {brief(d)}")
    step = (T, N, n)
    want = {"y": ((T + 1, N, n), "f"), "u": ((T, N, m), "f"), "phi_hat": ((T, N, n, L), "f"),
            "reset": ((T, N), "b")}
    for name in ("xi", "xi_measured", "delta", "dos", "chi"):
        want[name] = (step, "f")
    if "leader" in sc:
        want["y0"] = ((T, n), "f")
    if c["scheme"] == "resilient":
        for name in OBSERVER_ARRAYS:
            want[name] = (step, "f")
    return want


def _read_result_file(path):
    """(arrays, meta) of a result file, every check of :meth:`Result.load` done first."""
    try:
        path = os.fsdecode(os.fspath(path))
    except TypeError:
        raise TypeError(f"path: got {brief(path)}, expected a file path (str or os.PathLike)") from None
    if not os.path.exists(path):
        raise ResultFileNotFoundError(f"{path}: no such file", path)
    if os.path.isdir(path):
        raise ResultFileError(f"{path}: is a folder, not a result file", path)
    try:
        zf = zipfile.ZipFile(path)
    except OSError as e:
        raise ResultFileError(f"{path}: cannot be read ({e.strerror or e})", path) from None
    except _ZIP_ERRORS:
        raise ResultFileError(f"{path}: {_sniff(path)}", path) from None
    with zf:
        infos = zf.infolist()
        names = [i.filename for i in infos]
        if len(set(names)) != len(names):
            dup = next(x for x in names if names.count(x) > 1)
            raise ResultFileError(f"{path}: entry {dup!r} appears twice in the archive (a doctored file)", path)
        entries = {}
        for info in infos:
            if not info.filename.endswith(".npy") or "/" in info.filename or info.is_dir():
                raise ResultFileError(f"{path}: unexpected entry {info.filename!r} in the archive (an .npz result "
                                      "file holds meta.npy and the arrays' .npy files)", path)
            entries[info.filename[:-4]] = info
        if "meta" not in entries:
            raise ResultFileError(f"{path}: no 'meta' entry (not a result file written by rmfac simulate or "
                                  "Result.save)", path)
        _check_member(zf, entries["meta"], "meta", (), "U", path)
        raw = _read_member(zf, entries["meta"], "meta", path)
        try:
            meta = json.loads(str(raw[()]))
        except (ValueError, RecursionError) as e:
            raise ResultFileError(f"{path}: meta is not JSON ({_why(e)})", path) from None
        want = _meta_sizes(meta, path)
        missing = [k for k in want if k not in entries]
        if missing:
            raise ResultFileError(f"{path}: no array {', '.join(repr(k) for k in missing)} (a result file of this "
                                  f"scenario holds {', '.join(want)})", path)
        extra = [k for k in entries if k != "meta" and k not in want]
        if extra:
            raise ResultFileError(f"{path}: unexpected array {', '.join(repr(k) for k in extra)} (a result file of "
                                  f"this scenario holds {', '.join(want)})", path)
        for name, (shape, kind) in want.items():
            _check_member(zf, entries[name], name, shape, kind, path)
        arrays = {}
        for name in entries:                    # in the file's order
            if name != "meta":
                a = _read_member(zf, entries[name], name, path)
                arrays[name] = a.astype(np.float64 if want[name][1] == "f" else np.bool_, copy=False)
    return arrays, meta

