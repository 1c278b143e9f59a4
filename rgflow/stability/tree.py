"""Growth rates without resampling: every member a join tree of independent fresh draws.

The pool draws its parents with replacement, so after ``g`` generations its members share
ancestors (``rgflow.pool.genealogy``), and for a heavy-tailed law the trust criterion
(``rgflow.trust.TRUST_RULES``) ends the horizon at about ``log2 N - 8`` generations.  The
*tree route* has no shared ancestry at all: ``2^G M`` members are drawn afresh and joined in
disjoint pairs, generation after generation (one normal per generation, drawn from the
schedule's law, as in the pool), so that generation ``g`` holds ``2^(G-g) M`` members, each the
composite of its own ``2^g`` independent draws.  Every generation is then an exact sample of
the map's law at ``g`` (of the schedule's one realisation of normals), with no finite-population
bias, only the sampling noise of fewer and fewer members; the price is memory and the number
of generations (``G <= log2(memory / member)``).  It is the pool's rate checked by a route
that shares nothing with the pool's resampling: lattice mode is the same idea with the
spatial pairing of a grid, but only for the axis-aligned ``alternating`` schedule.

Pure numerics: no printing, files or plots.
"""

from __future__ import annotations

import json
import math
from typing import Any, Final

import numpy as np
import xarray as xr

from rgflow import ensembles
from rgflow._version import __version__
from rgflow.blockmap import combine_rows
from rgflow.checks import int_in
from rgflow.errors import InputError
from rgflow.pool.result import QUANTILE_MEDIAN
from rgflow.pool.statistics import population_statistics
from rgflow.pool.step import schedule_normal
from rgflow.stability.growth import (
    INVARIANT_SETS,
    KICK_PARAMETERS,
    ROUNDING_FLOOR,
    _mean_se,
    _slope,
    replica_seed,
)

#: Leaves per replica at most (d = 3 canonical rows: 144 bytes each, two buffers).
MAX_LEAVES: Final = 2**23
#: Members left at the last generation at least (the median of fewer is too noisy to fit).
MIN_MEMBERS: Final = 64

TREE_RULE: Final = (
    "rate = mean over replicas of the least-squares slope of log(median distance to the "
    "invariant set) on the window [start, stop]; generation g holds 2^(G-g) M members, each "
    "joined from its own 2^g independent fresh draws (no resampling: no shared ancestry, no "
    "genealogy bound); members whose join changes rank are dropped and counted; se = "
    "std(ddof=1) / sqrt(replicas)"
)


#: Observables of the tree route, log median per generation: the pool's statistics
#: (``rgflow.pool.statistics``) and ``pair_distance``, the projector distance
#: ``||P_a - P_b||_F`` between independent members (consecutive pairs): a width that needs no
#: reference point (no median constraint, no chart), so that its estimator is unbiased at every
#: member count, for narrow clouds and broad laws alike.
TREE_OBSERVABLES: Final = ("distance_fpa", "distance_pressureless", "distance_median",
                           "chart_spread", "pair_distance")


def pair_distances(rows: np.ndarray) -> np.ndarray:
    """``||P_a - P_b||_F`` of the consecutive pairs ``(0, 1), (2, 3), ...`` of canonical rows
    (orthonormal: ``||P_a - P_b||_F^2 = 2c - 2 ||Q_a Q_b^T||_F^2``)."""
    half = rows.shape[0] // 2
    a, b = rows[0 : 2 * half : 2], rows[1 : 2 * half : 2]
    overlap = np.einsum("nci,ndi->ncd", a, b)
    c = rows.shape[1]
    return np.sqrt(np.maximum(2.0 * c - 2.0 * np.sum(overlap * overlap, axis=(1, 2)), 0.0))


def _checked(dim, ensemble, generations, members, replicas, window, kick=None):
    if dim not in (2, 3) or isinstance(dim, bool):
        raise InputError(f"dim: must be 2 or 3, got {dim!r}")
    if ensemble not in ensembles.DRAWN_ENSEMBLES:
        raise InputError(f"ensemble: expected one of {', '.join(ensembles.DRAWN_ENSEMBLES)}, "
                         f"got {ensemble!r}")
    if kick is not None and not (isinstance(kick, (int, float)) and math.isfinite(kick)
                                 and kick > 0):
        raise InputError(f"kick: expected a positive finite number, got {kick!r}")
    for name, value, low in (("generations", generations, 2), ("members", members, MIN_MEMBERS),
                             ("replicas", replicas, 2)):
        int_in(name, value, low)
    leaves = members * 2**generations
    if leaves > MAX_LEAVES:
        raise InputError(f"generations: members * 2^generations = {leaves} fresh draws exceed "
                         f"{MAX_LEAVES}; lower generations or members")
    start, stop = (dim, generations) if window is None else (int(window[0]), int(window[1]))
    if not 0 <= start < stop <= generations:
        raise InputError(f"window: expected 0 <= start < stop <= {generations}, got {window!r}")
    return leaves, start, stop


