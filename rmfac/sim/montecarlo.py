"""Monte Carlo runs of a scenario over random DoS schedules (and FDI phases).

The paper's objective is a bound on the mean E||xi_i(k)||; here it is
estimated by the mean over runs of each run's tail mean of ||xi_i||.

Examples
--------
>>> import rmfac
>>> from rmfac.sim.montecarlo import montecarlo
>>> mc = montecarlo(rmfac.paper_scenario("leader-follower", steps=200), runs=8, seed=3)
>>> len(mc.rows), sorted(mc.summary)[:2]
(8, ['E_tail_mean_xi', 'E_tail_rms_tracking'])
"""
from __future__ import annotations

import csv
import io
import math

import numpy as np

from rmfac._checks import check_count, check_flag, check_mean_length, check_progress, counted
from rmfac.checkpoint import Checkpoint, run_chunks
from rmfac.defaults import SETTLING_TOL, TAIL
from rmfac.files import write_atomic
from rmfac.model.attacks import PaperFDI
from rmfac.sim.batch import METRICS, BatchResult, simulate_batch, validate_overrides

__all__ = ["MonteCarlo", "montecarlo"]


class MonteCarlo:
    """Rows (one dict per run) and a summary of the tail-error distribution.

    Made by :func:`montecarlo`. ``rows`` holds one dict per run (``run``, ``seed``, ``fdi_phase``
    and every metric of :data:`rmfac.sim.batch.METRICS`; "" for a missing value); ``summary`` the
    number of runs and of diverged runs, the mean, standard deviation and percentiles over runs of
    the tail mean of ||xi_i||, the worst tail max ||xi|| and the mean tail RMS tracking error.

    Parameters
    ----------
    batch : rmfac.sim.batch.BatchResult
        The runs' metrics (metrics only).
    seeds : ndarray, shape (runs,), int64
        The DoS seed of each run.
    phases : ndarray, shape (runs,), or None
        The FDI phase of each run (None: the scenario's own).

    Examples
    --------
    >>> import rmfac
    >>> mc = montecarlo(rmfac.paper_scenario("leader-follower", steps=40), runs=3, seed=1)
    >>> type(mc).__name__, mc.seeds.tolist(), mc.phases
    ('MonteCarlo', [1, 2, 3], None)
    >>> mc.summary["runs"], mc.summary["diverged"], [r["seed"] for r in mc.rows]
    (3, 0, [1, 2, 3])
    """

    def __init__(self, batch, seeds, phases):
        self.batch = batch
        self.seeds = seeds
        self.phases = phases
        with np.errstate(all="ignore"):        # huge tail figures: inf, no numpy warnings
            self._summarize(batch.metrics, seeds, phases)

    def _summarize(self, m, seeds, phases):
        self.rows = []
        for j in range(len(seeds)):
            row = {"run": j, "seed": int(seeds[j]),
                   "fdi_phase": "" if phases is None else float(phases[j])}
            row.update({k: _plain(m[k][j]) for k in METRICS})
            self.rows.append(row)
        x = m["tail_mean_xi"]
        ok = ~np.isnan(x)
        pct = np.percentile(x[ok], [5, 25, 50, 75, 95]) if ok.any() else [math.nan] * 5
        self.summary = {
            "runs": len(seeds), "diverged": int(np.sum(~np.isnan(m["diverged_at"]))),
            "E_tail_mean_xi": float(np.mean(x[ok])) if ok.any() else math.nan,
            "std_tail_mean_xi": float(np.std(x[ok])) if ok.any() else math.nan,
            "p5": float(pct[0]), "p25": float(pct[1]), "p50": float(pct[2]), "p75": float(pct[3]),
            "p95": float(pct[4]),
            "worst_tail_max_xi": float(np.nanmax(m["tail_max_xi"])) if ok.any() else math.nan,
            "E_tail_rms_tracking": float(np.nanmean(m["tail_rms_tracking"])) if ok.any() else math.nan,
        }

    def csv_text(self) -> str:
        """The rows as CSV text: a header, then one line per run.

        Returns
        -------
        str

        Examples
        --------
        >>> import rmfac
        >>> mc = montecarlo(rmfac.paper_scenario("leader-follower", steps=40), runs=3, seed=1)
        >>> lines = mc.csv_text().splitlines()
        >>> len(lines), lines[0][:40]
        (4, 'run,seed,fdi_phase,tail_max_xi,tail_mean')
        >>> lines[1][:7]
        '0,1,,1.'
        """
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(self.rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(self.rows)
        return buf.getvalue()

    def save_csv(self, path):
        """Write the rows as CSV atomically (temporary file, then rename).

        Parameters
        ----------
        path : str or path-like
            The CSV file (replaced if it exists); the text of :meth:`csv_text`.

        Examples
        --------
        >>> import os, tempfile, rmfac
        >>> mc = montecarlo(rmfac.paper_scenario("leader-follower", steps=40), runs=3, seed=1)
        >>> path = os.path.join(tempfile.mkdtemp(), "mc.csv")
        >>> mc.save_csv(path)
        >>> open(path).read() == mc.csv_text()
        True
        """
        write_atomic(path, self.csv_text())

    def report(self) -> str:
        """The summary in words: runs and diverged runs, E||xi|| and its spread, the worst tail
        max ||xi|| and the mean tail RMS tracking error (four lines).

        Returns
        -------
        str

        Examples
        --------
        >>> import rmfac
        >>> mc = montecarlo(rmfac.paper_scenario("leader-follower", steps=40), runs=3, seed=1)
        >>> text = mc.report()
        >>> text.splitlines()[0], len(text.splitlines())
        ('3 runs, 0 diverged', 4)
        """
        s = self.summary
        return (f"{counted(s['runs'], 'run')}, {s['diverged']} diverged\n"
                f"E||xi|| (mean over runs of the tail mean of ||xi_i||) = {s['E_tail_mean_xi']:.4g} "
                f"(std {s['std_tail_mean_xi']:.3g})\n"
                f"percentiles of the tail mean ||xi||: 5% {s['p5']:.4g}  25% {s['p25']:.4g}  "
                f"50% {s['p50']:.4g}  75% {s['p75']:.4g}  95% {s['p95']:.4g}\n"
                f"worst tail max ||xi|| = {s['worst_tail_max_xi']:.4g}; "
                f"mean tail RMS tracking error = {s['E_tail_rms_tracking']:.4g}")


def _plain(v):
    v = float(v)
    return "" if math.isnan(v) else (int(v) if v.is_integer() and abs(v) < 2 ** 53 else v)


def montecarlo(scenario, runs, seed=0, mean_on=20.0, mean_off=150.0, fdi_phase=False, progress=None,
               checkpoint=None, resume=False):
    """``runs`` runs of ``scenario`` with seeded random DoS schedules (seeds
    ``seed .. seed + runs - 1``) and, with ``fdi_phase``, random phases of the
    paper's FDI drawn uniformly in [0, period) from ``seed`` (the period of the
    first paper FDI entry). Reproducible for a given seed.

    Parameters
    ----------
    scenario : Scenario
        The scenario (its DoS is replaced by the random schedules).
    runs : int
        >= 1.
    seed : int
        >= 0, the seed of the first run (default 0).
    mean_on, mean_off : float
        >= 1, the mean lengths (steps) of the jammed and the free runs (defaults 20 and 150).
    fdi_phase : bool
        Draw a random phase of the paper's FDI per run (default False).
    progress : callable(done, total), optional
        Called after each chunk of runs.
    checkpoint : str or path-like, optional
        A folder (:class:`rmfac.checkpoint.Checkpoint`) where every chunk of runs (seeds) is saved as
        it completes; it must not exist unless ``resume``.
    resume : bool
        Continue from ``checkpoint`` (made with the same arguments): the chunks saved there are
        loaded, the others computed. The rows equal those of an uninterrupted run (each run depends
        on its seed only). Default False.

    Returns
    -------
    MonteCarlo

    Raises
    ------
    TypeError
        An argument of the wrong kind (``scenario`` not an :class:`rmfac.Scenario`, ``runs`` or
        ``seed`` not an integer, a mean not a number, ``fdi_phase`` not True/False, ``progress``
        not callable), named by the message.
    ValueError
        ``runs`` < 1, ``seed`` < 0, a mean < 1, or ``fdi_phase`` without a paper FDI entry.
        Everything is checked before any run.
    rmfac.errors.CheckpointError
        ``checkpoint`` exists without ``resume``, is missing with it, or was made with other
        arguments.

    Examples
    --------
    >>> import rmfac
    >>> sc = rmfac.paper_scenario("leader-follower", steps=40)
    >>> mc = montecarlo(sc, runs=3, seed=1, fdi_phase=True)
    >>> len(mc.rows), mc.seeds.tolist(), mc.phases.shape
    (3, [1, 2, 3], (3,))
    >>> again = montecarlo(sc, runs=3, seed=1, fdi_phase=True)      # reproducible for a given seed
    >>> again.rows == mc.rows
    True
    """
    from rmfac.model.scenario import Scenario

    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario: expected an rmfac.Scenario, got {type(scenario).__name__}")
    runs = check_count(runs, "runs")
    seed = check_count(seed, "seed", lo=0, what="an integer >= 0 (the DoS seed of the first run)")
    if seed + runs > 2 ** 63:
        raise ValueError(f"seed: got {seed}, expected seed + runs - 1 < 2**63 (the seeds are 64-bit integers)")
    mean_on = check_mean_length(mean_on, "mean_on")
    mean_off = check_mean_length(mean_off, "mean_off")
    fdi_phase = check_flag(fdi_phase, "fdi_phase")
    check_progress(progress)
    resume = check_flag(resume, "resume")
    from rmfac.memory import check_montecarlo

    check_montecarlo(scenario, runs)              # before the seeds are even listed
    seeds = np.arange(seed, seed + runs, dtype=np.int64)
    overrides, phases = {}, None
    if fdi_phase:
        paper = [e for e in scenario.fdi.leaves() if isinstance(e, PaperFDI)]
        if not paper:
            raise ValueError("fdi_phase: the scenario has no paper FDI attack ([attack.fdi] model = \"paper\")")
        phases = np.random.default_rng(seed).uniform(0.0, paper[0].period, size=runs)
        overrides["fdi_phase"] = phases
    overrides, _, _ = validate_overrides(scenario, overrides, seeds)
    chunk = int(min(2048, max(64, math.ceil(runs / 20))))
    bounds = [(lo, min(runs, lo + chunk)) for lo in range(0, runs, chunk)]
    cp = None
    if checkpoint is not None:
        from rmfac import __version__

        cp = Checkpoint(checkpoint, "montecarlo", {
            "scenario": scenario.to_dict(), "runs": runs, "seed": seed, "mean_on": mean_on, "mean_off": mean_off,
            "fdi_phase": fdi_phase, "chunk": chunk, "version": __version__}, chunks=len(bounds), resume=resume)
    elif resume:
        raise ValueError("resume: True needs a checkpoint folder (checkpoint=PATH)")

    def task(j):
        sl = slice(*bounds[j])
        return _run_seeds, (scenario, {k: v[sl] for k, v in overrides.items()}, seeds[sl], mean_on, mean_off)

    parts = run_chunks([hi - lo for lo, hi in bounds], task, checkpoint=cp, progress=progress)
    metrics = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    settings = {"dos_mean_on": mean_on, "dos_mean_off": mean_off, "tail": TAIL, "tol": SETTLING_TOL}
    return MonteCarlo(BatchResult(scenario, metrics, None, overrides, seeds, settings), seeds, phases)


def _run_seeds(scenario, overrides, seeds, mean_on, mean_off):
    """The metrics of the runs of ``seeds`` (one chunk of a Monte Carlo)."""
    return simulate_batch(scenario, overrides=overrides, seeds=seeds, metrics_only=True, dos_mean_on=mean_on,
                          dos_mean_off=mean_off).metrics
