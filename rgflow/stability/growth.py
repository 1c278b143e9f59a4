"""Growth rates of kicked ensembles under the pool flow, with their errors and verdict rules.

A *kick* is the amplitude of one ensemble parameter (:data:`KICK_PARAMETERS`): the noise
``eps`` around a base on the invariant set, a mean ``offset`` / ``angle`` / ``isotropic`` part.
For every kick and replica a pool run gives, per generation, the median over the members of an
*observable*:

``distance``
    projector distance to the ensemble's invariant set (``distance_fpa = sqrt(2 chi)`` or
    ``distance_pressureless = sqrt(2 (1 - chi))`` of ``run_pool``'s statistics);
``width``
    projector distance to the population's median constraint (``distance_median``);
``offset``
    ``||median_i P_i - P_ref||``: the Frobenius distance between the member-wise median of the
    projectors and the projector of the unkicked base (a mean offset, gauge-free).

The growth ``rate`` is the least-squares slope of ``log(median observable)`` per generation
over the fitted window, averaged over replicas; its standard error is the replicas' standard
deviation over ``sqrt(replicas)``.  Rules (each can fail, and is written into the result):

* trusted horizon: :func:`rgflow.trust.trust_horizon` (its rules: ``rgflow.trust.TRUST_RULES``),
  the shortest of the N vs N/4 check of the log median observable, the N vs N/4 check of the
  law of the observable and of the chart spread (their quantiles) and the genealogy
  bound of heavy-tailed laws;
* rounding floor: generations whose median observable is below :data:`ROUNDING_FLOOR` leave the
  window (rounding, not the flow, sets such values);
* linear regime: the kicks span at least :data:`LINEAR_DECADES` decades and every kick's rate
  agrees with the smallest kick's within :data:`LINEAR_Z` combined standard errors (or within
  :data:`RATE_RESOLUTION`, for rates with vanishing errors).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any, Final

import numpy as np
import xarray as xr

from rgflow import ensembles, schedules, trust
from rgflow import verdicts as vd
from rgflow._version import __version__
from rgflow.blockmap import combine
from rgflow.errors import InputError
from rgflow.pool import run_pool
from rgflow.pool.trace import member_trace
from rgflow.representation import canonical_rows, isotropic_fraction, p_to_rows, rows_to_p

OBSERVABLES: Final = ("distance", "width", "offset")
#: Ensemble parameter that the kick sets, per ensemble and observable (the records' kicks).
KICK_PARAMETERS: Final = {
    name: ensembles.ENSEMBLE_RECORDS[name].kicks for name in ensembles.STABILITY_ENSEMBLES
}
#: Invariant set whose distance is the ``distance`` observable (the records' class).
INVARIANT_SETS: Final = {
    name: ensembles.ENSEMBLE_RECORDS[name].fixed_point_class
    for name in ensembles.STABILITY_ENSEMBLES
}
#: Linear-regime agreement threshold, in combined standard errors of two kicks' rates.
LINEAR_Z: Final = 3.0
#: Decades of kick a linear-regime verdict needs.
LINEAR_DECADES: Final = 3.0
#: Median observables below this are rounding, not flow.
ROUNDING_FLOOR: Final = 1e-12
#: Rates closer than this (per generation: one e-fold in 10^4 generations, beyond every run
#: here) are not distinguished by the linear rule, however small their standard errors.
RATE_RESOLUTION: Final = vd.RATE_RESOLUTION

HORIZON_RULE: Final = (
    "horizon = rgflow.trust.trust_horizon: the shortest of the distance check (N vs N/4 of "
    "the log median observable; law_rates: of its change since generation 0), the law check "
    "(N vs N/4 of the log quantiles of the observable and of the chart spread) and the "
    "replica-agreement check (independent pools of N sharing one realisation of the normals, "
    "their log quantiles' spread against one pool's sampling error: rgflow.trust."
    "AGREEMENT_RULE); the genealogy bound is reported, not used; the rules: "
    "rgflow.trust.TRUST_RULES"
)
LINEAR_RULE: Final = (
    f"linear iff log10(max kick / min kick) >= {LINEAR_DECADES:g} and every kick's rate "
    f"agrees with the smallest kick's within max({LINEAR_Z:g} sqrt(se_i^2 + se_min^2), "
    f"{RATE_RESOLUTION:g})"
)
WINDOW_RULE: Final = (
    f"rate = mean over replicas of the least-squares slope of log(median observable) on the "
    f"window [start, stop], stop = min(requested stop, trusted horizon, last generation with "
    f"median observable >= {ROUNDING_FLOOR:g}); se = std(ddof=1) / sqrt(replicas)"
)


def replica_seed(seed: int, kick_index: int, replica: int, size_index: int = 0) -> int:
    """Seed of one run: a deterministic function of (seed, kick index, replica, pool size).

    ``size_index`` 0 is the pool of ``N``, 1 the pool of ``N / 4`` of the trusted horizon.
    """
    state = np.random.SeedSequence([int(seed), int(kick_index), int(replica), int(size_index)])
    return int(state.generate_state(1, dtype=np.uint64)[0] % np.uint64(2**63 - 1))


def _projectors(rows: np.ndarray) -> np.ndarray:
    # canonical rows are orthonormal (d = 3) or unit (d = 2): P = Q^T Q
    return np.einsum("nci,ncj->nij", rows, rows)


def _reference_projector(dim: int, ensemble: str, kick_parameter: str,
                         params: dict[str, Any]) -> np.ndarray:
    """Projector of the unkicked, noiseless base of the ensemble."""
    base_params = dict(params)
    base_params[kick_parameter] = 0.0
    if "eps" in ensembles.PARAMETERS[ensemble]:
        base_params["eps"] = 0.0
    kept = []
    run_pool(dim, ensemble, 2, 1, seed=0, progress=False,
                on_generation=lambda g, rows: kept.append(rows[0].copy()) if g == 0 else None,
                **base_params)
    return _projectors(kept[0][None])[0]


def _offset(rows: np.ndarray, reference: np.ndarray) -> float:
    return float(np.linalg.norm(np.median(_projectors(rows), axis=0) - reference))


def _since_start(logs: np.ndarray) -> np.ndarray:
    """Log series ``(replica, generation)`` as changes since generation 0 (:func:`law_rates`'
    distance check): the width of a broad law is measured from its median constraint, whose
    estimate from a finite sample gives the N and N/4 pools an N-dependent bias already at
    generation 0 (the two are independent samples of one law), which says nothing of the
    flow; as in the law check of ``rgflow.trust``.  Narrow clouds' observables have no such
    bias, and :func:`growth_rates` compares their levels."""
    return logs - logs[:, :1]


def _law(stats: xr.Dataset) -> dict[str, np.ndarray]:
    """The quantile arrays ``(generation, quantile)`` the trust criterion may compare."""
    names = ("chart_spread", "chi", "distance_median", "distance_fpa", "distance_pressureless")
    return {name: stats[name].to_numpy().astype(float) for name in names}


def _law_observables(observable: str, ensemble: str) -> tuple[str, ...]:
    """The laws the trust criterion's law check compares for a growth rate: the observable's
    own statistic and the chart spread (whose tail also sets the genealogy bound).  A rate is
    trusted as far as the law of what it measures is, not the law of every other statistic
    (a narrow cloud's chi law at N / 4 = 1024 is 6 % off by g = 3, while its width is exact)."""
    if observable == "width":
        return ("chart_spread", "distance_median")
    if observable == "distance":
        return ("chart_spread", f"distance_{INVARIANT_SETS[ensemble]}")
    return ("chart_spread",)


def _agreement_observables(observable: str, ensemble: str) -> tuple[str, ...]:
    """The traced laws the agreement check compares for a growth rate (as
    :func:`_law_observables`): the width's for a width, the tested set's distance and the
    width for a distance, all of them for an offset."""
    if observable == "width":
        return ("pair_distance",)
    if observable == "distance":
        near = "chi" if INVARIANT_SETS[ensemble] == "fpa" else "one_minus_chi"
        return (near, "pair_distance")
    return trust.AGREEMENT_OBSERVABLES


def _series(dim: int, ensemble: str, schedule: str, n: int, generations: int, seed: int,
            observable: str, kick_parameter: str, kick: float, params: dict[str, Any],
            normal: int | None, reference: np.ndarray | None, schedule_seed: int,
            trace: bool = False
            ) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray | None]:
    """Median observable per generation (``generations + 1`` values) of one pool run, the
    run's law quantiles (:func:`_law`) and, with ``trace``, its traced members
    ``(generation, observable, member)`` (``rgflow.pool.trace``)."""
    run_params = dict(params)
    run_params[kick_parameter] = kick
    values: list[float] = []
    traced: list[np.ndarray] = []

    def callback(generation: int, rows: np.ndarray) -> None:
        if observable == "offset":
            values.append(_offset(rows, reference))
        if trace:
            traced.append(member_trace(rows, dim))

    res = run_pool(dim, ensemble, n, generations, seed=seed, schedule=schedule,
                   normal=normal, progress=False, on_generation=callback,
                   reuse_buffers=True, schedule_seed=schedule_seed, **run_params)
    trace_array = _stack_traces(traced) if trace else None
    if observable == "offset":
        return np.asarray(values), _law(res.stats), trace_array
    name = ("distance_median" if observable == "width"
            else f"distance_{INVARIANT_SETS[ensemble]}")
    return (res.stats[name].sel(quantile=0.5).to_numpy().astype(float), _law(res.stats),
            trace_array)