def _tree_logs(dim: int, ensemble: str, schedule: str, generations: int, leaves: int,
               replicas: int, seed: int, normal: int | None, params: dict[str, Any]
               ) -> tuple[np.ndarray, np.ndarray]:
    """Log median of every :data:`TREE_OBSERVABLES` ``(observable, replica, generation)`` and
    the members dropped (rank-changing joins) ``(replica, generation)``."""
    logs = np.full((len(TREE_OBSERVABLES), replicas, generations + 1), np.nan)
    dropped = np.zeros((replicas, generations + 1), dtype=np.int64)
    median = QUANTILE_MEDIAN
    for r in range(replicas):
        run_seed = replica_seed(seed, 0, r, 3)
        rows = ensembles.draw_ensemble(dim, ensemble, leaves, run_seed, **params)

        def normal_of(generation: int, run_seed: int = run_seed):
            return schedule_normal(schedule, dim, generation, run_seed, normal)

        for g in range(generations + 1):
            if g > 0:
                # disjoint consecutive pairs: the draws are independent, so any fixed pairing
                # is a fair one
                rows, _report = combine_rows(rows[0::2], rows[1::2], normal_of(g), dim)
                bad = ~np.all(np.isfinite(rows.reshape(rows.shape[0], -1)), axis=1)
                dropped[r, g] = int(bad.sum())
                if bad.any():
                    rows = np.ascontiguousarray(rows[~bad])
            stats = population_statistics(rows, dim, normal_of(max(g, 1)), normal_of(g + 1))
            for k, name in enumerate(TREE_OBSERVABLES):
                value = (float(np.median(pair_distances(rows))) if name == "pair_distance"
                         else float(stats[name][median]))
                logs[k, r, g] = math.log(max(value, 0.0) or 1e-300)
    return logs, dropped


def _fit(logs: np.ndarray, start: int, stop: int) -> tuple[float, float, np.ndarray, int]:
    """Rate, se, replica rates and window stop (cut at the rounding floor)."""
    gens = np.arange(logs.shape[1])
    floor = math.log(ROUNDING_FLOOR)
    above = np.all(logs >= floor, axis=0)
    last_ok = logs.shape[1] - 1 if np.all(above) else int(np.argmin(above)) - 1
    w_stop = min(stop, last_ok)
    sel = (gens >= start) & (gens <= w_stop)
    replica_rate = np.array([_slope(gens[sel], row[sel]) for row in logs])
    if w_stop < start + 1 or not np.all(np.isfinite(replica_rate)):
        return math.nan, math.nan, replica_rate, w_stop
    mean, se = _mean_se(replica_rate)
    return float(mean), float(se), replica_rate, w_stop


