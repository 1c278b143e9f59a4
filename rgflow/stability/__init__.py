"""Growth rates of perturbations of the pool flow (core numerics: no printing, files or plots).

* :func:`growth_rates` -- per kick size, the growth rate per generation of the log median of
  an observable (distance to the invariant set, width, mean offset), its standard error over
  replicas, the fitted window, the trusted horizon (N vs N/4) and the linear-regime verdict.
* :func:`chart_moments` -- mean and covariance per generation of chart coordinates centred at
  a base constraint (the quantities of the exact second-order drift recursions of
  :mod:`symbolic.stability` / :mod:`symbolic.drift`).
* :func:`fresh_parent_rate` -- an independent single-step estimate of a growth rate: fresh
  pairs drawn from the kicked law, joined once.
"""

from rgflow.stability.charts import chart_coordinates, chart_moments
from rgflow.stability.growth import (
    HORIZON_Z,
    KICK_PARAMETERS,
    LINEAR_DECADES,
    LINEAR_Z,
    OBSERVABLES,
    RATE_RESOLUTION,
    fresh_parent_rate,
    growth_rates,
    replica_seed,
)

__all__ = [
    "HORIZON_Z",
    "KICK_PARAMETERS",
    "LINEAR_DECADES",
    "LINEAR_Z",
    "OBSERVABLES",
    "RATE_RESOLUTION",
    "chart_coordinates",
    "chart_moments",
    "fresh_parent_rate",
    "growth_rates",
    "replica_seed",
]
