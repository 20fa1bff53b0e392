"""The defaults that belong to no one module: the metric settings every engine, result, figure and
analysis shares, and the divergence threshold.

Examples
--------
>>> from rmfac import defaults
>>> defaults.TAIL, defaults.SETTLING_TOL, defaults.DIVERGENCE_LIMIT
(0.2, 0.2, 1000000.0)
"""

__all__ = ["TAIL", "SETTLING_TOL", "DIVERGENCE_LIMIT"]

#: The default tail fraction of the metrics (0.2: the last 20 % of the steps): ``tail`` of
#: :func:`rmfac.simulate_batch` and :meth:`rmfac.Result.metric_values`.
TAIL = 0.2

#: The default settling threshold of ``settling_step`` (``tol`` of :func:`rmfac.simulate_batch` and
#: :meth:`rmfac.Result.metric_values`).
SETTLING_TOL = 0.2

#: A run diverges at the first step with a non-finite output or one with ``|y| >`` this.
DIVERGENCE_LIMIT = 1e6
