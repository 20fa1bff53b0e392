"""DoS frequency and duration assumptions (the paper's Assumptions 6-7), computed exactly.

For one channel (agent i, component c) with flags h(k) in {0, 1} (1 received, 0 jammed),
k = 0..T-1, and h(-1) = 1 (docs/algorithm.rst "DoS assumptions", after De Persis and Tesi, 2015):

- an *onset* is a step k with h(k) = 0 and h(k-1) = 1;
- n(k0, k) is the number of onsets in [k0, k), Xi(k0, k) the number of jammed steps in [k0, k);
- frequency: n(k0, k) <= kappa + (k - k0) / tau_D for all 0 <= k0 <= k <= T;
- duration:  Xi(k0, k) <= Xi0 + (k - k0) / T_a  for all 0 <= k0 <= k <= T.

With the counting function C(k) = n(0, k) and c(k) = C(k) - k / tau_D, the condition reads
c(k) - c(k0) <= kappa, so the smallest kappa is max_k [c(k) - min_{k0 <= k} c(k0)]: one pass
with a running minimum. The same holds for Xi0 with the jammed-step count. Both are >= 0 (the
empty window k0 = k), and 0 exactly when no window has more onsets than (k - k0) / tau_D (more
jammed steps than (k - k0) / T_a): for instance with no DoS at all, or with tau_D <= 1 (T_a <= 1).

Examples
--------
>>> import numpy as np
>>> from rmfac.analysis.checks.dos import dos_assumptions
>>> h = np.ones(100); h[10:20] = 0          # one jammed interval of 10 steps
>>> a = dos_assumptions(h, tau_d=50, t_a=5)
>>> float(a.kappa), float(a.xi0)             # 1 - 1/50 and 10 (1 - 1/5)
(0.98, 8.0)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rmfac._checks import check_real

__all__ = ["dos_assumptions"]


def _flags(h, nan):
    """Validated flags as a float array (T, ...) plus the number of steps kept."""
    if hasattr(h, "arrays") and hasattr(h, "meta"):  # an rmfac.Result
        if "dos" not in h.arrays:
            raise ValueError("h: the result has no 'dos' array")
        h = h.arrays["dos"]
    try:
        a = np.asarray(h, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"h: expected an array of 0/1 DoS flags, got {type(h).__name__}") from None
    if a.ndim < 1 or a.shape[0] == 0:
        raise ValueError(f"h: expected flags of shape (T,), (T, N) or (T, N, n) with T >= 1, got shape {a.shape}")
    if a.ndim > 3:
        raise ValueError(f"h: expected flags of shape (T,), (T, N) or (T, N, n), got shape {a.shape}")
    if nan not in ("truncate", "raise"):
        raise ValueError(f"nan: expected 'truncate' or 'raise', got {nan!r}")
    isnan = np.isnan(a)
    if isnan.any():
        rows = isnan.reshape(a.shape[0], -1)
        first = int(np.flatnonzero(rows.any(axis=1))[0])
        if nan == "raise":
            raise ValueError(f"h: NaN flags from step {first} on (a diverged run?); pass nan='truncate' "
                             "to use the steps before it")
        if not rows[first:].all():
            bad = first + int(np.flatnonzero(~rows[first:].all(axis=1))[0])
            raise ValueError(f"h: NaN flags at step {first} but not every flag is NaN at step {bad}; only a "
                             "divergence mask (all NaN from some step on) can be truncated")
        if first == 0:
            raise ValueError("h: every flag is NaN (the run diverged at step 0); nothing to analyse")
        a = a[:first]
    bad = np.argwhere((a != 0) & (a != 1))
    if bad.size:
        idx = tuple(bad[0].tolist())
        raise ValueError(f"h: flags must be 0 (jammed) or 1 (received); got {float(a[idx])!r} at index {list(idx)} "
                         f"({len(bad)} such entries)")
    return a


def onset_flags(h):
    """DoS onsets of a flag schedule: 1 where h(k) = 0 and h(k-1) = 1, with h(-1) = 1.

    Parameters
    ----------
    h : array_like, shape (T, ...)
        0/1 flags, time on the first axis.

    Returns
    -------
    ndarray of bool, same shape as ``h``

    Examples
    --------
    >>> onset_flags([0, 0, 1, 0, 1, 1, 0]).astype(int).tolist()
    [1, 0, 0, 1, 0, 0, 1]
    """
    a = np.asarray(h, dtype=float)
    prev = np.concatenate([np.ones_like(a[:1]), a[:-1]])
    return (a == 0) & (prev == 1)


def _smallest_constant(events, rate):
    """max over 0 <= k0 <= k <= T of  sum(events[k0:k]) - (k - k0) * rate, per channel,
    with the window (k0, k) that attains it (integer counts recomputed exactly)."""
    T = events.shape[0]
    if rate >= 1:  # every window has at most (k - k0) events (onsets: fewer), so the constant is 0
        zero = np.zeros(events.shape[1:], dtype=int)
        return np.zeros(events.shape[1:]), zero, zero.copy()
    count = np.concatenate([np.zeros_like(events[:1]), np.cumsum(events, axis=0)])  # C(0..T)
    k = np.arange(T + 1, dtype=float).reshape((-1,) + (1,) * (events.ndim - 1))
    c = count - k * rate
    runmin = np.minimum.accumulate(c, axis=0)
    # running argmin: the last j <= k with c(j) equal to the running minimum (index 0 always is)
    hit = np.where(c == runmin, np.arange(T + 1).reshape(k.shape), 0)
    arg_runmin = np.maximum.accumulate(hit, axis=0)
    # c - runmin is the best excess of a window ending at k
    excess = c - runmin
    kend = np.argmax(excess, axis=0)
    kstart = np.take_along_axis(arg_runmin, kend[None], axis=0)[0]
    n = np.take_along_axis(count, kend[None], axis=0)[0] - np.take_along_axis(count, kstart[None], axis=0)[0]
    length = (kend - kstart).astype(float)
    value = n - length * rate
    value = np.maximum(value, 0.0)
    return value, kstart, kend


def _largest_rate_inverse(starts, ends, weights, constant):
    """min over runs a <= b with W = sum(weights[a..b]) > constant of (ends[b] - starts[a]) / (W - constant)
    (inf when no such window). Windows from the start of run a to the end of run b are the only
    ones that matter (trimming a received edge shortens the window, trimming a jammed edge of a
    run lowers W and the length alike, which cannot raise (W - c) / len when W - c <= len)."""
    q = len(starts)
    best = math.inf
    if q == 0:
        return best
    cw = np.concatenate([[0.0], np.cumsum(weights, dtype=float)])
    for j in range(q):  # b = a + j
        a = np.arange(q - j)
        w = cw[a + j + 1] - cw[a]
        length = ends[a + j] - starts[a]
        ok = w > constant
        if ok.any():
            best = min(best, float(np.min(length[ok] / (w[ok] - constant))))
    return best


@dataclass(frozen=True)
class DosAssumptions:
    """The smallest constants of Assumptions 6-7 for one schedule (see :func:`dos_assumptions`).

    Attributes
    ----------
    kappa, xi0 : ndarray, shape h.shape[1:]
        Smallest kappa (frequency) and Xi0 (duration) per channel.
    tau_d, t_a : float
        The rates they were computed for.
    onsets, jammed : ndarray of int, shape h.shape[1:]
        Number of onsets and of jammed steps over the schedule.
    jammed_fraction : ndarray, shape h.shape[1:]
        jammed / steps.
    steps : int
        Number of steps analysed (after dropping a divergence mask).
    kappa_window, xi0_window : ndarray of int, shape h.shape[1:] + (2,)
        A window [k0, k) attaining kappa (Xi0); (0, 0) when the constant is 0.
    """

    kappa: np.ndarray
    xi0: np.ndarray
    tau_d: float
    t_a: float
    onsets: np.ndarray
    jammed: np.ndarray
    jammed_fraction: np.ndarray
    steps: int
    kappa_window: np.ndarray
    xi0_window: np.ndarray
    flags: np.ndarray = field(repr=False)

    def _channels(self):
        a = self.flags.reshape(self.steps, -1)
        return a, self.flags.shape[1:]

    def largest_tau_d(self, kappa):
        """The largest tau_D for which ``kappa`` satisfies Assumption 6, per channel.

        n(k0, k) <= kappa + (k - k0)/tau_D holds for every tau_D up to this value (inf when
        no window has more than ``kappa`` onsets). A larger tau_D (rarer attacks allowed)
        makes the condition stricter, so the admissible set is (0, largest].

        Parameters
        ----------
        kappa : float >= 0

        Returns
        -------
        ndarray, shape h.shape[1:]

        Examples
        --------
        >>> import numpy as np
        >>> h = np.ones(100); h[10:20] = 0; h[40:45] = 0
        >>> a = dos_assumptions(h, tau_d=50, t_a=5)
        >>> float(a.largest_tau_d(1.0)), float(a.largest_tau_d(0.5))  # windows [10,41): 31/(2-1); [10,11): 1/0.5
        (31.0, 2.0)
        """
        kappa = check_real(kappa, "kappa", 0, inf=True)
        a, shape = self._channels()
        out = np.empty(a.shape[1])
        for ch in range(a.shape[1]):
            s = np.flatnonzero(onset_flags(a[:, ch]))
            out[ch] = _largest_rate_inverse(s, s + 1, np.ones(len(s)), kappa)
        return out.reshape(shape)

    def largest_t_a(self, xi0):
        """The largest T_a for which ``xi0`` satisfies Assumption 7, per channel (inf when no
        window has more than ``xi0`` jammed steps).

        Parameters
        ----------
        xi0 : float >= 0

        Returns
        -------
        ndarray, shape h.shape[1:]

        Examples
        --------
        >>> import numpy as np
        >>> h = np.ones(100); h[10:20] = 0
        >>> float(dos_assumptions(h, tau_d=50, t_a=5).largest_t_a(8.0))  # 10 <= 8 + 10/T_a
        5.0
        """
        xi0 = check_real(xi0, "xi0", 0, inf=True)
        a, shape = self._channels()
        out = np.empty(a.shape[1])
        for ch in range(a.shape[1]):
            jam = (a[:, ch] == 0).astype(int)
            d = np.diff(np.concatenate([[0], jam, [0]]))
            starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
            out[ch] = _largest_rate_inverse(starts, ends, (ends - starts).astype(float), xi0)
        return out.reshape(shape)

    def summary(self) -> dict:
        """Plain-number summary (largest constants over channels, totals).

        Examples
        --------
        >>> import numpy as np
        >>> dos_assumptions(np.ones((5, 2, 2)), tau_d=10, t_a=10).summary()["max_kappa"]
        0.0
        """
        return {"steps": self.steps, "tau_d": self.tau_d, "t_a": self.t_a,
                "max_kappa": float(np.max(self.kappa)), "max_xi0": float(np.max(self.xi0)),
                "max_onsets": int(np.max(self.onsets)), "max_jammed": int(np.max(self.jammed)),
                "max_jammed_fraction": float(np.max(self.jammed_fraction))}


def dos_assumptions(h, tau_d, t_a, *, nan="truncate") -> DosAssumptions:
    """Smallest kappa and Xi0 of the DoS frequency/duration assumptions for given tau_D, T_a.

    kappa is the smallest constant with n(k0, k) <= kappa + (k - k0)/tau_D for all
    0 <= k0 <= k <= T, Xi0 the smallest with Xi(k0, k) <= Xi0 + (k - k0)/T_a (n: onsets in
    [k0, k), an onset being h(k) = 0 after h(k-1) = 1 with h(-1) = 1; Xi: jammed steps in
    [k0, k)). Exact, one pass per channel (running minimum of count(0, k) - k/rate).

    Parameters
    ----------
    h : array_like, shape (T,), (T, N) or (T, N, n), or an rmfac.Result
        DoS flags, 1 received, 0 jammed (the result file's ``dos``); a Result's ``dos`` array
        is used.
    tau_d : float > 0 or inf
        Average dwell time between onsets (inf: kappa is the largest number of onsets of any
        window, i.e. the total).
    t_a : float > 0 or inf
        Duration rate: at most one jammed step per T_a steps on average (inf: Xi0 is the total
        number of jammed steps).
    nan : {"truncate", "raise"}
        A diverged run's flags are NaN from the divergence step on. "truncate" (default) keeps
        the steps before it (every flag must be NaN from there on); "raise" refuses NaN.

    Returns
    -------
    DosAssumptions
        ``.kappa``, ``.xi0`` (shape h.shape[1:]), ``.onsets``, ``.jammed``,
        ``.jammed_fraction``, the attaining windows, ``.largest_tau_d(kappa)``,
        ``.largest_t_a(xi0)`` and ``.summary()``.

    Raises
    ------
    ValueError
        Flags other than 0/1, a NaN pattern that is not a divergence mask, tau_d or t_a <= 0
        or NaN.
    TypeError
        Non-numeric arguments.

    Notes
    -----
    The smallest constants are >= 0 (the empty window k0 = k gives 0); no DoS gives 0 for
    both, one jammed interval of L steps gives kappa = 1 - 1/tau_D (the window [onset,
    onset + 1)) and Xi0 = L (1 - 1/T_a) for T_a >= 1. Over a finite schedule they are always
    finite; if the jammed fraction exceeds 1/T_a (onset rate exceeds 1/tau_D) the constant
    grows with T, i.e. the assumption fails for the schedule repeated forever.

    Examples
    --------
    >>> import numpy as np
    >>> h = np.ones((100, 1, 2)); h[10:20, 0, 0] = 0
    >>> a = dos_assumptions(h, tau_d=100, t_a=10)
    >>> a.kappa.tolist(), a.xi0.tolist(), a.onsets.tolist()
    ([[0.99, 0.0]], [[9.0, 0.0]], [[1, 0]])
    """
    tau_d = check_real(tau_d, "tau_d", 0, lo_open=True, inf=True)
    t_a = check_real(t_a, "t_a", 0, lo_open=True, inf=True)
    a = _flags(h, nan)
    T = a.shape[0]
    ons = onset_flags(a).astype(float)
    jam = (a == 0).astype(float)
    kappa, k0, k1 = _smallest_constant(ons, 1.0 / tau_d)
    xi0, j0, j1 = _smallest_constant(jam, 1.0 / t_a)
    zero_k = kappa == 0
    zero_x = xi0 == 0
    kw = np.stack([np.where(zero_k, 0, k0), np.where(zero_k, 0, k1)], axis=-1)
    xw = np.stack([np.where(zero_x, 0, j0), np.where(zero_x, 0, j1)], axis=-1)
    jammed = jam.sum(axis=0).astype(int)
    return DosAssumptions(kappa=kappa, xi0=xi0, tau_d=tau_d, t_a=t_a,
                          onsets=ons.sum(axis=0).astype(int), jammed=jammed,
                          jammed_fraction=jammed / T, steps=T, kappa_window=kw, xi0_window=xw, flags=a)