def _stack_traces(traced: list[np.ndarray]) -> np.ndarray:
    width = max(t.shape[1] for t in traced)
    out = np.full((len(traced), traced[0].shape[0], width), np.nan)
    for g, t in enumerate(traced):
        out[g, :, : t.shape[1]] = t
    return out


def _slope(gens: np.ndarray, logs: np.ndarray) -> float:
    if gens.size < 2 or not np.all(np.isfinite(logs)):
        return math.nan
    g = gens - gens.mean()
    return float(np.sum(g * (logs - logs.mean())) / np.sum(g * g))


def linear_verdict(kicks: np.ndarray, rates: np.ndarray, errors: np.ndarray
                   ) -> tuple[bool, np.ndarray]:
    """Linear-regime verdict and per-kick agreement with the smallest kick (:data:`LINEAR_RULE`)."""
    order = np.argsort(kicks)
    ref = order[0]
    with np.errstate(invalid="ignore"):
        tol = LINEAR_Z * np.sqrt(errors**2 + errors[ref] ** 2)
        agrees = np.abs(rates - rates[ref]) <= np.maximum(tol, RATE_RESOLUTION)
    span = math.log10(float(np.max(kicks)) / float(np.min(kicks)))
    return bool(span >= LINEAR_DECADES and np.all(agrees)), agrees


