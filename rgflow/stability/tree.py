"""Growth rates without resampling: every member a join tree of independent fresh draws.

The pool draws its parents with replacement, so after ``g`` generations its members share
ancestors (``rgflow.pool.genealogy``), and a heavy-tailed law drifts once replica pools stop
agreeing (``rgflow.trust``).  The *tree route* has no shared ancestry at all: each of
``members`` top-level blocks is a full binary join tree of ``2^G`` fresh draws, streamed depth
first by :func:`rgflow.tree.run_tree` (memory ``O(G)``, not ``O(2^G)``), one normal per
generation from the schedule's law as in the pool.  Generation ``g`` has ``members 2^(G-g)``
nodes, each the composite of its own ``2^g`` independent draws, of which a sample chosen by
position enters the statistics: an exact sample of the map's law at ``g`` (of the schedule's
one realisation of normals), with no finite-population bias, only sampling noise.  It is the
pool's rate checked by a route that shares nothing with the pool's resampling; a block after
``g`` generations holds ``2^g`` grains, so ``G = 30`` is a packing of 10^9 grains.

Pure numerics: no printing, files or plots.
"""

from __future__ import annotations

import json
import math
from typing import Any, Final

import numpy as np
import xarray as xr

from rgflow import ensembles
from rgflow import verdicts as vd
from rgflow._version import __version__
from rgflow.checks import int_in
from rgflow.errors import InputError
from rgflow.pool.result import QUANTILE_MEDIAN
from rgflow.pool.trace import member_trace, pair_distance
from rgflow.stability.growth import (
    INVARIANT_SETS,
    KICK_PARAMETERS,
    ROUNDING_FLOOR,
    _slope,
    replica_seed,
)
from rgflow.tree import MAX_GENERATIONS, run_tree

#: Generations at most (``rgflow.tree.MAX_GENERATIONS``; the cost is ``members 2^G`` joins).
MAX_TREE_GENERATIONS: Final = MAX_GENERATIONS
#: Nodes per generation in the statistics' sample by default.
TREE_SAMPLE: Final = 16384
#: Members left at the last generation at least (the median of fewer is too noisy to fit).
MIN_MEMBERS: Final = 64

#: Groups of members of the delete-a-group jackknife of a single tree run (``replicas=1``):
#: each group is 1/16 of the members, a fixed fraction, as the jackknife of a median needs
#: (delete-d, Shao and Wu, Ann. Statist. 17, 1176 (1989)); its Student-t has 15 degrees of
#: freedom, where four replica runs at four times the cost have 3.
JACKKNIFE_GROUPS: Final = 16

