"""rgflow.plot: flow-diagram figures of the RG of stress constraints (matplotlib only).

Every public plot function takes ``ax=`` (or ``axes=`` for small multiples) and returns
``(fig, ax)``; figures are created without pyplot (nothing is shown, nothing global is kept).

* :func:`plot_constraint_plane` -- the d = 2 constraint plane RP^2 as an equal-area disk
  (:mod:`rgflow.plot.projection`) with populations as densities, by generation.
* :func:`plot_distributions` -- chi (logit axis), theta and the hyperbolic fraction against
  generation.
* :func:`plot_scan_summary` -- contraction and drift against eps, CIs and verdicts.
* :func:`plot_moment_flow` -- (fluctuation spread, off-set mean) per generation with the
  second-order recursion of :mod:`rgflow.moments` behind the Monte Carlo points.
* :func:`plot_cobweb` -- return map of a scalar (median chi) with fixed points marked.
* :func:`plot_stability_table` -- the stability table (fixed point x perturbation x schedule):
  colour = growth rate, mark = verdict; :func:`plot_growth` -- log observable per generation
  of a growth-rate run with its fitted rate and trusted horizon.
* :func:`scan_figures` -- the standard set of figures of a scan result file; what it returns
  (a :class:`rgflow.plot.figures.Figures`) also names, in ``.skipped``, every figure of the set
  not written, with the reason.

What a figure says of the data (verdicts, limits, population sizes, shares outside a zoom) is
read from the data it shows: the verdicts from the scan file (:mod:`rgflow.verdicts`), never a
fixed phrase.

The plots only draw: what they show is computed by :mod:`rgflow.moments` (moment trajectories,
the recursion, population histories) and read from scan results by :mod:`rgflow.results`;
:func:`moment_trajectory`, :func:`population_history` and the schema names
(:data:`SCAN_FORMAT`, :func:`check_scan` of :mod:`rgflow.scan.dataset`, :func:`open_scan` of
:mod:`rgflow.scan.store`) are re-exported here.
"""

# the analysis and schema names are re-exported for callers of rgflow.plot; they live in the core
from rgflow.moments import moment_trajectory
from rgflow.plot._style import save
from rgflow.plot.cobweb import plot_cobweb
from rgflow.plot.distributions import plot_distributions
from rgflow.plot.figures import scan_figures
from rgflow.plot.moments import plot_moment_flow
from rgflow.plot.plane import plot_constraint_plane
from rgflow.plot.scan import plot_scan_summary
from rgflow.plot.stability import plot_growth, plot_stability_table
from rgflow.pool.history import population_history
from rgflow.scan.dataset import SCAN_FORMAT, check_scan
from rgflow.scan.store import open_scan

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
    "plot_growth",
    "plot_stability_table",
    "population_history",
    "save",
    "scan_figures",
]
