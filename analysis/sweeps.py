"""Bound-versus-gain sweeps on the batched engine.

:func:`sweep` runs a scenario over a grid of gains (any of eta, rho, lambda, mu, l1..l8; the
Cartesian product of the given values), optionally averaged over S seeded random DoS schedules
(the same seeds at every point), on :func:`rmfac.simulate_batch` in metrics-only mode. Per grid
point it reports the gains, the sweep checks and their margins, the theoretical bound estimate of
the paper's proof, the measured ultimate bound (tail max and mean of the true ||xi|| and of
||chi-tilde||), the RMS tracking error, the settling step and the fraction of diverged runs. With
``executor=`` (any object with ``submit(fn, *args)`` returning a future: a ``concurrent.futures``
executor or a dask.distributed ``Client``) the grid runs in chunks of points on the workers, with
the same results as in one process.

What a sweep checks: three of the conditions of the paper's proof
(:data:`rmfac.analysis.verdicts.SWEEP_CHECKS`), the cheap ones, at every grid point, each a bool column
named by its key in :data:`rmfac.analysis.verdicts.CHECKS`:

- ``run_finite`` (run stays finite): no run of the point diverged;
- ``observer_map_contracts`` (observer error map contracts, eq16; a priori): the reduced observer
  error map of the point's l1..l8 has spectral radius ``observer_radius`` <= 1 - margin
  (:func:`rmfac.analysis.reduced_spectral_radius`);
- ``gamma_contracts`` (gamma contraction along the run, eq21): max_k s(gamma_i(k)) <= 1 - margin
  in every run (``gamma_margin`` = 1 - that maximum, worst seed).

Each scheme is judged by the checks that apply to it (:func:`applicable_checks`): the
``dos-compensation`` and ``mfac`` schemes have no observers, so ``observer_map_contracts`` (and
``observer_radius``) is empty for them ("does not apply"); the PFDL and FFDL control laws add output
and input terms to the compact form's, and eq21's contraction is the compact form's, so
``gamma_contracts`` does not apply to them either (``gamma_margin`` is still written: it measures the
du block of the estimate, but nothing is proved from it). For PFDL/FFDL a sweep checks that the runs
stay finite and measures the bounds; no condition of a proof is checked, and the report says so.

``passes_sweep_checks`` (:data:`rmfac.analysis.verdicts.SWEEP_PASS`) says that every check that applies holds. A point
that passes the sweep checks is **not certified**: "certified" means that every condition of the
proof (:data:`rmfac.analysis.verdicts.REQUIRED`: the graph, the common quadratic norm, the PPJM window,
the eta-mu region, the observer gain box, the DoS assumptions, ...) holds, which only the full
certificate (:func:`rmfac.analysis.certify`, ``rmfac certify``) decides; the report has the certificate
of the best point.

Examples
--------
>>> import rmfac
>>> from rmfac.analysis.sweeps import sweep
>>> sw = sweep(rmfac.paper_scenario("leader-follower", steps=200), {"eta": [0.05, 0.1, 0.2]})
>>> len(sw.rows), sw.columns[2:7]
(3, ['seeds', 'passes_sweep_checks', 'run_finite', 'observer_map_contracts', 'observer_radius'])
"""
from __future__ import annotations

import itertools
import json
import math
import os
import time

import numpy as np
from rmfac.analysis.checks.observer import spectral_radius_over
from rmfac.analysis.serialize import to_json
from rmfac.analysis.verdicts import CHECKS, SWEEP_CHECKS, SWEEP_PASS, SWEEP_PASS_NAME  # noqa: F401 (re-exported)

from rmfac._checks import check_count, check_flag, check_interval, check_real
from rmfac.checkpoint import executor_workers, run_chunks
from rmfac.errors import ScenarioError
from rmfac.files import write_atomic
from rmfac.model import gains as gains_registry
from rmfac.sim.batch import simulate_batch

