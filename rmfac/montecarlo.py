"""Monte Carlo runs of a scenario over random DoS schedules (and FDI phases).

The paper's objective is a bound on the mean E||xi_i(k)||; here it is
estimated by the mean over runs of each run's tail mean of ||xi_i||.

Examples
--------
>>> import rmfac
>>> from rmfac.montecarlo import montecarlo
>>> mc = montecarlo(rmfac.paper_scenario("leader-follower", steps=200), runs=8, seed=3)
>>> len(mc.rows), sorted(mc.summary)[:2]
(8, ['E_tail_mean_xi', 'E_tail_rms_tracking'])
"""
from __future__ import annotations

import csv
import io
import math

import numpy as np

from .attacks import PaperFDI
from .batch import METRICS, simulate_batch
from .files import write_atomic


class MonteCarlo:
    """Rows (one dict per run) and a summary of the tail-error distribution."""

    def __init__(self, batch, seeds, phases):
        self.batch = batch
        self.seeds = seeds
        self.phases = phases
        m = batch.metrics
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
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(self.rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(self.rows)
        return buf.getvalue()

    def save_csv(self, path):
        """Write the rows as CSV atomically (temporary file, then rename)."""
        write_atomic(path, self.csv_text())

    def report(self) -> str:
        s = self.summary
        return (f"{s['runs']} runs, {s['diverged']} diverged\n"
                f"E||xi|| (mean over runs of the tail mean of ||xi_i||) = {s['E_tail_mean_xi']:.4g} "
                f"(std {s['std_tail_mean_xi']:.3g})\n"
                f"percentiles of the tail mean ||xi||: 5% {s['p5']:.4g}  25% {s['p25']:.4g}  "
                f"50% {s['p50']:.4g}  75% {s['p75']:.4g}  95% {s['p95']:.4g}\n"
                f"worst tail max ||xi|| = {s['worst_tail_max_xi']:.4g}; "
                f"mean tail RMS tracking error = {s['E_tail_rms_tracking']:.4g}")


def _plain(v):
    v = float(v)
    return "" if math.isnan(v) else (int(v) if v.is_integer() and abs(v) < 2 ** 53 else v)


def montecarlo(scenario, runs, seed=0, mean_on=20.0, mean_off=150.0, fdi_phase=False, progress=None):
    """``runs`` runs of ``scenario`` with seeded random DoS schedules (seeds
    ``seed .. seed + runs - 1``) and, with ``fdi_phase``, random phases of the
    paper's FDI drawn uniformly in [0, period) from ``seed``. Reproducible
    for a given seed.
    """
    if not isinstance(runs, (int, np.integer)) or runs < 1:
        raise ValueError(f"runs: expected a positive integer, got {runs!r}")
    seeds = np.arange(seed, seed + runs, dtype=np.int64)
    overrides, phases = {}, None
    if fdi_phase:
        if not any(isinstance(e, PaperFDI) for e in scenario.fdi.leaves()):
            raise ValueError("fdi_phase: the scenario has no paper FDI attack ([attack.fdi] model = \"paper\")")
        phases = np.random.default_rng(seed).uniform(0.0, scenario.fdi.period, size=runs)
        overrides["fdi_phase"] = phases
    chunk = int(min(2048, max(64, math.ceil(runs / 20))))
    batch = simulate_batch(scenario, overrides=overrides, seeds=seeds, metrics_only=True, chunk_size=chunk,
                           dos_mean_on=mean_on, dos_mean_off=mean_off, progress=progress)
    return MonteCarlo(batch, seeds, phases)
