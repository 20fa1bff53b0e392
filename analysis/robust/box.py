"""The search box of the min-max design: a finite interval for every gain, inside the registry's intervals.

The gain registry (:data:`rmfac.model.gains.GAINS`) gives every gain an accepted interval (what the
simulator runs) and the theorem's interval (what the paper's convergence argument assumes); most of
them are unbounded or open. A search needs finite ends, so
:data:`~rmfac.analysis.robust.box.SEARCH_RANGES` gives every gain a finite search range and a scale,
in one place:

=================  ==================  ======  ============================================
gain               search range        scale   why
=================  ==================  ======  ============================================
``eta``            [0.001, 1]          log     the control-law step: spans decades
``rho``            [0.001, 2]          log     the estimator step (accepted up to 2)
``lambda``, ``mu`` [0.01, 100]         log     weights: only their ratio to ``|du|^2``,
                                               ``||Phi||^2`` matters
``eps1``, ``eps2`` [1e-8, 0.01]        log     reset thresholds
``l1`` .. ``l8``   [0, 2]              linear  the observer gains (the theorem's ranges
                                               lie inside)
``hold_decay``     [0, 1]              linear  the DoS hold's decay (1: the paper's hold)
``du_limit``       [0.001, 100]        log     the limit on the control increment
=================  ==================  ======  ============================================

:class:`GainBox` intersects each range with the gain's accepted interval (``within="accepted"``) or
with its theorem's interval (``within="theorem"``); an open end of the interval that meets an end
of the range moves inward by :data:`OPEN_END` of the width (of the logarithm on a log scale). A gain
whose intersection is a single value (the theorem allows ``hold_decay`` = 1 only) or empty cannot be
searched there. The unit box [0, 1]^d of the optimiser maps linearly onto each interval, or onto
its logarithm. Gains that are not (yet) in the registry are skipped, so a gain added to the
registry with a row here becomes searchable without other changes.

Examples
--------
>>> from rmfac.analysis.robust.box import GainBox
>>> box = GainBox(["eta", "l3"])
>>> box.describe()["eta"]
{'lo': 0.001, 'hi': 1.0, 'scale': 'log'}
>>> box.values([0.5, 1.0])                                  # doctest: +ELLIPSIS
{'eta': 0.0316..., 'l3': 2.0}
>>> GainBox(["l3"], within="theorem").describe()["l3"]["lo"]
1.001
"""
from __future__ import annotations

import math

import numpy as np

from rmfac.model import gains as gains_mod

__all__ = ["GainBox", "scheme_gains"]

#: name -> (lo, hi, scale): the finite search range of every gain (the table of the module docstring)
SEARCH_RANGES = {
    "eta": (1e-3, 1.0, "log"),
    "rho": (1e-3, 2.0, "log"),
    "lambda": (1e-2, 1e2, "log"),
    "mu": (1e-2, 1e2, "log"),
    "eps1": (1e-8, 1e-2, "log"),
    "eps2": (1e-8, 1e-2, "log"),
    **{f"l{j}": (0.0, 2.0, "linear") for j in range(1, 9)},
    "hold_decay": (0.0, 1.0, "linear"),
    "du_limit": (1e-3, 1e2, "log"),
}
#: an open end of an interval that meets an end of the search range moves inward by this share of the width
OPEN_END = 1e-3
#: the box's two modes: which of the registry's intervals the box lies in
WITHIN = ("accepted", "theorem")
#: the gains the control law of every scheme uses (the observers are the resilient scheme's only)
_CORE = ("eta", "rho", "lambda", "mu")
#: the remedies, searched by default when the registry has them: the DoS hold's decay (not in ``mfac``,
#: which has no hold) and the increment limit
_REMEDIES = {"resilient": ("hold_decay", "du_limit"), "dos-compensation": ("hold_decay", "du_limit"),
             "mfac": ("du_limit",)}


