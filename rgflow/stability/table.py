"""The stability table: every fixed point x perturbation x joining schedule, as one Dataset.

:func:`stability_table` runs :func:`rgflow.stability.growth_rates` for each case of
:data:`TABLE_CASES` (two kicks three decades apart, so that the linear rule applies) and each
schedule, and, where the pool's measured trust (``rgflow.trust``) ends before the window,
the tree route (:func:`rgflow.stability.tree_rates`) for the distance observable.  The verdict
of each row is :func:`rgflow.verdicts.rate_verdict` of its route's rate (Student-t over the
replicas), written next to it as :data:`TABLE_RULE`.  Pure numerics: the CLI
(``rgflow stability``) and the figure (:func:`rgflow.plot.plot_stability_table`) sit on top.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np
import xarray as xr

from rgflow import verdicts as vd
from rgflow._version import __version__
from rgflow.checks import int_in
from rgflow.errors import InputError
from rgflow.schedules import LISTED_SCHEDULES, check_listed
from rgflow.stability.growth import KICK_PARAMETERS, growth_rates
from rgflow.stability.tree import tree_rates


@dataclass(frozen=True)
class Case:
    """One perturbation of one fixed point (or fixed law).

    Attributes
    ----------
    dim : int
    fixed_point : str
        Label: ``pressureless``, ``fpa_lab``, ``fpa_rotated``, ``fpa_random_axes`` (d = 2:
        the exact Cauchy axis law), ``fpa`` (d = 3 lab frame), ``fpa_random_frames``.
    ensemble : str
    observable : {"width", "distance", "offset"}
    kick_parameter : str or None
        ``None``: the default of ``rgflow.stability.KICK_PARAMETERS``.
    kicks : tuple of float
    fixed : dict
        Ensemble parameters held fixed.
    window : (int, int) or None
        Fit window (``None``: ``[dim, generations]``).
    """

    dim: int
    fixed_point: str
    ensemble: str
    observable: str
    kick_parameter: str | None
    kicks: tuple[float, float]
    fixed: dict[str, Any] = field(default_factory=dict)
    window: tuple[int, int] | None = None

    @property
    def perturbation(self) -> str:
        """What is perturbed, in a reader's words (:data:`PERTURBATIONS`)."""
        kick = self.kick_parameter or KICK_PARAMETERS[self.ensemble][self.observable]
        return PERTURBATIONS.get((self.observable, kick), f"{self.observable}/{kick}")


#: (observable, kick parameter) -> the perturbation, in a reader's words.
PERTURBATIONS: Final = {
    ("width", "eps"): "width",
    ("distance", "eps"): "distance (cloud)",
    ("distance", "isotropic"): "isotropic offset",
    ("distance", "offset"): "offset off the set",
    ("offset", "offset"): "offset along constants",
    ("offset", "angle"): "axis rotation",
}

#: Exact linear-order rates where symbolic has the closed form (``symbolic.stability``: the
#: linear part of every join at a constant fixed point is I/2, so a narrow cloud's spread
#: contracts by ``stability_summary()[...]["spread_factor_per_step"] = 1/sqrt 2`` per join and
#: a mean offset along the constants is conserved), per (fixed point class, perturbation);
#: ``tests/test_stability_table.py`` checks these numbers against symbolic.
EXACT_RATES: Final = {
    **{(point, "width"): math.log(1.0 / math.sqrt(2.0))
       for point in ("pressureless", "fpa_lab", "fpa_rotated", "fpa")},
    **{(point, perturbation): 0.0
       for point in ("pressureless", "fpa_lab", "fpa_rotated", "fpa")
       for perturbation in ("offset along constants", "isotropic offset", "axis rotation",
                            "offset off the set")},
}

