"""The pool Monte Carlo (population dynamics) and the hierarchical lattice mode.

* :func:`run_pool` (:mod:`rgflow.pool.run`): iterate an ensemble for some generations and
  return a :class:`PoolResult` (:mod:`rgflow.pool.result`);
* :mod:`rgflow.pool.step`: one generation (pairs, joins, the lattice), joining schedules;
* :mod:`rgflow.pool.statistics`: the per-generation quantile statistics;
* :mod:`rgflow.pool.setup`: validation, provenance, the initial population;
* :mod:`rgflow.pool.resume`: checkpoints and resumption.
"""

from rgflow.pool.result import PoolResult
from rgflow.pool.run import run_pool

__all__ = ["PoolResult", "run_pool"]
