"""rgflow.plot: flow-diagram figures of the RG of stress constraints (matplotlib only).

Every public plot function takes ``ax=`` (or ``axes=`` for small multiples) and returns
``(fig, ax)``; figures are created without pyplot (nothing is shown, nothing global is kept).

* :func:`plot_constraint_plane` -- the d = 2 constraint plane RP^2 as an equal-area disk
  (:mod:`rgflow.plot.projection`) with populations as densities, by generation.
* :func:`plot_distributions` -- chi (logit axis), theta and the hyperbolic fraction against
  generation.
* :func:`plot_scan_summary` -- contraction and drift against eps, CIs and verdicts.
* :func:`plot_moment_flow` -- (fluctuation spread, off-set mean) per generation with the
  second-order recursion of :mod:`symbolic.stability` behind the Monte Carlo points.
* :func:`plot_cobweb` -- return map of a scalar (median chi) with fixed points marked.
* :func:`scan_figures` -- the standard set of figures of a scan result file.
"""

from rgflow.plot.cobweb import plot_cobweb
from rgflow.plot.data import SCAN_FORMAT, check_scan, open_scan, population_history
from rgflow.plot.distributions import plot_distributions
from rgflow.plot.figures import scan_figures
from rgflow.plot.moments import moment_trajectory, plot_moment_flow
from rgflow.plot.plane import plot_constraint_plane
from rgflow.plot.scan import plot_scan_summary

__all__ = [
    "SCAN_FORMAT",
    "check_scan",
    "moment_trajectory",
    "open_scan",
    "plot_cobweb",
    "plot_constraint_plane",
    "plot_distributions",
    "plot_moment_flow",
    "plot_scan_summary",
    "population_history",
    "scan_figures",
]