#: Narrow clouds' eps-kicked distance falls with the width until the cloud sits on its mean,
#: whose distance ~ eps / sqrt(N) is a finite-N plateau: fitted on generations 1..8, before it.
_PLATEAU: Final = (1, 8)
#: The cases of the default table (``studies/stability_spectrum.py`` part C).
TABLE_CASES: Final = (
    Case(2, "pressureless", "near_pressureless", "width", None, (1e-6, 1e-3)),
    Case(2, "pressureless", "near_pressureless", "distance", None, (1e-6, 1e-3), window=_PLATEAU),
    Case(2, "pressureless", "near_pressureless", "offset", None, (1e-5, 1e-2), {"eps": 1e-8}),
    Case(2, "fpa_lab", "near_fpa", "width", None, (1e-6, 1e-3)),
    Case(2, "fpa_lab", "near_fpa", "distance", None, (1e-6, 1e-3), window=_PLATEAU),
    Case(2, "fpa_lab", "near_fpa", "distance", "isotropic", (1e-5, 1e-2), {"eps": 1e-8}),
    Case(2, "fpa_lab", "near_fpa", "offset", None, (1e-5, 1e-2), {"eps": 1e-8}),
    Case(2, "fpa_rotated", "near_fpa", "width", None, (1e-6, 1e-3), {"angle": 0.4}),
    Case(2, "fpa_rotated", "near_fpa", "distance", "isotropic", (1e-5, 1e-2),
         {"angle": 0.4, "eps": 1e-8}),
    Case(2, "fpa_random_axes", "fpa_random_axes", "distance", None, (1e-6, 1e-3)),
    Case(2, "fpa_random_axes", "fpa_random_axes", "distance", "isotropic", (1e-5, 1e-2)),
    Case(3, "pressureless", "near_pressureless", "width", None, (1e-6, 1e-3)),
    Case(3, "pressureless", "near_pressureless", "distance", None, (1e-6, 1e-3), window=_PLATEAU),
    Case(3, "pressureless", "near_pressureless", "distance", "offset", (1e-5, 1e-2),
         {"eps": 1e-8}),
    Case(3, "fpa", "near_fpa", "width", None, (1e-6, 1e-3)),
    Case(3, "fpa", "near_fpa", "distance", None, (1e-6, 1e-3), window=_PLATEAU),
    Case(3, "fpa", "near_fpa", "distance", "isotropic", (1e-5, 1e-2), {"eps": 1e-8}),
    Case(3, "fpa_random_frames", "fpa_random_axes", "distance", None, (1e-8, 1e-5)),
    Case(3, "fpa_random_frames", "fpa_random_axes", "distance", "isotropic", (1e-8, 1e-5)),
)
#: Generations of the tree route by default, per dimension: the physical range (a block after
#: g generations holds 2^g grains: 1.7e7 in d = 2, 4.2e6 in d = 3, beyond the largest packings
#: simulated grain by grain), and what 64 members reach in about a minute per row here
#: (``benchmarks/bench_tree.py``).
TREE_GENERATIONS: Final = {2: 24, 3: 22}
#: Members of the tree route by default (one run, its rate error the jackknife over members:
#: ``rgflow.stability.tree.JACKKNIFE_GROUPS``).
TREE_MEMBERS: Final = 64

#: Schedules of the default table; ``random_axis`` only in d = 2 (in d = 3 it is not run).
TABLE_SCHEDULES: Final = LISTED_SCHEDULES

TABLE_RULE: Final = (
    "per row: the growth rate of the smallest kick (rgflow.stability.growth_rates, the window "
    "cut at the trusted horizon of rgflow.trust); where that horizon ends before the window "
    "and the observable is the distance, the tree route's rate (rgflow.stability.tree_rates, "
    "no resampling; by default one run of 64 members to g = 24 in d = 2 and 22 in d = 3, "
    "its error the jackknife over 16 groups of members) on [dim, tree generations] instead; "
    "verdict: rgflow.verdicts.rate_verdict (Student-t over the replicas, or the jackknife's "
    "groups); 'linear': rgflow.stability.LINEAR_RULE over the two kicks; "
    "'grains': 2^(window stop), the grains per block at the window's last generation"
)


