"""Growth rates of perturbations of the pool flow (core numerics: no printing, files or plots).

* :func:`growth_rates` -- per kick size, the growth rate per generation of the log median of
  an observable (distance to the invariant set, width, mean offset), its standard error over
  replicas, the fitted window, the trusted horizon (``rgflow.trust``) and the linear-regime verdict.
* :func:`law_rates` -- the growth rates of an unkicked law's own width and distances to the
  invariant sets: a fixed law (a distribution, not a point) holds its width.
* :func:`chart_moments` -- mean and covariance per generation of chart coordinates centred at
  a base constraint (the quantities of the exact second-order drift recursions of
  :mod:`symbolic.stability` / :mod:`symbolic.drift`).
* :func:`fresh_parent_rate` -- an independent single-step estimate of a growth rate: fresh
  pairs drawn from the kicked law, joined once.
* :func:`stability_table` -- every fixed point x perturbation x schedule (:data:`TABLE_CASES`)
  as one Dataset, with its verdicts (``rgflow stability`` on the command line).
* :func:`tree_rates` -- the growth rate without resampling: every member a join tree of its own
  fresh draws (no shared ancestry, so no genealogy bound on heavy-tailed laws).
"""

from rgflow.stability.charts import chart_coordinates, chart_moments
from rgflow.stability.growth import (
    KICK_PARAMETERS,
    LAW_RATE_OBSERVABLES,
    LINEAR_DECADES,
    LINEAR_Z,
    OBSERVABLES,
    RATE_RESOLUTION,
    fresh_parent_rate,
    growth_rates,
    law_rates,
    replica_seed,
)
from rgflow.stability.table import TABLE_CASES, TABLE_RULE, Case, stability_table
from rgflow.stability.tree import TREE_OBSERVABLES, TREE_RULE, tree_law_rates, tree_rates

__all__ = [
    "KICK_PARAMETERS",
    "LINEAR_DECADES",
    "LINEAR_Z",
    "OBSERVABLES",
    "RATE_RESOLUTION",
    "chart_coordinates",
    "chart_moments",
    "LAW_RATE_OBSERVABLES",
    "fresh_parent_rate",
    "law_rates",
    "growth_rates",
    "replica_seed",
    "Case",
    "TABLE_CASES",
    "TABLE_RULE",
    "stability_table",
    "tree_law_rates",
    "tree_rates",
    "TREE_OBSERVABLES",
    "TREE_RULE",
]
