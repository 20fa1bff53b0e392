"""Result objects: the arrays of the result file (README: result files) by name, metrics,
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
import os

import numpy as np

from .files import write_atomic

PER_STEP = ("u", "y0", "xi", "xi_measured", "delta", "dos", "chi", "phi_hat", "reset",
            "chi_hat", "chi_tilde", "theta_hat", "d_hat", "delta_hat")
OBSERVER_ARRAYS = ("chi_hat", "chi_tilde", "theta_hat", "d_hat", "delta_hat")
DIVERGENCE_LIMIT = 1e6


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
    """One simulation run (what :func:`rmfac.simulate` returns and :meth:`load` reads back).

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
        ref = y.mean(axis=1, keepdims=True) if self.leaderless else self.arrays["y0"][:, None, :]
        return np.linalg.norm(y - ref, axis=-1)

    def metric_values(self, tail=0.2, tol=0.2) -> dict:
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
            u_i(k-1)||). Tail figures are NaN for a diverged run.

        Raises
        ------
        ValueError
            ``tail`` outside (0, 1].

        Examples
        --------
        >>> import numpy as np, rmfac
        >>> res = rmfac.simulate(rmfac.paper_scenario("leader-follower", steps=100))
        >>> m = res.metric_values(tail=0.5)
        >>> m["diverged_at"], bool(np.isclose(m["tail_max_tracking"], res.tracking_error()[50:].max()))
        (None, True)
        """
        if not 0 < tail <= 1:
            raise ValueError(f"tail: got {tail!r}, expected a fraction in (0, 1]")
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
        if live == 0:
            out.update(max_gamma_radius=float("nan"), min_sigma_phi=float("nan"), max_du=float("nan"))
            return out
        nrm = np.linalg.norm(phi, ord="fro" if c["matrix_norm"] == "fro" else 2, axis=(-2, -1))
        gamma = np.eye(n) - eta * (phi @ np.swapaxes(phi, -1, -2)) / (c["mu"] + nrm ** 2)[..., None, None]
        out["max_gamma_radius"] = float(np.max(np.abs(np.linalg.eigvals(gamma))))
        out["min_sigma_phi"] = float(np.min(np.linalg.svd(phi, compute_uv=False)))
        u = self.arrays["u"][:live]
        u_prev = np.concatenate([np.asarray(c["u_init"], dtype=float)[None], u[:-1]])
        out["max_du"] = float(np.max(np.linalg.norm(u - u_prev, axis=-1)))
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
        """Read a result file written by :meth:`save`.

        Parameters
        ----------
        path : str or os.PathLike
            A ``.npz`` result file.

        Returns
        -------
        Result
            The same arrays and meta as the saved run.

        Examples
        --------
        >>> import os, tempfile, numpy as np, rmfac
        >>> res = rmfac.simulate(rmfac.paper_scenario("leaderless", steps=20))
        >>> back = Result.load(res.save(os.path.join(tempfile.mkdtemp(), "run.npz")))
        >>> bool(np.array_equal(back.y, res.y)), back.meta == res.meta
        (True, True)
        """
        with np.load(os.fspath(path)) as z:
            arrays = {k: z[k] for k in z.files if k != "meta"}
            meta = json.loads(str(z["meta"]))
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
        from . import plotting

        return plotting.result_figures(self, title=title)