def _check(dim: int, ensemble: str, schedule: str, kicks: Sequence[float], n: int,
           generations: int, replicas: int, observable: str) -> np.ndarray:
    if dim not in (2, 3) or isinstance(dim, bool):
        raise InputError(f"dim: must be 2 or 3, got {dim!r}")
    if ensemble not in KICK_PARAMETERS:
        raise InputError(f"ensemble: growth rates need one of {', '.join(KICK_PARAMETERS)}, "
                         f"got {ensemble!r}")
    if observable not in OBSERVABLES:
        raise InputError(f"observable: expected one of {', '.join(OBSERVABLES)}, "
                         f"got {observable!r}")
    arr = np.asarray(kicks, dtype=float)
    if arr.ndim != 1 or arr.size < 1 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InputError(f"kicks: expected a list of positive finite numbers, got {kicks!r}")
    if isinstance(replicas, bool) or not isinstance(replicas, int) or replicas < 2:
        raise InputError(f"replicas: must be an integer >= 2 (standard errors), got {replicas!r}")
    if isinstance(n, bool) or not isinstance(n, int) or n < 8:
        raise InputError(f"n: must be an integer >= 8 (the horizon uses N / 4), got {n!r}")
    if isinstance(generations, bool) or not isinstance(generations, int) or generations < 2:
        raise InputError(f"generations: must be an integer >= 2, got {generations!r}")
    return arr