def row_key(case: Case, schedule: str) -> str:
    """The name of one row of the table: ``d|fixed point|perturbation|schedule``."""
    return f"{case.dim}|{case.fixed_point}|{case.perturbation}|{schedule}"


def stability_table(
    *,
    dims: Sequence[int] = (2, 3),
    n: int = 8192,
    generations: int = 30,
    replicas: int = 4,
    seed: int = 20261218,
    schedules: Sequence[str] = TABLE_SCHEDULES,
    tree_generations: int | None = None,
    tree_members: int = TREE_MEMBERS,
    tree_replicas: int = 1,
    cases: Sequence[Case] = TABLE_CASES,
    completed: Mapping[str, Mapping[str, Any]] | None = None,
    on_row: Callable[[str, dict[str, Any]], None] | None = None,
) -> xr.Dataset:
    """Growth rates and verdicts of every case x schedule (see the module docstring).

    Parameters
    ----------
    dims : sequence of {2, 3}
        Dimensions to include.
    n, generations, replicas, seed
        Pool size, generations, replicas per kick and base seed of every
        :func:`rgflow.stability.growth_rates` call.
    schedules : sequence of str
        Joining schedules (``random_axis`` is run in d = 2 only).
    tree_generations, tree_members, tree_replicas
        Size of the tree route (``tree_members * 2^tree_generations`` fresh draws per
        replica); ``tree_generations`` None: :data:`TREE_GENERATIONS` of the row's dimension;
        one replica: the jackknife over members (``rgflow.stability.tree_rates``).
    cases : sequence of Case
        The rows (default :data:`TABLE_CASES`).
    completed : mapping of str to dict, optional
        Rows already computed with the same parameters (by :func:`row_key`), e.g. from a
        checkpoint: they are taken as they are, not run again.  Every row is a function of
        the parameters and the seed alone, so a resumed table equals an uninterrupted one.
    on_row : callable, optional
        Called as ``on_row(key, record)`` after each row is computed (a checkpoint hook).

    Returns
    -------
    xarray.Dataset
        Dim ``row``, with coordinates ``dim``, ``fixed_point``, ``perturbation``,
        ``observable``, ``kick_parameter``, ``schedule``; variables ``rate``, ``rate_error``,
        ``verdict``, ``route`` (pool / tree), ``window_start``, ``window_stop``, ``horizon``,
        ``horizon_limited_by``, ``linear``, ``kick``, ``pool_rate``, ``pool_rate_error`` (the
        pool's, also where the tree decides), ``kick_large``, ``rate_large_kick``,
        ``rate_error_large_kick``, ``exact_rate`` (:data:`EXACT_RATES`, NaN where there is no
        closed form); rules in ``attrs``.
    """
    for d in dims:
        if d not in (2, 3):
            raise InputError(f"dims: each must be 2 or 3, got {d!r}")
    int_in("n", n, 8)
    int_in("generations", generations, 2)
    int_in("replicas", replicas, 2)
    if tree_generations is not None:
        int_in("tree_generations", tree_generations, 2)
    int_in("tree_members", tree_members, 64)
    int_in("tree_replicas", tree_replicas, 1)

    for s in schedules:
        check_listed(s)
    records: list[dict[str, Any]] = []
    for case in cases:
        if case.dim not in dims:
            continue
        for schedule in schedules:
            if case.dim == 3 and schedule == "random_axis":
                continue
            key = row_key(case, schedule)
            if completed is not None and key in completed:
                record = dict(completed[key])
                if "reason" not in record:  # a row of an older checkpoint: its reason now
                    record["reason"] = vd.rate_verdict_reason(
                        record["rate"], record["rate_error"],
                        replicas=record.get("verdict_replicas", replicas))
                records.append(record)
                continue
            window = case.window
            if window is not None and window[1] > generations:
                window = (min(window[0], generations - 1), generations)
            ds = growth_rates(case.dim, case.ensemble, schedule, list(case.kicks), n=n,
                              generations=generations, replicas=replicas, seed=seed,
                              observable=case.observable, kick_parameter=case.kick_parameter,
                              window=window, **case.fixed)
            rec: dict[str, Any] = {
                "dim": case.dim, "fixed_point": case.fixed_point,
                "perturbation": case.perturbation, "observable": case.observable,
                "kick_parameter": ds.attrs["kick_parameter"], "schedule": schedule,
                "kick": float(ds.kick[0]), "pool_rate": float(ds.rate[0]),
                "pool_rate_error": float(ds.rate_error[0]),
                "kick_large": float(ds.kick[-1]), "rate_large_kick": float(ds.rate[-1]),
                "rate_error_large_kick": float(ds.rate_error[-1]),
                "window_start": int(ds.window_start[0]), "window_stop": int(ds.window_stop[0]),
                "horizon": int(ds.horizon[0]),
                "horizon_limited_by": str(ds.horizon_limited_by[0].values),
                "linear": bool(ds.linear), "route": "pool",
                "rate": float(ds.rate[0]), "rate_error": float(ds.rate_error[0]),
            }
            requested_stop = window[1] if window is not None else generations
            if case.observable == "distance" and rec["horizon"] < requested_stop:
                # the pool's measured trust ends before the window: the exact route decides
                tree_g = tree_generations or TREE_GENERATIONS[case.dim]
                tr = tree_rates(case.dim, case.ensemble, schedule, float(case.kicks[0]),
                                generations=tree_g, members=tree_members,
                                replicas=tree_replicas, seed=seed,
                                kick_parameter=case.kick_parameter,
                                window=(case.dim, tree_g), **case.fixed)
                rec.update(route="tree", rate=float(tr.rate), rate_error=float(tr.rate_error),
                           window_start=int(tr.window_start), window_stop=int(tr.window_stop))
                verdict_replicas = int(tr.attrs["error_replicas"])
            else:
                verdict_replicas = replicas
            # a block after g generations holds 2^g grains: the physical size the window covers
            rec["grains"] = float(2.0 ** rec["window_stop"])
            rec["exact_rate"] = EXACT_RATES.get((case.fixed_point, case.perturbation), math.nan)
            # the count whose Student-t threshold the verdict takes: replicas, or the groups
            # of the tree's jackknife
            rec["verdict_replicas"] = verdict_replicas
            rec["verdict"] = vd.rate_verdict(rec["rate"], rec["rate_error"],
                                             replicas=verdict_replicas)
            # the verdict in one sentence: a neutral verdict that only too few replicas give
            # says that more replicas are needed, and how many
            rec["reason"] = vd.rate_verdict_reason(rec["rate"], rec["rate_error"],
                                                   replicas=verdict_replicas)
            records.append(rec)
            if on_row is not None:
                on_row(key, rec)
    if not records:
        raise InputError(f"dims: no case of the table has d in {list(dims)}")
    coords = ("dim", "fixed_point", "perturbation", "observable", "kick_parameter", "schedule")
    out = xr.Dataset(
        {key: (("row",), np.array([r[key] for r in records]))
         for key in records[0] if key not in coords},
        coords={key: (("row",), np.array([r[key] for r in records])) for key in coords},
    )
    out.attrs.update({
        "table_rule": TABLE_RULE, "verdict_rule": vd.RATE_VERDICT_RULE,
        "horizon_rule": "rgflow.trust.TRUST_RULES",
        "exact_rates": "linear order, symbolic.stability (EXACT_RATES)", "n": n,
        "generations": generations,
        "replicas": replicas, "seed": seed, "schedules": json.dumps(list(schedules)),
        "dims": json.dumps(list(dims)),
        "tree_generations": json.dumps(tree_generations or {
            d: TREE_GENERATIONS[d] for d in dims}),
        "tree_members": tree_members, "tree_replicas": tree_replicas, "rgflow_version": __version__,
    })
    return out