# the analysis package's map lists sweep; the constants and grid helpers are for the command line and the report
__all__ = ["sweep", "applicable_checks"]


#: the most values one gain of a grid may take (the grid is the product: check_sweep bounds its memory)
MAX_GRID_VALUES = 1_000_000
#: the most points a grid may have (one row each in the CSV)
MAX_GRID_POINTS = 10_000_000
#: the gains a sweep can vary: every scalar gain of the registry (rmfac.model.gains) except the reset thresholds
GAINS = tuple(g for g in gains_registry.NAMES if g not in ("eps1", "eps2"))
#: the keys of the sweep checks (rmfac.analysis.verdicts), in the vocabulary's order
RUN_FINITE, OBSERVER_CONTRACTS, GAMMA_CONTRACTS = SWEEP_CHECKS
#: the checks SWEEP_PASS stands for, by display name
SWEEP_CHECKS_TEXT = ", ".join(CHECKS[k] for k in SWEEP_CHECKS)
#: the bool columns (0 / 1 in the CSV)
BOOL_COLUMNS = (SWEEP_PASS,) + SWEEP_CHECKS
COLUMNS = ("seeds", SWEEP_PASS, RUN_FINITE, OBSERVER_CONTRACTS, "observer_radius", GAMMA_CONTRACTS, "gamma_margin",
           "bound_estimate", "tail_max_xi", "tail_mean_xi", "tail_max_chit", "tail_mean_chit", "tail_rms_tracking",
           "settling_step", "diverged")


def parse_grid(spec: str):
    """``NAME=START:STOP:COUNT`` (COUNT values, ends included) or ``NAME=v1,v2,...`` -> (name, values).

    The values of ``START:STOP:COUNT`` are exactly ``numpy.linspace(START, STOP, COUNT)``, so the command
    line sweeps the grid that the Python API sweeps with the same linspace.

    >>> parse_grid("eta=0.1:0.3:3")
    ('eta', [0.1, 0.2, 0.3])
    >>> parse_grid("l3=1.2:1.9:40")[1][1]
    1.2179487179487178
    >>> parse_grid("l3=1.5,1.9")
    ('l3', [1.5, 1.9])
    """
    if not isinstance(spec, str) or "=" not in spec:
        raise ValueError(f"--grid {spec!r}: expected NAME=START:STOP:COUNT or NAME=v1,v2,...")
    name, rhs = (x.strip() for x in spec.split("=", 1))
    try:
        if ":" in rhs:
            parts = rhs.split(":")
            if len(parts) != 3:
                raise ValueError
            start, stop, count = float(parts[0]), float(parts[1]), parts[2]
            if not count.strip().lstrip("-").isdigit():
                raise ValueError
            count = int(count)
            if count < 1:
                raise ValueError(f"--grid {spec}: COUNT = {count}, expected at least 1")
            if count > MAX_GRID_VALUES:
                raise ValueError(f"--grid {spec}: COUNT = {count}, more than {MAX_GRID_VALUES} values of one gain")
            values = np.linspace(start, stop, count).tolist() if count > 1 else [start]
        else:
            values = [float(v) for v in rhs.split(",") if v.strip()]
            if not values:
                raise ValueError
    except ValueError as e:
        if str(e).startswith("--grid"):
            raise
        raise ValueError(f"--grid {spec}: expected NAME=START:STOP:COUNT or NAME=v1,v2,... with numbers") from None
    return name, [float(v) for v in values]      # exactly numpy.linspace (the API's grid), never rounded


def validate_grid(grid: dict) -> dict:
    """Names among :data:`GAINS`, at least one value each, every value in range; before any work."""
    if not grid:
        raise ValueError("grid: expected at least one gain to sweep")
    out = {}
    for name, values in grid.items():
        if name not in GAINS:
            raise ValueError(f"--grid {name}: unknown gain {name!r} (expected one of {', '.join(GAINS)})")
        vals = list(np.atleast_1d(np.asarray(values, dtype=float)))
        if not vals:
            raise ValueError(f"--grid {name}: no values")
        for v in vals:
            try:
                check_interval(float(v), f"--grid {name}: value", gains_registry.GAINS[name].accepted)
            except ScenarioError as e:
                raise ValueError(str(e)) from None
        out[name] = [float(v) for v in vals]
    return out