def growth_rates(
    dim: int,
    ensemble: str,
    schedule: str,
    kicks: Sequence[float],
    *,
    n: int,
    generations: int,
    replicas: int,
    seed: int,
    observable: str = "distance",
    window: tuple[int, int] | None = None,
    kick_parameter: str | None = None,
    normal: int | None = None,
    cut_at_horizon: bool = True,
    **ensemble_params: Any,
) -> xr.Dataset:
    """Growth rate per generation of the log median of an observable, per kick size.

    Parameters
    ----------
    dim : {2, 3}
    ensemble : {"near_fpa", "near_pressureless", "fpa_random_axes"}
    schedule : {"alternating", "fixed", "random_axis", "random_direction"}
        Joining schedule (``fixed`` needs ``normal``).
    kicks : sequence of float
        Kick sizes: values of ``kick_parameter`` (default :data:`KICK_PARAMETERS`).
    n : int
        Pool size ``N`` (the trusted horizon also runs ``N // 4``).
    generations : int
        Generations per run.
    replicas : int
        Independent runs per kick (>= 2).
    seed : int
        Base seed; run seeds are :func:`replica_seed` ``(seed, kick index, replica, size)``.
    observable : {"distance", "width", "offset"}
        See the module docstring.
    window : (int, int), optional
        Requested fit window ``[start, stop]`` of generations (default ``[dim, generations]``);
        ``stop`` is cut at the trusted horizon and at the rounding floor.
    kick_parameter : str, optional
        Ensemble parameter the kick sets (overrides :data:`KICK_PARAMETERS`).
    normal : int, optional
        Axis of the ``fixed`` schedule.
    cut_at_horizon : bool
        Cut the window at the trusted horizon (default).  ``False`` fits the requested window
        whatever the horizon, for a rate to be compared with a route that reaches further (the
        tree route, :func:`rgflow.stability.tree_rates`); ``window_trusted`` then says whether
        the window lies within the horizon, and a verdict on an untrusted window is
        ``pool-limited`` (:func:`rgflow.verdicts.rate_verdict`).
    **ensemble_params
        Further ensemble parameters held fixed (e.g. ``eps`` for an ``offset`` study).

    Returns
    -------
    xarray.Dataset
        Dims ``kick`` (and ``replica``, ``generation``): ``rate``, ``rate_error``,
        ``window_start``, ``window_stop``, ``window_trusted``, ``horizon`` (and its parts
        ``horizon_distance``, ``horizon_law``, ``horizon_genealogy``, ``horizon_limited_by``),
        ``agrees_with_smallest_kick``,
        ``replica_rate``, ``log_observable`` (replica means, N) and ``log_observable_quarter``
        (N / 4); scalar ``linear``.  The rules and all parameters are in ``attrs``.
    """
    kick_arr = _check(dim, ensemble, schedule, kicks, n, generations, replicas, observable)
    kick_parameter = kick_parameter or KICK_PARAMETERS[ensemble][observable]
    params = ensembles.check_parameters(ensemble, {**ensemble_params, kick_parameter: 0.0})
    params.pop(kick_parameter)
    start, stop = (dim, generations) if window is None else (int(window[0]), int(window[1]))
    if not 0 <= start < stop <= generations:
        raise InputError(f"window: expected 0 <= start < stop <= {generations}, got {window!r}")
    reference = (_reference_projector(dim, ensemble, kick_parameter, params)
                 if observable == "offset" else None)
    quarter = n // 4
    n_k, gens = kick_arr.size, np.arange(generations + 1)
    logs = np.full((n_k, replicas, generations + 1), np.nan)
    logs_q = np.full_like(logs, np.nan)
    laws: list[tuple[list[dict], list[dict]]] = []
    traces: list[list[np.ndarray]] = []
    quarter_traces: list[list[np.ndarray]] = []
    for i, kick in enumerate(kick_arr):
        laws.append(([], []))
        traces.append([])
        quarter_traces.append([])
        # every pool of one kick sees one realisation of the normals: replicas then differ
        # only by the pool's sampling, which the agreement check measures
        shared = replica_seed(seed, i, 0, 0)
        for r in range(replicas):
            for size_index, size, out in ((0, n, logs), (1, quarter, logs_q)):
                series, law, traced = _series(
                    dim, ensemble, schedule, size, generations,
                    replica_seed(seed, i, r, size_index), observable, kick_parameter,
                    float(kick), params, normal, reference, shared, trace=True)
                laws[i][size_index].append(law)
                (traces if size_index == 0 else quarter_traces)[i].append(traced)
                with np.errstate(divide="ignore"):
                    out[i, r] = np.log(series)
    rate = np.full(n_k, np.nan)
    rate_error = np.full(n_k, np.nan)
    replica_rate = np.full((n_k, replicas), np.nan)
    horizon = np.zeros(n_k, dtype=int)
    parts = {key: np.zeros(n_k, dtype=int)
             for key in ("distance", "law", "agreement", "genealogy")}
    limited_by = np.full(n_k, "", dtype=object)
    w_stop = np.zeros(n_k, dtype=int)
    floor = math.log(ROUNDING_FLOOR)
    for i in range(n_k):
        # non-finite logs (an observable at exactly 0) count as disagreeing in the distance
        # check: replace by the floor so that an exact zero in both pools agrees
        th = trust.trust_horizon(laws[i][0], laws[i][1], n,
                                 np.maximum(logs[i], floor), np.maximum(logs_q[i], floor),
                                 law_observables=_law_observables(observable, ensemble),
                                 traces=traces[i], quarter_traces=quarter_traces[i],
                                 agreement_observables=_agreement_observables(observable,
                                                                              ensemble))
        horizon[i] = th.trusted
        for key in parts:
            parts[key][i] = getattr(th, key)
        limited_by[i] = th.limited_by
        above = np.all(logs[i] >= floor, axis=0)
        last_ok = int(np.argmin(above)) - 1 if not np.all(above) else generations
        w_stop[i] = min(stop, last_ok) if not cut_at_horizon else min(stop, horizon[i], last_ok)
        sel = (gens >= start) & (gens <= w_stop[i])
        for r in range(replicas):
            replica_rate[i, r] = _slope(gens[sel], logs[i, r, sel])
        if np.all(np.isfinite(replica_rate[i])):
            rate[i], rate_error[i] = vd.replica_interval(replica_rate[i])[:2]
    linear, agrees = linear_verdict(kick_arr, rate, rate_error)
    mean_logs = np.mean(logs, axis=1)
    mean_logs_q = np.mean(logs_q, axis=1)
    ds = xr.Dataset(
        {
            "rate": (("kick",), rate),
            "rate_error": (("kick",), rate_error),
            "window_start": (("kick",), np.full(n_k, start)),
            "window_stop": (("kick",), w_stop),
            "window_trusted": (("kick",), w_stop <= horizon),
            "horizon": (("kick",), horizon),
            "horizon_distance": (("kick",), parts["distance"]),
            "horizon_law": (("kick",), parts["law"]),
            "horizon_agreement": (("kick",), parts["agreement"]),
            "horizon_genealogy": (("kick",), parts["genealogy"]),
            "horizon_limited_by": (("kick",), limited_by.astype(str)),
            "agrees_with_smallest_kick": (("kick",), agrees),
            "replica_rate": (("kick", "replica"), replica_rate),
            "log_observable": (("kick", "generation"), mean_logs),
            "log_observable_quarter": (("kick", "generation"), mean_logs_q),
            "linear": ((), linear),
        },
        coords={"kick": kick_arr, "replica": np.arange(replicas), "generation": gens},
    )
    ds.attrs.update({
        "dim": dim, "ensemble": ensemble, "schedule": schedule, "n": n, "n_quarter": quarter,
        "generations": generations, "replicas": replicas, "seed": seed,
        "observable": observable, "kick_parameter": kick_parameter,
        "normal": json.dumps(normal), "ensemble_params": json.dumps(params),
        "requested_window": json.dumps([start, stop]), "cut_at_horizon": int(cut_at_horizon),
        "rate_rule": WINDOW_RULE, "horizon_rule": HORIZON_RULE, "linear_rule": LINEAR_RULE,
        "rgflow_version": __version__,
    })
    ds["rate"].attrs["description"] = "growth rate per generation of log(median observable)"
    return ds


