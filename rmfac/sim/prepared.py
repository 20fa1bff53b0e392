"""A scenario prepared once for many batched runs that differ only in their attack.

A search over attacks runs the same scenario again and again, a population at a time, each variant
with its own DoS flags and its own FDI signal. :func:`rmfac.simulate_batch` takes them as lists of
models (``overrides={"dos": [...], "fdi": [...]}``) and, per call, validates and compiles every
model and recomputes what the variants share; :class:`PreparedScenario` does the shared part once
and then takes each population as two arrays, the DoS flags and the FDI table (B, T, N, n), that
go to the compiled loop as they are. The metrics are those :func:`rmfac.simulate_batch` gives for
the same variants, bit for bit.

Examples
--------
>>> import numpy as np, rmfac
>>> from rmfac.sim.prepared import PreparedScenario
>>> sc = rmfac.paper_scenario("leader-follower", steps=100, attacks="none")
>>> prep = PreparedScenario(sc)
>>> T, N, n = sc.steps, sc.n_agents, sc.n
>>> flags = np.ones((2, T, N, n), dtype=np.uint8)
>>> flags[1, 50:60] = 0                                   # variant 1: every channel jammed for 10 steps
>>> table = np.zeros((2, T, N, n))
>>> table[1, :, 0, 0] = 0.3                               # and a bias on agent 0
>>> m = prep.metrics(flags, table)
>>> bool(m["tail_max_xi"][1] > m["tail_max_xi"][0])
True
"""
from __future__ import annotations

import numpy as np

from rmfac._checks import brief, check_count, check_positive, check_tail
from rmfac.defaults import SETTLING_TOL, TAIL
from rmfac.memory import check_batch, default_chunk_size
from rmfac.sim.batch import (
    GAIN_OVERRIDES,
    NSLOTS,
    Params,
    Setup,
    bound_metrics,
    metrics_from_acc,
    per_variant,
    run_chunk,
    validate_overrides,
)

__all__ = ["PreparedScenario"]