def tree_rates(
    dim: int,
    ensemble: str,
    schedule: str,
    kick: float,
    *,
    generations: int,
    members: int,
    replicas: int,
    seed: int,
    window: tuple[int, int] | None = None,
    kick_parameter: str | None = None,
    normal: int | None = None,
    **ensemble_params: Any,
) -> xr.Dataset:
    """Growth rate of the log median distance to the invariant set by the tree route.

    Parameters
    ----------
    dim : {2, 3}
    ensemble : {"near_fpa", "near_pressureless", "fpa_random_axes"}
    schedule : {"alternating", "fixed", "random_axis", "random_direction"}
        One normal per generation, the pool's (``rgflow.pool.step.schedule_normal`` with the
        replica's seed).
    kick : float
        Value of ``kick_parameter`` (default: the ``distance`` kick of
        ``rgflow.stability.KICK_PARAMETERS``, the noise ``eps``).
    generations : int
        Generations ``G``; ``2^G members`` fresh draws per replica.
    members : int
        Members ``M`` left at generation ``G`` (at least :data:`MIN_MEMBERS`).
    replicas : int
        Independent trees (>= 2); replica ``r`` draws with ``replica_seed(seed, 0, r, 3)``.
    seed : int
    window : (int, int), optional
        Fit window ``[start, stop]`` (default ``[dim, generations]``).
    kick_parameter, normal, **ensemble_params
        As in :func:`rgflow.stability.growth_rates`.

    Returns
    -------
    xarray.Dataset
        ``rate``, ``rate_error``, ``replica_rate``, ``log_observable`` (replica, generation),
        ``members`` (generation), ``dropped`` (replica, generation); rule and parameters in
        ``attrs``.
    """
    if ensemble not in KICK_PARAMETERS:
        raise InputError(f"ensemble: the tree route's kicks need one of "
                         f"{', '.join(KICK_PARAMETERS)}, got {ensemble!r}")
    leaves, start, stop = _checked(dim, ensemble, generations, members, replicas, window, kick)
    kick_parameter = kick_parameter or KICK_PARAMETERS[ensemble]["distance"]
    params = ensembles.check_parameters(ensemble, {**ensemble_params, kick_parameter: kick})
    logs_all, dropped = _tree_logs(dim, ensemble, schedule, generations, leaves, replicas,
                                   seed, normal, params)
    logs = logs_all[TREE_OBSERVABLES.index(f"distance_{INVARIANT_SETS[ensemble]}")]
    rate, rate_error, replica_rate, w_stop = _fit(logs, start, stop)
    gens = np.arange(generations + 1)
    ds = xr.Dataset(
        {
            "rate": ((), rate),
            "rate_error": ((), rate_error),
            "window_start": ((), start),
            "window_stop": ((), w_stop),
            "replica_rate": (("replica",), replica_rate),
            "log_observable": (("replica", "generation"), logs),
            "members": (("generation",), members * 2 ** (generations - gens)),
            "dropped": (("replica", "generation"), dropped),
        },
        coords={"replica": np.arange(replicas), "generation": gens},
    )
    ds.attrs.update({
        "dim": dim, "ensemble": ensemble, "schedule": schedule, "kick": float(kick),
        "kick_parameter": kick_parameter, "generations": generations, "members": members,
        "replicas": replicas, "seed": seed, "normal": json.dumps(normal),
        "ensemble_params": json.dumps(params),
        "requested_window": json.dumps([start, stop]), "rate_rule": TREE_RULE,
        "route": "tree (no resampling)", "rgflow_version": __version__,
    })
    return ds


def tree_law_rates(
    dim: int,
    ensemble: str,
    schedule: str,
    *,
    generations: int,
    members: int,
    replicas: int,
    seed: int,
    window: tuple[int, int] | None = None,
    normal: int | None = None,
    **ensemble_params: Any,
) -> xr.Dataset:
    """Growth rates of an unkicked law's own observables by the tree route.

    The tree-route counterpart of :func:`rgflow.stability.law_rates`, for laws whose pool
    horizon is the genealogy bound: every :data:`TREE_OBSERVABLES` (``pair_distance`` is the
    reference-free width, ``distance_median`` the width to the median constraint,
    ``chart_spread`` the spread of chart coordinates in the joining chart).  Arguments
    as in :func:`tree_rates`, without the kick.

    Returns
    -------
    xarray.Dataset
        Dim ``observable``: ``rate``, ``rate_error``, ``final`` (median at the window's end,
        replica mean), ``log_observable`` (observable, generation, replica means); scalars
        ``window_start``; ``window_stop`` per observable.
    """
    leaves, start, stop = _checked(dim, ensemble, generations, members, replicas, window)
    params = ensembles.check_parameters(ensemble, ensemble_params)
    logs, dropped = _tree_logs(dim, ensemble, schedule, generations, leaves, replicas, seed,
                               normal, params)
    k_n = len(TREE_OBSERVABLES)
    rate, rate_error, final = (np.full(k_n, np.nan) for _ in range(3))
    w_stop = np.zeros(k_n, dtype=int)
    for k in range(k_n):
        rate[k], rate_error[k], _, w_stop[k] = _fit(logs[k], start, stop)
        final[k] = float(np.mean(np.exp(logs[k, :, max(w_stop[k], 0)])))
    gens = np.arange(generations + 1)
    ds = xr.Dataset(
        {
            "rate": (("observable",), rate),
            "rate_error": (("observable",), rate_error),
            "final": (("observable",), final),
            "window_start": ((), start),
            "window_stop": (("observable",), w_stop),
            "log_observable": (("observable", "generation"), logs.mean(axis=1)),
            "members": (("generation",), members * 2 ** (generations - gens)),
            "dropped": (("generation",), dropped.sum(axis=0)),
        },
        coords={"observable": list(TREE_OBSERVABLES), "generation": gens},
    )
    ds.attrs.update({
        "dim": dim, "ensemble": ensemble, "schedule": schedule, "generations": generations,
        "members": members, "replicas": replicas, "seed": seed, "normal": json.dumps(normal),
        "ensemble_params": json.dumps(params), "requested_window": json.dumps([start, stop]),
        "rate_rule": TREE_RULE.replace("median distance to the invariant set", "median "
                                       "observable"),
        "route": "tree (no resampling)", "rgflow_version": __version__,
    })
    return ds