def fresh_parent_rate(
    dim: int,
    ensemble: str,
    schedule: str,
    kick: float,
    *,
    n: int,
    normals: int,
    seed: int,
    observable: str = "distance",
    kick_parameter: str | None = None,
    normal: int | None = None,
    **ensemble_params: Any,
) -> dict[str, float]:
    """Single-step growth estimate: fresh parents from the kicked law, joined once.

    For each of ``normals`` joining normals drawn from the schedule's law, ``n`` parents are
    drawn afresh from the kicked ensemble, ``n`` random pairs (with replacement, as in the
    pool) are joined with that normal by ``combine``, and ``log(median observable of the
    children / median of the parents)`` is recorded.  Returns the mean over normals and its
    standard error.  ``distance`` and ``offset`` only (``width`` needs the pool's median
    constraint).  This route shares no code with the pool iteration but ``combine``; it
    measures the growth of the kicked law's own shape, which equals the pool's asymptotic rate
    only if that shape is already the growing one.
    """
    if observable not in ("distance", "offset"):
        raise InputError(f"observable: fresh_parent_rate supports 'distance' and 'offset', "
                         f"got {observable!r}")
    _check(dim, ensemble, schedule, [kick], max(n, 8), 2, 2, observable)
    if isinstance(normals, bool) or not isinstance(normals, int) or normals < 2:
        raise InputError(f"normals: must be an integer >= 2, got {normals!r}")
    kick_parameter = kick_parameter or KICK_PARAMETERS[ensemble][observable]
    params = ensembles.check_parameters(ensemble, {**ensemble_params, kick_parameter: 0.0})
    params.pop(kick_parameter)
    reference = (_reference_projector(dim, ensemble, kick_parameter, params)
                 if observable == "offset" else None)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7]))
    ratios = []
    for k, nrm in enumerate(schedules.schedule(schedule).draw_normals(dim, normals, rng, normal)):
        kept = []
        run_pool(dim, ensemble, n, 1, seed=replica_seed(seed, k, 0, 2), progress=False,
                    on_generation=lambda g, rows, kept=kept: (
                        kept.append(rows.copy()) if g == 0 else None),
                    **{**params, kick_parameter: float(kick)})
        parents = kept[0]
        a = rng.integers(0, n, n)
        b = rng.integers(0, n, n)
        p = rows_to_p(parents)
        children = canonical_rows(p_to_rows(combine(p[a], p[b], nrm)))

        def obs(rows: np.ndarray) -> float:
            if observable == "offset":
                return _offset(rows, reference)
            chi = isotropic_fraction(rows_to_p(rows))
            value = chi if INVARIANT_SETS[ensemble] == "fpa" else 1.0 - chi
            return float(np.median(np.sqrt(2.0 * value)))

        ratios.append(math.log(obs(children) / obs(parents)))
    mean, se, _, _ = vd.replica_interval(ratios, finite_only=False)
    return {"rate": mean, "rate_error": se, "normals": len(ratios), "n": int(n),
            "kick": float(kick)}


