"""Stability scans: a grid of pool runs, their replicas, fitted rates and verdicts.

A scan is a function of its :class:`ScanSpec` alone: :func:`run_scan` returns a labelled
``xarray.Dataset`` with one verdict per grid point.  The package, from the bottom up:

* :mod:`rgflow.scan.spec`: the parameters and units of work (``ScanSpec``, ``GridPoint``,
  ``Task``) and their checks;
* :mod:`rgflow.scan.tasks`: budgets, the task list, one task's run;
* :mod:`rgflow.scan.fit`: fixed-window fits and the point's verdict;
* :mod:`rgflow.scan.dataset`: the results schema and the Dataset's assembly;
* :mod:`rgflow.scan.store`: the output folder (task files, claims, ``results.nc``);
* :mod:`rgflow.scan.execute`: running tasks locally or on a dask cluster;
* :mod:`rgflow.scan.run`: :func:`run_scan` and escalation.
"""

from rgflow.scan.run import ScanPlan, checked_spec, run_scan
from rgflow.scan.spec import LIMITS, POOLS, ScanSpec

__all__ = ["LIMITS", "POOLS", "ScanPlan", "ScanSpec", "checked_spec", "run_scan"]