class PreparedScenario:
    """A scenario made ready once for many metrics-only batched runs whose variants differ only in
    their DoS flags and their time-only FDI signal.

    Everything the variants share (the leader's trajectory, the graph, the disturbance, the gains,
    the compiled settings) is computed here, once; :meth:`metrics` then runs a population of B
    variants from two arrays, without building a model per variant.

    Parameters
    ----------
    scenario : rmfac.Scenario
        The scenario; its gains, plant, graph and initial values are those of every variant.
    tail, tol : float
        Tail fraction and settling threshold of the metrics (as in :func:`rmfac.simulate_batch`).
    chunk_size : int, optional
        Variants per compiled call (default as :func:`rmfac.simulate_batch` with per-variant FDI).

    Raises
    ------
    TypeError
        ``scenario`` is not an :class:`rmfac.Scenario`.
    ValueError
        ``tail``, ``tol`` or ``chunk_size`` out of range.

    Examples
    --------
    >>> import rmfac
    >>> prep = PreparedScenario(rmfac.paper_scenario("leaderless", steps=60))
    >>> m = prep.metrics()                      # one variant: the scenario's own attack
    >>> m["tail_max_xi"].shape, prep.shape
    ((1,), (60, 3, 2))
    """

    def __init__(self, scenario, tail=TAIL, tol=SETTLING_TOL, chunk_size=None):
        from rmfac.model.scenario import Scenario

        if not isinstance(scenario, Scenario):
            raise TypeError(f"scenario: expected an rmfac.Scenario, got {type(scenario).__name__}")
        self.tail = check_tail(tail)
        self.tol = check_positive(tol, "tol", "a positive number (the settling threshold)")
        self.chunk_size = None if chunk_size is None else check_count(chunk_size, "chunk_size")
        self.scenario = scenario
        self.setup = Setup(scenario, self.tail, self.tol)

    @property
    def shape(self):
        """(T, N, n): the shape of one variant's DoS flags and FDI table.

        Examples
        --------
        >>> import rmfac
        >>> PreparedScenario(rmfac.paper_scenario("leader-follower", steps=30)).shape
        (30, 6, 2)
        """
        return (self.setup.T, self.setup.N, self.setup.n)

    def _check(self, value, name, B):
        """``value`` as an array of shape (B, T, N, n) (B from the other array when given), or None."""
        if value is None:
            return None, B
        arr = np.asarray(value)
        if arr.ndim != 4 or arr.shape[1:] != self.shape or (B is not None and arr.shape[0] != B) or arr.shape[0] == 0:
            want = f"({'B' if B is None else B}, {', '.join(str(s) for s in self.shape)})"
            raise ValueError(f"{name}: got an array of shape {arr.shape}, expected shape {want} "
                             f"(B >= 1 variants x steps x agents x components)")
        return arr, arr.shape[0]

    def metrics(self, dos_flags=None, fdi_table=None, gains=None):
        """The metrics of B variants of the scenario, each with its own DoS flags, FDI signal and,
        with ``gains``, its own gains.

        Parameters
        ----------
        dos_flags : array_like, shape (B, T, N, n), optional
            The flags h of each variant (1 received, 0 jammed), replacing the scenario's DoS
            (default: the scenario's schedule for every variant).
        fdi_table : array_like, shape (B, T, N, n), optional
            The injected signal delta of each variant, a function of time alone, replacing the
            scenario's FDI (default: the scenario's FDI for every variant).
        gains : dict, optional
            Registry name (:data:`rmfac.model.gains.NAMES`, e.g. ``eta``, ``rho``, ``hold_decay``,
            ``du_limit``) -> one value per variant, as the gain overrides of
            :func:`rmfac.simulate_batch` (``eta`` (B, Ly + Lu) and ``du_limit`` (B, m) accepted too),
            checked, warned about and applied as those are (default: the scenario's gains).

        Returns
        -------
        dict of ndarray (B,)
            :data:`rmfac.sim.batch.METRICS` and the bound terms, as ``simulate_batch(...).metrics``.

        Raises
        ------
        TypeError
            ``gains`` is not a dict.
        ValueError
            An array of the wrong shape, flags other than 0 and 1, a table that is not finite, a
            name of ``gains`` that is not a gain, a gain out of its accepted range, or arrays and
            gains with different B.

        Examples
        --------
        >>> import numpy as np, rmfac
        >>> from rmfac.model.attacks import BiasFDI
        >>> sc = rmfac.paper_scenario("leader-follower", steps=80)
        >>> prep = PreparedScenario(sc)
        >>> table = np.zeros((1,) + prep.shape); table[0, :, :, 1] = 0.2
        >>> fast = prep.metrics(fdi_table=table)["tail_max_xi"]
        >>> slow = rmfac.simulate_batch(sc, overrides={"fdi": [BiasFDI([0.0, 0.2])]}, metrics_only=True)
        >>> bool(fast[0] == slow.metrics["tail_max_xi"][0])
        True
        >>> prep.metrics(fdi_table=np.zeros((2, 80, 6, 1)))
        Traceback (most recent call last):
        ...
        ValueError: fdi_table: got an array of shape (2, 80, 6, 1), expected shape (B, 80, 6, 2) (B >= 1 variants x \
steps x agents x components)

        Gains per variant, as ``simulate_batch``'s overrides give them (values outside the
        theorem's warn, as there):

        >>> import warnings
        >>> g = {"rho": [0.2, 0.3], "du_limit": [np.inf, 0.05]}
        >>> with warnings.catch_warnings():
        ...     warnings.simplefilter("ignore")
        ...     fast = prep.metrics(fdi_table=np.repeat(table, 2, axis=0), gains=g)["tail_max_xi"]
        ...     slow = rmfac.simulate_batch(sc, overrides={"fdi": [BiasFDI([0.0, 0.2])] * 2, **g}, metrics_only=True)
        >>> fast.tolist() == slow.metrics["tail_max_xi"].tolist()
        True
        """
        H, B = self._check(dos_flags, "dos_flags", None)
        table, B = self._check(fdi_table, "fdi_table", B)
        overrides = {}
        if gains is not None:
            if not isinstance(gains, dict):
                raise TypeError(f"gains: expected a dict of gain name -> one value per variant, got {brief(gains)}")
            unknown = sorted(set(gains) - set(GAIN_OVERRIDES), key=str)
            if unknown:
                raise ValueError(f"gains: unknown gain {unknown[0]!r} (expected one of {list(GAIN_OVERRIDES)})")
            if gains:
                try:
                    overrides, _, Bg = validate_overrides(self.scenario, gains, None)
                except ValueError as e:      # simulate_batch's checks, naming this argument
                    raise ValueError(str(e).replace("overrides[", "gains[")) from None
                if B is not None and Bg != B:
                    raise ValueError(f"gains: got {Bg} values per gain, expected {B} (one per variant of the arrays)")
                B = Bg
        B = 1 if B is None else B
        if H is not None:
            if H.dtype != np.uint8:
                if not np.all((H == 0) | (H == 1)):
                    raise ValueError(f"dos_flags: got {brief(dos_flags)}, expected flags 0 (jammed) and 1 (received)")
                H = H.astype(np.uint8)
            elif H.max(initial=0) > 1:
                raise ValueError(f"dos_flags: got {brief(dos_flags)}, expected flags 0 (jammed) and 1 (received)")
            H = np.ascontiguousarray(H)
        if table is not None:
            table = np.ascontiguousarray(table, dtype=np.float64)
            if not np.isfinite(table).all():
                raise ValueError(f"fdi_table: got {brief(fdi_table)} with non-finite entries, expected finite numbers")
        chunk = self.chunk_size or default_chunk_size(self.scenario, table is not None)
        check_batch(self.scenario, B, metrics_only=True, chunk_size=chunk, dos_schedules=B if H is not None else 1,
                    fdi_variants=table is not None)
        setup = self.setup
        params, u_init, y_init = per_variant(self.scenario, overrides, B)     # as simulate_batch's
        acc = np.empty((B, NSLOTS))
        agent = np.empty((B, setup.N, 3 + 2 * setup.n))
        phase, amp = np.zeros(B), np.ones(B)
        for lo in range(0, B, chunk):
            hi = min(B, lo + chunk)
            part = slice(lo, hi)
            if H is None:
                Hc, hidx = setup.dos(), np.zeros(hi - lo, dtype=np.int64)
            else:
                Hc, hidx = H[part], np.arange(hi - lo, dtype=np.int64)
            with np.errstate(all="ignore"):
                run_chunk(setup, Params(*(v[part] for v in params)), u_init[part], y_init[part], Hc, hidx,
                           phase[part], False, amp[part], acc[part], agent[part], None,
                           sig=None if table is None else table[part])
        resilient = self.scenario.controller.scheme == "resilient"
        metrics = metrics_from_acc(acc, setup.T, resilient)
        metrics.update(bound_metrics(agent, params.l[:, 2], resilient, metrics["diverged_at"]))
        return metrics