def scheme_gains(scheme) -> tuple:
    """The default gains of a design for ``scheme``: eta, rho, lambda and mu, the observer gains l1..l8
    (``resilient``), and the remedies ``hold_decay`` (schemes with a DoS hold) and ``du_limit`` when the
    registry has them.

    Parameters
    ----------
    scheme : str
        ``"resilient"``, ``"dos-compensation"`` or ``"mfac"``.

    Returns
    -------
    tuple of str
        Registry names, in the registry's order.

    Examples
    --------
    >>> scheme_gains("mfac")[:4]
    ('eta', 'rho', 'lambda', 'mu')
    >>> "l3" in scheme_gains("resilient"), "l3" in scheme_gains("dos-compensation")
    (True, False)
    """
    if scheme not in _REMEDIES:
        raise ValueError(f"scheme: got {scheme!r}, expected one of {list(_REMEDIES)}")
    names = set(_CORE) | set(_REMEDIES[scheme])
    if scheme == "resilient":
        names |= set(gains_mod.OBSERVER)
    return tuple(n for n in gains_mod.NAMES if n in names)


def _interval(name, within):
    g = gains_mod.GAINS[name]
    return g.accepted if within == "accepted" else g.theorem


def _end(value, scale):
    return math.log(value) if scale == "log" else value