class SweepResult:
    """Rows (one dict per grid point, columns ``point``, the gains, then :data:`rmfac.analysis.sweeps.COLUMNS`) and
    settings."""

    def __init__(self, rows, settings):
        self.rows = rows
        self.settings = settings

    @property
    def columns(self):
        return ["point"] + list(self.settings["grid"]) + list(COLUMNS)

    def csv_text(self) -> str:
        lines = [",".join(self.columns)]
        for r in self.rows:
            lines.append(",".join(_cell(r[c]) for c in self.columns))
        return "\n".join(lines) + "\n"

    def save(self, csv_path):
        """Write ``SWEEP.csv`` and ``SWEEP.json`` (same basename) atomically."""
        csv_path = os.fspath(csv_path)
        if os.path.splitext(csv_path)[1].lower() != ".csv":
            raise ValueError(f"csv_path: {csv_path!r}: expected a file name ending in .csv (the .json goes beside it)")
        json_path = os.path.splitext(csv_path)[0] + ".json"
        write_atomic(csv_path, self.csv_text())
        write_atomic(json_path, json.dumps({"settings": self.settings, "rows": [to_json(r) for r in self.rows]},
                                           indent=1) + "\n")
        return csv_path, json_path

    def best(self, key="tail_mean_xi"):
        ok = [r for r in self.rows if r["diverged"] == 0 and not math.isnan(r[key])]
        return min(ok, key=lambda r: r[key]) if ok else None


def _cell(v):
    if v is None:                      # a check that does not apply to the scheme
        return ""
    if isinstance(v, bool):
        return str(int(v))
    if isinstance(v, float):
        return "" if math.isnan(v) else ("inf" if math.isinf(v) else repr(v))
    return str(v)


def applicable_checks(controller) -> dict:
    """Which sweep checks apply to a controller: check key -> None (it applies) or why it does not.

    Parameters
    ----------
    controller : rmfac.Controller
        The scenario's controller (its ``scheme`` and ``form``).

    Returns
    -------
    dict
        One entry per key of :data:`rmfac.analysis.verdicts.SWEEP_CHECKS`, in that order.

    Examples
    --------
    >>> import rmfac
    >>> from rmfac.analysis.sweeps import applicable_checks
    >>> applicable_checks(rmfac.Controller())
    {'run_finite': None, 'observer_map_contracts': None, 'gamma_contracts': None}
    >>> applicable_checks(rmfac.Controller(scheme="mfac"))["observer_map_contracts"]
    'the mfac scheme has no observers'
    """
    form = controller.form.upper()
    return {RUN_FINITE: None,
            OBSERVER_CONTRACTS: None if controller.scheme == "resilient" else
            f"the {controller.scheme} scheme has no observers",
            GAMMA_CONTRACTS: None if controller.form == "cfdl" else
            f"eq21's contraction is the compact form's (CFDL); the {form} control law adds output and input terms "
            "that no check here bounds"}


def _run_points(scenario, overrides, seeds, mean_on, mean_off):
    """One chunk of variants (module-level, so that process pools and dask can pickle it)."""
    out = simulate_batch(scenario, overrides=overrides, seeds=seeds, metrics_only=True,
                         dos_mean_on=mean_on, dos_mean_off=mean_off)
    return out.metrics