TREE_RULE: Final = (
    "rate = mean over replicas of the least-squares slope of log(median distance to the "
    "invariant set) on the window [start, stop]; generation g holds 2^(G-g) M nodes, each "
    "joined from its own 2^g independent fresh draws (no resampling: no shared ancestry), "
    "of which at most the sample's size enter the median; nodes whose join changes rank are "
    "dropped and counted; se = std(ddof=1) / sqrt(replicas); with one replica the slope of "
    f"all members and the delete-a-group jackknife error over {JACKKNIFE_GROUPS} groups of "
    "the independent top-level members (Student-t threshold with "
    f"{JACKKNIFE_GROUPS - 1} degrees of freedom)"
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
    (``rgflow.pool.trace.pair_distance``: no cancellation for nearby constraints)."""
    half = rows.shape[0] // 2
    return pair_distance(rows[0 : 2 * half : 2], rows[1 : 2 * half : 2])


def _checked(dim, ensemble, generations, members, replicas, window, kick=None, sample=None,
             min_replicas=2):
    if dim not in (2, 3) or isinstance(dim, bool):
        raise InputError(f"dim: must be 2 or 3, got {dim!r}")
    if ensemble not in ensembles.LEAF_LAWS:
        raise InputError(f"ensemble: expected one of {', '.join(ensembles.LEAF_LAWS)}, "
                         f"got {ensemble!r}")
    if kick is not None and not (isinstance(kick, (int, float)) and math.isfinite(kick)
                                 and kick > 0):
        raise InputError(f"kick: expected a positive finite number, got {kick!r}")
    int_in("generations", generations, 2, MAX_TREE_GENERATIONS)
    int_in("members", members, MIN_MEMBERS)
    int_in("replicas", replicas, min_replicas)
    if sample is not None:
        int_in("sample", sample, MIN_MEMBERS)
    start, stop = (dim, generations) if window is None else (int(window[0]), int(window[1]))
    if not 0 <= start < stop <= generations:
        raise InputError(f"window: expected 0 <= start < stop <= {generations}, got {window!r}")
    return start, stop


def _tree_logs(dim: int, ensemble: str, schedule: str, generations: int, members: int,
               replicas: int, seed: int, normal: int | None, params: dict[str, Any],
               sample: int, scheduler: str | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Log median of every :data:`TREE_OBSERVABLES` ``(observable, replica, generation)``,
    the nodes dropped (rank-changing joins) ``(replica, generation)`` and the sample sizes
    ``(generation,)`` (first replica)."""
    logs = np.full((len(TREE_OBSERVABLES), replicas, generations + 1), np.nan)
    dropped = np.zeros((replicas, generations + 1), dtype=np.int64)
    sampled = np.zeros(generations + 1, dtype=np.int64)
    median = QUANTILE_MEDIAN
    for r in range(replicas):
        result = run_tree(dim, ensemble, members, generations,
                          seed=replica_seed(seed, 0, r, 3), schedule=schedule, normal=normal,
                          sample=sample, scheduler=scheduler, **params)
        stats = result.stats
        dropped[r] = stats["n_dropped"].values.astype(np.int64)
        if r == 0:
            sampled[:] = stats["n_members"].values.astype(np.int64)
        for k, name in enumerate(TREE_OBSERVABLES):
            if name == "pair_distance":
                values = np.array([float(np.median(pair_distances(rows)))
                                   for rows in result.samples])
            else:
                values = stats[name].values[:, median]
            logs[k, r] = np.log(np.where(values > 0, values, 1e-300))
    return logs, dropped, sampled


def _jackknife_logs(dim: int, ensemble: str, schedule: str, generations: int, members: int,
                    seed: int, normal: int | None, params: dict[str, Any], sample: int,
                    scheduler: str | None, name: str
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One tree run: the log median of ``name`` per generation of all members ``(1, gen)``
    and of all but each group of members ``(group, gen)``, the dropped nodes ``(1, gen)`` and
    the sample sizes."""
    result = run_tree(dim, ensemble, members, generations, seed=replica_seed(seed, 0, 0, 3),
                      schedule=schedule, normal=normal, sample=sample, scheduler=scheduler,
                      **params)
    stats = result.stats
    groups = min(JACKKNIFE_GROUPS, members)
    full = np.full((1, generations + 1), np.nan)
    deleted = np.full((groups, generations + 1), np.nan)
    set_name = name.removeprefix("distance_")
    for g, (rows, owner) in enumerate(zip(result.samples, result.sample_members, strict=True)):
        values = _distances(rows, dim, set_name)
        full[0, g] = math.log(max(float(np.median(values)), 1e-300))
        group = owner * groups // members
        for k in range(groups):
            rest = values[group != k]
            if rest.size:
                deleted[k, g] = math.log(max(float(np.median(rest)), 1e-300))
    dropped = stats["n_dropped"].values.astype(np.int64)[None, :]
    return full, deleted, dropped, stats["n_members"].values.astype(np.int64)


def _distances(rows: np.ndarray, dim: int, invariant_set: str) -> np.ndarray:
    """Per node, the projector distance to the invariant set: ``sqrt(2 chi)`` to the FPA
    set, ``sqrt(2 (1 - chi))`` to the pressureless set (the pool's ``distance_<set>``, node
    by node, from the cancellation-free ``rgflow.pool.trace``)."""
    chi, one_minus_chi, _ = member_trace(rows, dim, members=rows.shape[0])
    return np.sqrt(2.0 * (chi if invariant_set == "fpa" else one_minus_chi))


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
    mean, se, _, _ = vd.replica_interval(replica_rate)
    return mean, se, replica_rate, w_stop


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
    sample: int = TREE_SAMPLE,
    scheduler: str | None = None,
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
        Generations ``G`` (at most :data:`MAX_TREE_GENERATIONS`); ``2^G M`` fresh draws per
        replica, streamed (memory ``O(G)``): a top-level block holds ``2^G`` grains.
    members : int
        Top-level blocks ``M`` per replica, the nodes left at generation ``G`` (at least
        :data:`MIN_MEMBERS`).
    replicas : int
        Independent runs; replica ``r`` draws with ``replica_seed(seed, 0, r, 3)``.  With 1,
        one run and the delete-a-group jackknife over its members (:data:`JACKKNIFE_GROUPS`
        groups; ``attrs["error_replicas"]`` is the count whose Student-t threshold applies).
    seed : int
    window : (int, int), optional
        Fit window ``[start, stop]`` (default ``[dim, generations]``).
    kick_parameter, normal, **ensemble_params
        As in :func:`rgflow.stability.growth_rates`.
    sample : int
        Nodes per generation in the median (``rgflow.tree.run_tree``'s ``sample``).
    scheduler : str, optional
        A dask.distributed scheduler to stream the members on (bit-identical results).

    Returns
    -------
    xarray.Dataset
        ``rate``, ``rate_error``, ``replica_rate``, ``log_observable`` (replica, generation),
        ``members`` (nodes per generation), ``sampled`` (nodes in the median), ``grains``
        (``2^g``, grains per block), ``dropped`` (replica, generation); rule and parameters in
        ``attrs``.
    """
    if ensemble not in KICK_PARAMETERS:
        raise InputError(f"ensemble: the tree route's kicks need one of "
                         f"{', '.join(KICK_PARAMETERS)}, got {ensemble!r}")
    start, stop = _checked(dim, ensemble, generations, members, replicas, window, kick, sample,
                           min_replicas=1)
    kick_parameter = kick_parameter or KICK_PARAMETERS[ensemble]["distance"]
    params = ensembles.check_parameters(ensemble, {**ensemble_params, kick_parameter: kick})
    name = f"distance_{INVARIANT_SETS[ensemble]}"
    extra: dict[str, Any] = {}
    if replicas == 1:
        logs, deleted, dropped, sampled = _jackknife_logs(
            dim, ensemble, schedule, generations, members, seed, normal, params, sample,
            scheduler, name)
        rate, _, replica_rate, w_stop = _fit(np.repeat(logs, 2, axis=0), start, stop)
        replica_rate = replica_rate[:1]
        groups = deleted.shape[0]
        gens_w = np.arange(generations + 1)
        sel = (gens_w >= start) & (gens_w <= w_stop)
        group_rate = np.array([_slope(gens_w[sel], row[sel]) for row in deleted])
        rate_error = (math.sqrt((groups - 1) / groups
                                * float(np.sum((group_rate - group_rate.mean()) ** 2)))
                      if np.all(np.isfinite(group_rate)) and math.isfinite(rate) else math.nan)
        extra["jackknife_rate"] = (("group",), group_rate)
        error_replicas = groups
    else:
        logs_all, dropped, sampled = _tree_logs(dim, ensemble, schedule, generations, members,
                                                replicas, seed, normal, params, sample,
                                                scheduler)
        logs = logs_all[TREE_OBSERVABLES.index(name)]
        rate, rate_error, replica_rate, w_stop = _fit(logs, start, stop)
        error_replicas = replicas
    gens = np.arange(generations + 1)
    ds = xr.Dataset(
        {
            "rate": ((), rate),
            "rate_error": ((), rate_error),
            "window_start": ((), start),
            "window_stop": ((), w_stop),
            **extra,
            "replica_rate": (("replica",), replica_rate),
            "log_observable": (("replica", "generation"), logs),
            "members": (("generation",), members * 2.0 ** (generations - gens)),
            "sampled": (("generation",), sampled),
            "grains": (("generation",), 2.0**gens),
            "dropped": (("replica", "generation"), dropped),
        },
        coords={"replica": np.arange(replicas), "generation": gens},
    )
    ds.attrs.update({
        "dim": dim, "ensemble": ensemble, "schedule": schedule, "kick": float(kick),
        "kick_parameter": kick_parameter, "generations": generations, "members": members,
        "replicas": replicas, "seed": seed, "normal": json.dumps(normal), "sample": sample,
        "ensemble_params": json.dumps(params),
        "requested_window": json.dumps([start, stop]), "rate_rule": TREE_RULE,
        "route": "tree (no resampling)", "rgflow_version": __version__,
        "error_replicas": error_replicas,
        "error_method": "jackknife over members" if replicas == 1 else "replicas",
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
    sample: int = TREE_SAMPLE,
    scheduler: str | None = None,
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
    start, stop = _checked(dim, ensemble, generations, members, replicas, window, None, sample)
    params = ensembles.check_parameters(ensemble, ensemble_params)
    logs, dropped, sampled = _tree_logs(dim, ensemble, schedule, generations, members,
                                        replicas, seed, normal, params, sample, scheduler)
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
            "members": (("generation",), members * 2.0 ** (generations - gens)),
            "sampled": (("generation",), sampled),
            "grains": (("generation",), 2.0**gens),
            "dropped": (("generation",), dropped.sum(axis=0)),
        },
        coords={"observable": list(TREE_OBSERVABLES), "generation": gens},
    )
    ds.attrs.update({
        "dim": dim, "ensemble": ensemble, "schedule": schedule, "generations": generations,
        "members": members, "replicas": replicas, "seed": seed, "normal": json.dumps(normal),
        "sample": sample, "ensemble_params": json.dumps(params),
        "requested_window": json.dumps([start, stop]),
        "rate_rule": TREE_RULE.replace("median distance to the invariant set", "median "
                                       "observable"),
        "route": "tree (no resampling)", "rgflow_version": __version__,
    })
    return ds