class GainBox:
    """The finite search box of some gains: one interval per gain, the unit box mapped onto it.

    Parameters
    ----------
    names : sequence of str
        Registry names (:data:`rmfac.model.gains.NAMES`) with a row in :data:`~rmfac.analysis.robust.box.SEARCH_RANGES`.
    within : {"accepted", "theorem"}
        The registry's interval that every box interval lies in.

    Raises
    ------
    ValueError
        An unknown gain, a gain listed twice, no gain, or a gain that cannot be searched ``within``
        (its interval there is a single value).

    Examples
    --------
    >>> box = GainBox(["rho", "mu"], within="theorem")
    >>> box.names, box.dim, box.describe()["rho"]["hi"]
    (('rho', 'mu'), 2, 1.0)
    >>> box.unit({"rho": 1.0, "mu": 100.0}).tolist()
    [1.0, 1.0]
    >>> GainBox(["zeta"])
    Traceback (most recent call last):
    ...
    ValueError: gains: 'zeta' is not a gain the design can search (expected some of ['eta', 'rho', ...])
    """

    def __init__(self, names, within="accepted"):
        if within not in WITHIN:
            raise ValueError(f"within: got {within!r}, expected 'accepted' or 'theorem'")
        names = [names] if isinstance(names, str) else list(names)
        if not names:
            raise ValueError("gains: got an empty list, expected at least one gain to search")
        known = [n for n in gains_mod.NAMES if n in SEARCH_RANGES]
        lo, hi, scale, ends = [], [], [], []
        for name in names:
            if name not in known:
                raise ValueError(f"gains: {name!r} is not a gain the design can search (expected some of {known})")
            if names.count(name) > 1:
                raise ValueError(f"gains: {name!r} is listed twice")
            a, b, sc = SEARCH_RANGES[name]
            ilo, ihi, lo_open, hi_open = _interval(name, within)
            x, y = max(a, ilo), min(b, ihi)
            if not y > x:
                raise ValueError(f"gains: {name!r} cannot be searched within the {within} interval "
                                 f"{gains_mod.interval_text(_interval(name, within))} (its search range is "
                                 f"[{a:g}, {b:g}]); leave it out, or use within=\"accepted\"")
            wlo, whi = _end(x, sc), _end(y, sc)
            width = whi - wlo
            if x == ilo and lo_open:
                wlo += OPEN_END * width
                x = math.exp(wlo) if sc == "log" else wlo
            if y == ihi and hi_open:
                whi -= OPEN_END * width
                y = math.exp(whi) if sc == "log" else whi
            lo.append(wlo)
            hi.append(whi)
            ends.append((float(x), float(y)))
            scale.append(sc)
        self.names, self.within = tuple(names), within
        self._lo, self._hi, self.scales = np.array(lo), np.array(hi), tuple(scale)
        self._log = np.array([s == "log" for s in scale])
        self._ends = ends

    @property
    def dim(self) -> int:
        """The number of gains searched.

        Examples
        --------
        >>> GainBox(["eta", "rho", "l1"]).dim
        3
        """
        return len(self.names)

    def __repr__(self):
        return f"GainBox({list(self.names)!r}, within={self.within!r})"

    def bounds(self, name):
        """(lo, hi) of a gain's box interval, in the gain's own units.

        Parameters
        ----------
        name : str
            One of the box's ``names``.

        Returns
        -------
        tuple of float
            The interval's ends (inside the registry's interval ``within``).

        Examples
        --------
        >>> GainBox(["eta"]).bounds("eta")
        (0.001, 1.0)
        """
        return self._ends[self.names.index(name)]

    def describe(self) -> dict:
        """The box as name -> {"lo", "hi", "scale"}.

        Returns
        -------
        dict
            JSON-able: the ends rounded to 12 digits, the scale ``"log"`` or ``"linear"``.

        Examples
        --------
        >>> GainBox(["l1"], within="theorem").describe()
        {'l1': {'lo': 0.001, 'hi': 1.0, 'scale': 'linear'}}
        """
        return {n: {"lo": round(self.bounds(n)[0], 12), "hi": round(self.bounds(n)[1], 12), "scale": s}
                for n, s in zip(self.names, self.scales)}

    def values(self, u) -> dict:
        """The gains of a point ``u`` of the unit box (clipped to it).

        Parameters
        ----------
        u : array_like (dim,)

        Returns
        -------
        dict
            name -> float.

        Examples
        --------
        >>> GainBox(["eta", "l1"]).values([1.0, 0.25])
        {'eta': 1.0, 'l1': 0.5}
        """
        return dict(zip(self.names, self.matrix(np.reshape(u, (1, -1)))[0].tolist()))

    def matrix(self, U) -> np.ndarray:
        """The gains of many points of the unit box.

        Parameters
        ----------
        U : array_like (k, dim)
            Points of the unit box (clipped to it).

        Returns
        -------
        ndarray (k, dim)
            The gains in their own units (the ends of an interval exactly at 0 and 1).

        Examples
        --------
        >>> GainBox(["eta", "l1"]).matrix([[0.0, 0.0], [1.0, 1.0]]).tolist()
        [[0.001, 0.0], [1.0, 2.0]]
        """
        U = np.clip(np.asarray(U, dtype=float), 0.0, 1.0)
        if U.ndim != 2 or U.shape[1] != self.dim:
            raise ValueError(f"u: expected points of {self.dim} coordinates, got shape {U.shape}")
        w = self._lo + U * (self._hi - self._lo)
        out = np.where(self._log, np.exp(w), w)
        # the ends exactly (exp(log(x)) may differ from x in the last bit)
        for e, j in ((0.0, 0), (1.0, 1)):
            out = np.where(U == e, np.array([b[j] for b in self._ends]), out)
        return out

    def unit(self, gains) -> np.ndarray:
        """The point of the unit box of some gains.

        Parameters
        ----------
        gains : dict
            name -> value for every gain of the box (values outside it are clipped onto it, inf onto
            the upper end).

        Returns
        -------
        ndarray (dim,)

        Examples
        --------
        >>> GainBox(["eta", "l1"]).unit({"eta": 0.001, "l1": 5.0}).tolist()
        [0.0, 1.0]
        """
        u = np.empty(self.dim)
        for j, n in enumerate(self.names):
            v = float(gains[n])
            lo, hi = self.bounds(n)
            v = min(max(v, lo), hi)
            w = math.log(v) if self._log[j] else v
            u[j] = 0.0 if hi == lo else (w - self._lo[j]) / (self._hi[j] - self._lo[j])
        return np.clip(u, 0.0, 1.0)