def sweep(scenario, grid, seeds=0, margin=0.01, executor=None, points_per_task=None, progress=None,
          dos_mean_on=20.0, dos_mean_off=150.0, scenario_file=None, checkpoint=None, resume=False) -> SweepResult:
    """Run ``scenario`` over the grid of gains.

    Parameters
    ----------
    scenario : rmfac.Scenario
    grid : dict
        Gain name -> values (the Cartesian product is swept, in the order given).
    seeds : int
        S > 0: every point runs S seeded random DoS schedules (seeds 0..S-1) and the measured
        figures are averaged over them (the bound estimate and gamma margin take the worst seed);
        0: the scenario's own DoS, one run per point.
    margin : float
        Contraction margin c of the sweep checks (observer map and gamma).
    executor : optional
        Anything with ``submit(fn, *args)`` (concurrent.futures executors, dask ``Client``).
    points_per_task : int, optional
        Grid points per task (default: the grid split in about 4 tasks per worker, or all at once).
    progress : callable(done, total), optional
        Called with the number of grid points done.
    dos_mean_on, dos_mean_off : float
        Mean jammed and received run lengths (steps) of the random DoS schedules (with ``seeds`` > 0).
    scenario_file : str, optional
        The scenario's file, recorded in the settings (the report rebuilds the scenario from them).
    checkpoint : str or path-like, optional
        A folder (:class:`rmfac.checkpoint.Checkpoint`) where every chunk of grid points is saved as
        it completes; the grid then runs in chunks of about 1/20 of it (or ``points_per_task``) even
        in one process. Remove it once the result is saved (``rmfac sweep`` does).
    resume : bool
        Continue from ``checkpoint`` (made with the same arguments): the chunks saved there are
        loaded, the others computed; the result equals that of an uninterrupted sweep.

    Returns
    -------
    SweepResult
        ``rows`` (one dict per grid point: ``point``, the gains, then :data:`rmfac.analysis.sweeps.COLUMNS`),
        ``settings``;
        ``save(csv_path)`` writes the CSV and the JSON beside it.

    Examples
    --------
    >>> import rmfac
    >>> from rmfac.analysis.sweeps import SWEEP_PASS, sweep
    >>> sw = sweep(rmfac.paper_scenario("leader-follower", steps=200), {"eta": [0.1], "mu": [0.5, 2.0]})
    >>> [(r["eta"], r["mu"]) for r in sw.rows], sw.settings["runs"]
    ([(0.1, 0.5), (0.1, 2.0)], 2)
    >>> sorted(set(r[SWEEP_PASS] for r in sw.rows) - {True, False})
    []
    """
    grid = validate_grid(grid)
    check_count(seeds, "seeds", 0, "a number of seeds >= 0")
    check_real(margin, "margin", 0, 1, hi_open=True)
    applies = applicable_checks(scenario.controller)
    resume = check_flag(resume, "resume")
    names = list(grid)
    P = math.prod(len(grid[n]) for n in names)
    if P > MAX_GRID_POINTS:
        raise ValueError(f"grid: {P} points ({' x '.join(str(len(grid[n])) for n in names)}), more than "
                         f"{MAX_GRID_POINTS}: sweep fewer values (or split the grid over several sweeps)")
    points = list(itertools.product(*(grid[n] for n in names)))
    P, S = len(points), int(seeds)
    reps = max(S, 1)
    values = np.array(points, dtype=float).reshape(P, len(names))
    overrides = {n: np.repeat(values[:, j], reps) for j, n in enumerate(names)}
    seed_arr = np.tile(np.arange(S, dtype=np.int64), P) if S else None
    # the a priori part: the reduced observer map of each point's l1..l8
    base_l = np.asarray(scenario.controller.l if scenario.controller.l is not None else np.zeros(8), dtype=float)
    L = np.tile(base_l, (P, 1))
    for j, n in enumerate(names):
        if n.startswith("l"):
            L[:, int(n[1:]) - 1] = values[:, j]
    radius = np.asarray(spectral_radius_over(L), dtype=float).reshape(P)
    t0 = time.perf_counter()
    if points_per_task is None:
        workers = executor_workers(executor)
        points_per_task = max(1, math.ceil(P / (4 * workers))) if executor is not None else \
            max(1, math.ceil(P / 20)) if checkpoint is not None else P
    check_count(points_per_task, "points_per_task", 1, "a whole number >= 1")
    from rmfac.memory import check_sweep

    check_sweep(scenario, P, S, points_per_task, columns=40)   # the largest chunk must fit in memory
    chunks = [(lo, min(P, lo + points_per_task)) for lo in range(0, P, points_per_task)]
    cp = None
    if checkpoint is not None:
        from rmfac import __version__
        from rmfac.checkpoint import Checkpoint

        def cp():             # made by run_chunks once the work is known to be sendable to the executor
            return Checkpoint(checkpoint, "sweep", {
                "scenario": scenario.to_dict(), "grid": grid, "seeds": S, "margin": float(margin),
                "dos_mean_on": float(dos_mean_on), "dos_mean_off": float(dos_mean_off),
                "points_per_task": int(points_per_task), "version": __version__}, chunks=len(chunks), resume=resume)
    elif resume:
        raise ValueError("resume: True needs a checkpoint folder (checkpoint=PATH)")

    def task(j):
        sl = slice(chunks[j][0] * reps, chunks[j][1] * reps)
        return _run_points, (scenario, {n: v[sl] for n, v in overrides.items()},
                             None if seed_arr is None else seed_arr[sl], dos_mean_on, dos_mean_off)

    sizes = [hi - lo for lo, hi in chunks]
    metrics = run_chunks(sizes, task, checkpoint=cp, progress=progress, executor=executor,
                         lengths=[s * reps for s in sizes])
    m = {k: np.concatenate([c[k] for c in metrics]).reshape(P, reps) for k in metrics[0]}
    rows = []
    with np.errstate(invalid="ignore"), _quiet_nanmean():
        for p in range(P):
            div = ~np.isnan(m["diverged_at"][p])
            gam = np.nanmax(m["max_gamma_radius"][p]) if not np.all(np.isnan(m["max_gamma_radius"][p])) else np.nan
            row = {"point": p, **{n: float(values[p, j]) for j, n in enumerate(names)}, "seeds": S}
            checks = {RUN_FINITE: bool(not div.any()), OBSERVER_CONTRACTS: bool(radius[p] <= 1 - margin),
                      GAMMA_CONTRACTS: bool(not div.any() and gam <= 1 - margin)}
            checks = {k: (v if applies[k] is None else None) for k, v in checks.items()}   # None: does not apply
            row[SWEEP_PASS] = all(v for v in checks.values() if v is not None)
            row.update(checks)
            row.update(observer_radius=float(radius[p]) if applies[OBSERVER_CONTRACTS] is None else math.nan,
                       gamma_margin=float(1 - gam),
                       bound_estimate=float(np.max(m["bound_estimate"][p])))
            for k in ("tail_max_xi", "tail_mean_xi", "tail_max_chit", "tail_mean_chit", "tail_rms_tracking"):
                row[k] = float(np.nanmean(m[k][p]))
            st = m["settling_step"][p]
            row["settling_step"] = float(np.mean(st)) if not np.isnan(st).any() else float("nan")
            row["diverged"] = float(np.mean(div))
            rows.append(row)
    from rmfac import __version__

    settings = {"scenario_file": scenario_file, "scenario": scenario.to_dict(), "grid": grid, "seeds": S,
                "checks": {k: "applies" if why is None else f"does not apply: {why}" for k, why in applies.items()},
                "margin": float(margin), "dos_mean_on": float(dos_mean_on), "dos_mean_off": float(dos_mean_off),
                "version": __version__, "elapsed_s": time.perf_counter() - t0, "runs": P * reps,
                "tasks": len(chunks), "executor": None if executor is None else type(executor).__name__}
    return SweepResult(rows, settings)


class _quiet_nanmean:
    def __enter__(self):
        import warnings

        self._w = warnings.catch_warnings()
        self._w.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *a):
        return self._w.__exit__(*a)