#: Observables of a law's own flow (:func:`law_rates`): the pool statistics whose log median
#: is fitted.  ``width`` is the median distance to the population's median constraint.
LAW_RATE_OBSERVABLES: Final = {
    "width": "distance_median",
    "distance_fpa": "distance_fpa",
    "distance_pressureless": "distance_pressureless",
}
LAW_WINDOW_RULE: Final = (
    "rate of each observable = mean over replicas of the least-squares slope of log(median "
    "observable) on [start, min(stop, trusted horizon)]; the trusted horizon is "
    "rgflow.trust.trust_horizon with the width as its distance check; se = std(ddof=1) / "
    "sqrt(replicas); an observable at the rounding floor (< 1e-12: a population on the set) "
    "has no rate"
)


def law_rates(
    dim: int,
    ensemble: str,
    schedule: str,
    *,
    n: int,
    generations: int,
    replicas: int,
    seed: int,
    window: tuple[int, int] | None = None,
    normal: int | None = None,
    **ensemble_params: Any,
) -> xr.Dataset:
    """Growth rates of an ensemble's own law, unkicked: does it hold its width, and its place?

    A *fixed law* (a fixed distribution of the map, not a point) keeps its width: the rate of
    its log median width is neutral.  A law that flows to a point has a negative width rate
    (``stable`` by :func:`rgflow.verdicts.rate_verdict`: the perturbation *is* the width); one
    whose distance to an invariant set grows leaves that set.  Every ensemble of
    ``rgflow.ensembles.ENSEMBLES`` that can be drawn qualifies, the broad ones included.

    Parameters
    ----------
    dim : {2, 3}
    ensemble : str
        A drawn ensemble (``gaussian``, ``fpa_random_axes``, ``near_pressureless``, ...).
    schedule : str
        Joining schedule.
    n, generations, replicas, seed, window, normal
        As in :func:`growth_rates`; run seeds are ``replica_seed(seed, 0, replica, size)``.
    **ensemble_params
        The law's parameters.

    Returns
    -------
    xarray.Dataset
        Dim ``observable`` (:data:`LAW_RATE_OBSERVABLES`): ``rate``, ``rate_error``,
        ``final`` (median observable at the window's end, replica mean); scalars
        ``window_start``, ``window_stop``, ``horizon`` and its parts; ``log_observable``
        (observable, generation), replica means.
    """
    if dim not in (2, 3) or isinstance(dim, bool):
        raise InputError(f"dim: must be 2 or 3, got {dim!r}")
    if ensemble not in ensembles.DRAWN_ENSEMBLES:
        raise InputError(f"ensemble: expected one of {', '.join(ensembles.DRAWN_ENSEMBLES)}, "
                         f"got {ensemble!r}")
    _check(dim, "near_fpa", schedule, [1.0], n, generations, replicas, "width")
    params = ensembles.check_parameters(ensemble, ensemble_params)
    start, stop = (dim, generations) if window is None else (int(window[0]), int(window[1]))
    if not 0 <= start < stop <= generations:
        raise InputError(f"window: expected 0 <= start < stop <= {generations}, got {window!r}")
    names = list(LAW_RATE_OBSERVABLES)
    logs = np.full((len(names), replicas, generations + 1), np.nan)
    logs_q = np.full_like(logs, np.nan)
    laws: tuple[list[dict], list[dict]] = ([], [])
    traces: list[np.ndarray] = []
    quarter_traces: list[np.ndarray] = []
    shared = replica_seed(seed, 0, 0, 0)  # one realisation of the normals (growth_rates)
    for r in range(replicas):
        for size_index, size, out in ((0, n, logs), (1, n // 4, logs_q)):
            traced: list[np.ndarray] = []

            def callback(_generation: int, rows: np.ndarray, traced=traced) -> None:
                traced.append(member_trace(rows, dim))

            res = run_pool(dim, ensemble, size, generations, seed=replica_seed(seed, 0, r,
                           size_index), schedule=schedule, normal=normal, progress=False,
                           reuse_buffers=True, schedule_seed=shared,
                           on_generation=callback, **params)
            laws[size_index].append(_law(res.stats))
            (traces if size_index == 0 else quarter_traces).append(_stack_traces(traced))
            for k, name in enumerate(names):
                series = res.stats[LAW_RATE_OBSERVABLES[name]].sel(quantile=0.5).to_numpy()
                with np.errstate(divide="ignore"):
                    out[k, r] = np.log(series.astype(float))
    floor = math.log(ROUNDING_FLOOR)
    th = trust.trust_horizon(laws[0], laws[1], n, _since_start(np.maximum(logs[0], floor)),
                             _since_start(np.maximum(logs_q[0], floor)),
                             law_observables=("chart_spread", "distance_median"),
                             traces=traces, quarter_traces=quarter_traces)
    w_stop = min(stop, th.trusted)
    gens = np.arange(generations + 1)
    sel = (gens >= start) & (gens <= w_stop)
    rate = np.full(len(names), np.nan)
    rate_error = np.full(len(names), np.nan)
    final = np.full(len(names), np.nan)
    for k in range(len(names)):
        if w_stop >= start:
            final[k] = float(np.mean(np.exp(logs[k, :, w_stop])))
        if not np.all(logs[k][:, sel] >= floor):
            continue  # at the rounding floor (a population on the set): no rate
        slopes = np.array([_slope(gens[sel], logs[k, r, sel]) for r in range(replicas)])
        if np.all(np.isfinite(slopes)):
            rate[k], rate_error[k] = vd.replica_interval(slopes)[:2]
    ds = xr.Dataset(
        {
            "rate": (("observable",), rate),
            "rate_error": (("observable",), rate_error),
            "final": (("observable",), final),
            "window_start": ((), start),
            "window_stop": ((), w_stop),
            "horizon": ((), th.trusted),
            "horizon_distance": ((), th.distance),
            "horizon_law": ((), th.law),
            "horizon_agreement": ((), th.agreement),
            "horizon_genealogy": ((), th.genealogy),
            "horizon_limited_by": ((), th.limited_by),
            "log_observable": (("observable", "generation"), np.mean(logs, axis=1)),
        },
        coords={"observable": names, "generation": gens},
    )
    ds.attrs.update({
        "dim": dim, "ensemble": ensemble, "schedule": schedule, "n": n, "n_quarter": n // 4,
        "generations": generations, "replicas": replicas, "seed": seed,
        "normal": json.dumps(normal), "ensemble_params": json.dumps(params),
        "requested_window": json.dumps([start, stop]), "rate_rule": LAW_WINDOW_RULE,
        "horizon_rule": HORIZON_RULE, "rgflow_version": __version__,
    })
    return ds
