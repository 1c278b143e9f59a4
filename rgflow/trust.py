"""How far a pool run can be trusted: the trust criterion on the whole law (pure numerics).

A pool of ``N`` is an exact sample of the map's law only while its members' family trees are
made of independent draws.  The genealogy (:mod:`rgflow.pool.genealogy`) fixes the scale:
after ``g`` generations the pool carries the information of about ``N_eff ~ N / 2^(g+1)``
independent draws (the design effect of its shared ancestry, exact in expectation).  For a law
with finite variance that is harmless (the average of ``2^g`` draws from the pool's own
empirical law has the right width: the narrow clouds stay on ``2^(-g/2)``); for a law with
Cauchy-like tails (chart coordinates are ratios whose denominator crosses zero) the average of
``2^g`` draws is set by the tail of the empirical law at scale ``2^g``, which only ``N / 2^g``
originals sample, and the pool's law first wanders and then collapses.

The criterion (:data:`TRUST_RULES`) is the shortest of three horizons, computed by
:func:`trust_horizon`; what lies past it is the business of :func:`beyond_horizon`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
from scipy import stats as sps

from rgflow import verdicts as vd
from rgflow.errors import InputError
from rgflow.pool.genealogy import ancestry_moments
from rgflow.pool.statistics import QUANTILES
from rgflow.pool.trace import TRACE_OBSERVABLES

#: Effective independent draws below which a heavy-tailed law is not trusted.
N_EFF_MIN: Final = 128
#: Ratio of the 90 % to the 50 % quantile of the chart spread above which a law is heavy-tailed
#: (the d = 2 chart spread is a 2-d norm: Gaussian cloud (Rayleigh) sqrt(ln 10 / ln 2) = 1.82;
#: the Cauchy axis law and the gaussian ensemble measure 5.8 - 6.7).
HEAVY_TAIL_RATIO: Final = 4.0
#: Quantile levels of the law comparison (the 1 % / 99 % tails are too noisy to compare).
LAW_QUANTILES: Final = (0.1, 0.25, 0.5, 0.75, 0.9)
#: Observables whose quantile series enter the law comparison.
LAW_OBSERVABLES: Final = ("chart_spread", "chi")
#: Differences of replica-mean logs between N and N/4 below this never end the horizon: 0.1 %
#: is of no consequence to any rate or verdict here (a conserved observable's N and N/4 means
#: differ by 1e-6 with standard errors of 1e-7, significant and meaningless).
LOG_TOLERANCE: Final = 1e-3
#: Family-wise level of the agreement check over all its generations, observables and levels.
AGREEMENT_LEVEL: Final = 1e-3
#: Error of one pool's log quantile beyond its members' iid sampling error (the departure
#: from the exact route) and difference between the N and N/4 pools (the size check) below
#: which nothing disagrees, however significant.  The pools of one run always drift apart
#: beyond their members' iid sampling error once they share ancestry (the design effect of
#: ``rgflow.pool.genealogy`` grows as 2^g), for narrow clouds too, where it is harmless: what
#: ends the trust is an error that matters, 10 % in a quantile of the law (measured: the
#: replicas of the exact Cauchy axis law at N = 16384 pass it at g = 10 and reach factors of
#: 2 - 15 by g = 14; narrow clouds' at g ~ log2 N - 4, where their distance plateaus at
#: eps / sqrt N).
AGREEMENT_TOLERANCE: Final = 0.1
#: Order-statistic (iid) error of a log quantile above which it is not compared, by any check
#: or by the departure: a 10 % statement cannot be made on a quantile whose own sampling error
#: is half of that (the 10 % quantile of chi at N = 4096 has 0.094).  The cells left are
#: the well-posed ones.
WELL_POSED_ERROR: Final = 0.05
#: The agreement check's excess error above which a generation disagrees: below the
#: departure's 10 % (:data:`AGREEMENT_TOLERANCE`) by the margin four replicas' estimate of it
#: needs (calibrated against the tree route, ``studies/results/full/trust_calibration.json``:
#: 0.1 is blind where the excess grows by a few % per generation).
EXCESS_TOLERANCE: Final = 0.08
#: The traced observables the agreement check compares (``rgflow.pool.trace``); the chart
#: spread is left out: it is measured from each pool's own median, whose sampling noise moves
#: its low quantiles by more than their order-statistic error.
AGREEMENT_OBSERVABLES: Final = ("chi", "one_minus_chi", "pair_distance")

#: Memory the lattice-mode route may use (two population buffers), bytes.
LATTICE_MEMORY: Final = 2 * 1024**3

TRUST_RULES: Final = f"""(the trusted horizon ``g_trust`` of a pool run of ``N`` members):

* **Distance check** ``g_distance``: the N vs N/4 comparison of the replica-mean log median
  distance to the tested set (``rgflow.verdicts.trusted_horizon``); here and in the law check a
  difference counts only if it also exceeds {LOG_TOLERANCE:g} in the log (0.1 %: of no
  consequence to any rate, however significant).
* **Law check** ``g_law``: the same comparison for the change since generation 0 of the log
  of every quantile {LAW_QUANTILES} of every observable {LAW_OBSERVABLES} (the whole law, not
  one number; the change, because estimators of one initial law at N and N/4 can differ by an
  N-dependent bias of their reference point, 3 % in the 90 % chart-spread quantile of a
  narrow cloud at N = 4096 vs 1024, which says nothing of the flow),
  Bonferroni-corrected over generations and all these series together; series that are zero
  (a population on the FPA set has chi = 0) are left out.
* **Genealogy bound** ``g_genealogy``: if the law is heavy-tailed (the ratio of the 90 % to the
  50 % quantile of the chart spread exceeds {HEAVY_TAIL_RATIO} at some generation up to the
  bound, replica mean of the full pool), the last generation at which the effective number of
  independent draws ``N_eff = N T / (T + (N - 1) S)`` (``T``, ``S``: expected self and pair
  ancestry overlap, ``rgflow.pool.genealogy.ancestry_moments``) is at least {N_EFF_MIN};
  otherwise no bound (the run length).  ``N_eff ~ N / 2^(g+1)``: the bound is about
  ``log2 N - 8``.
* **Replica agreement** ``g_agreement``: see :data:`AGREEMENT_RULE` (measured: the spread of
  independent replica pools against the sampling error of one pool's members, i.e. the pool's
  measured design effect, the effect of its shared ancestry on the quantiles, in place of the
  expected ``N_eff``), and the size agreement of the same traced laws at N and N/4
  (:data:`SIZE_RULE`: a bias that shared ancestry gives every replica alike); the shorter of
  the two.
* ``g_trust = min(g_distance, g_agreement)`` where traced replica pools are given
  (``growth_rates``, ``law_rates``); the law check and the genealogy bound are then reported
  (``horizon_law``, ``horizon_genealogy``) but do not end the horizon (the calibration against
  the tree route, ``studies/results/full/trust_calibration.json``: the agreement and size
  checks see the law's departure by themselves, the law check's 0.1 % relevance ends broad
  laws' horizons many generations before it, the genealogy formula is blind or short).
  Without them (the scan's tasks) ``g_trust = min(g_distance, g_law, g_genealogy)``.  The one
  that sets it is named.
* **Past the horizon** nothing is *stable*, *unstable*, *neutral* or *collapsed*: a verdict
  whose window would need generations past ``g_trust`` is *pool-limited*, and the report
  names the route that reaches further: lattice mode (no resampling, no shared ancestry) for
  ``d log2 L - 2d`` generations, ``L`` the largest power of 2 whose two buffers of ``L^d``
  members fit in {LATTICE_MEMORY / 1024**3:.0f} GiB, or the tree route
  (``rgflow.tree.run_tree``: exact to any generation its time allows).
* **Calibration** (``studies/trust_calibration.py``, ``tests/test_trust.py``): against the
  tree route's exact law, the horizon must not pass the generation at which one pool's law
  departs from the exact one by more than {AGREEMENT_TOLERANCE:g} beyond its members' iid error
  (:data:`DEPARTURE_RULE`), nor end more than four generations before it."""


def genealogy_horizon(n: int, generations: int, n_eff_min: float = N_EFF_MIN) -> int:
    """Last generation ``<= generations`` at which the expected ``N_eff >= n_eff_min``."""
    _, _, effective = ancestry_moments(n, generations)
    ok = np.flatnonzero(effective < n_eff_min)
    return generations if ok.size == 0 else max(int(ok[0]) - 1, 0)


def _level_index(level: float) -> int:
    matches = np.flatnonzero(np.isclose(QUANTILES, level))
    if matches.size != 1:
        raise InputError(f"level: {level} is not one of the pool's quantile levels {QUANTILES}")
    return int(matches[0])


def tail_ratio(chart_spread: np.ndarray) -> np.ndarray:
    """Ratio of the 90 % to the 50 % quantile of the chart spread, per generation.

    ``chart_spread`` has shape ``(..., generation, quantile)`` on the pool's ``QUANTILES``.
    """
    q = np.asarray(chart_spread, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return q[..., _level_index(0.9)] / q[..., _level_index(0.5)]


def law_horizon(
    full: Sequence[Mapping[str, np.ndarray]],
    quarter: Sequence[Mapping[str, np.ndarray]],
    observables: Sequence[str] = LAW_OBSERVABLES,
) -> int:
    """N vs N/4 horizon on the whole law (see :data:`TRUST_RULES`).

    ``full`` and ``quarter`` are the runs (replicas) of the two pools, each a mapping with the
    quantile arrays ``(generation, quantile)`` of ``observables`` (default
    :data:`LAW_OBSERVABLES`).
    """
    series = []
    for name in observables:
        for level in LAW_QUANTILES:
            k = _level_index(level)
            a = np.array([r[name][:, k] for r in full], dtype=float)
            b = np.array([r[name][:, k] for r in quarter], dtype=float)
            if not (np.all(a > 0) and np.all(b > 0)):  # zero (on a set) or missing: no log
                continue
            # the change since generation 0: two estimators of one initial law may differ
            # by an N-dependent bias of the reference point (the chart median of a finite
            # sample), which is not a property of the flow; the flow's N dependence is
            la, lb = np.log(a), np.log(b)
            series.append((la - la[:, :1], lb - lb[:, :1]))
    if not series:
        return min(len(full[0][observables[0]]), len(quarter[0][observables[0]])) - 1
    return min(vd.trusted_horizon(a, b, comparisons=len(series), tolerance=LOG_TOLERANCE)
               for a, b in series)


@dataclass(frozen=True)
class TrustHorizon:
    """The horizons of :data:`TRUST_RULES` and the one that sets ``trusted``."""

    trusted: int
    distance: int
    law: int
    genealogy: int
    heavy_tailed: bool
    tail_ratio_max: float
    limited_by: str  # "distance", "law", "agreement" or "" (the run length)
    agreement: int = -1  # -1: not checked (no traces)


#: The criteria whose shortest horizon is the trusted one when traced replicas are given
#: (``growth_rates``, ``law_rates``).  The law check and the genealogy bound are then reported
#: beside them but do not end the horizon (calibration against the exact tree route:
#: ``studies/trust_calibration.py``; the genealogy bound is a formula, not a measurement).
#: Without traces (the scan's tasks, whose replicas do not share their normals) it still
#: stands in for the measured check.
HORIZON_CRITERIA: Final = ("distance", "agreement")


def trust_horizon(
    full: Sequence[Mapping[str, np.ndarray]],
    quarter: Sequence[Mapping[str, np.ndarray]],
    n: int,
    log_distance_full: np.ndarray | None = None,
    log_distance_quarter: np.ndarray | None = None,
    resampled: bool = True,
    law_observables: Sequence[str] = LAW_OBSERVABLES,
    traces: Sequence[np.ndarray] | None = None,
    agreement_observables: Sequence[str] = AGREEMENT_OBSERVABLES,
    quarter_traces: Sequence[np.ndarray] | None = None,
    trace_summaries: Sequence[np.ndarray] | None = None,
    quarter_summaries: Sequence[np.ndarray] | None = None,
) -> TrustHorizon:
    """Trusted horizon of a pool run of ``n`` members by :data:`TRUST_RULES`.

    Parameters
    ----------
    full, quarter : sequences of mappings
        Per replica, the quantile arrays ``(generation, quantile)`` of ``chart_spread`` and
        ``chi`` at ``N`` and at ``N/4``.
    n : int
        Population size of the full pool.
    log_distance_full, log_distance_quarter : arrays (replica, generation), optional
        Log median distance to the tested set (the distance check); without them no distance
        check.
    resampled : bool
        Whether members are drawn with replacement (pool mode); lattice mode shares no
        ancestry, and the genealogy bound does not apply.
    law_observables : sequence of str
        The observables of the law check (default :data:`LAW_OBSERVABLES`; a growth rate
        checks the law of its own observable and the chart spread).
    traces : sequence of arrays, optional
        Per replica pool of ``N`` (sharing one realisation of the normals), the traced
        members ``(generation, observable, member)`` of the agreement check
        (:func:`replica_agreement`); without them no agreement check.
    agreement_observables : sequence of str
        The traced observables the agreement check compares.
    quarter_traces : sequence of arrays, optional
        The traced members of the pools of ``N / 4`` (:func:`size_agreement`).
    trace_summaries, quarter_summaries : sequences of arrays, optional
        In place of ``traces`` and ``quarter_traces``: their :func:`trace_summary` (all
        :data:`~rgflow.pool.trace.TRACE_OBSERVABLES`), e.g. kept from an earlier run.
    """
    last = min(r["chart_spread"].shape[0] for r in full) - 1
    distance = last
    if log_distance_full is not None and log_distance_quarter is not None:
        distance = vd.trusted_horizon(log_distance_full, log_distance_quarter,
                                      tolerance=LOG_TOLERANCE)
    law = law_horizon(full, quarter, law_observables)
    bound = genealogy_horizon(n, last)
    ratios = np.array([tail_ratio(r["chart_spread"]) for r in full])
    with np.errstate(invalid="ignore"):
        mean_ratio = np.nanmean(ratios[:, : bound + 1], axis=0) if ratios.size else ratios
    finite = mean_ratio[np.isfinite(mean_ratio)]
    ratio_max = float(finite.max()) if finite.size else math.nan
    heavy = bool(finite.size and ratio_max > HEAVY_TAIL_RATIO)
    genealogy = bound if heavy and resampled else last
    if traces is not None and trace_summaries is None:
        # every traced quantile once, for both checks
        trace_summaries = [trace_summary(t) for t in traces]
    if quarter_traces is not None and quarter_summaries is None:
        quarter_summaries = [trace_summary(t) for t in quarter_traces]
    if trace_summaries is not None:
        summaries = list(trace_summaries)
        if len(summaries) < 2:
            raise InputError("traces: the agreement check needs at least two replica pools")
        compared = _columns(agreement_observables)
        agreement = min(_agreement([x[:, compared] for x in summaries], AGREEMENT_LEVEL,
                                   EXCESS_TOLERANCE).horizon, last)
        if quarter_summaries is not None:
            quarters = [x[:, compared] for x in quarter_summaries]
            agreement = min(agreement, _size([x[:, compared] for x in summaries], quarters,
                                             AGREEMENT_LEVEL, AGREEMENT_TOLERANCE))
        horizons = {name: {"distance": distance, "law": law, "agreement": agreement}[name]
                    for name in HORIZON_CRITERIA}
    else:
        # no traced replicas (the scan's tasks): the expected-ancestry formula stands in
        agreement = last
        horizons = {"distance": distance, "law": law, "genealogy": genealogy}
    trusted = min(horizons.values())
    limited_by = "" if trusted >= last else min(horizons, key=lambda k: horizons[k])
    return TrustHorizon(trusted, distance, law, genealogy, heavy, ratio_max, limited_by,
                        agreement if trace_summaries is not None else -1)


#: Two-sided level of one generation's departure test, and the run of consecutive generations
#: that must depart (a persistent departure, not one noisy generation among many).
DEPARTURE_LEVEL: Final = 0.01
DEPARTURE_RUN: Final = 3


def departure_generation(
    log_series: Sequence[np.ndarray], log_exact: Sequence[np.ndarray | None] | None = None
) -> int:
    """First generation at which a pool's law departs from the exact law beyond its noise.

    ``log_series`` is a list of arrays ``(replica, generation)``: the log of the statistics
    (quantiles) whose exact values are known; ``log_exact`` the exact log values per
    generation for each (``None``: the law is fixed and generation 0, an independent sample
    of it, is the reference, its own replica standard error included).  A generation departs
    in a series when its replica mean differs from the exact value by more than the two-sided
    ``DEPARTURE_LEVEL`` Student-t value (``replicas - 1`` degrees of freedom) times its
    standard error; the law departs at the first generation that starts ``DEPARTURE_RUN``
    consecutive departing generations of one series.  Returns the number of generations + 1
    (one past the run) if none departs.
    """
    series = [np.atleast_2d(np.asarray(x, dtype=float)) for x in log_series]
    if not series or any(x.shape[0] < 2 for x in series):
        raise InputError("log_series: need at least one series with two or more replicas")
    exact = list(log_exact) if log_exact is not None else [None] * len(series)
    n_gen = min(x.shape[1] for x in series)
    first = n_gen
    for x, ref in zip(series, exact, strict=True):
        reps = x.shape[0]
        crit = float(sps.t.ppf(1.0 - DEPARTURE_LEVEL / 2.0, reps - 1))
        if ref is None:
            ref_value = np.full(n_gen, x[:, 0].mean())
            ref_var = x[:, 0].var(ddof=1) / reps
        else:
            ref_value, ref_var = np.asarray(ref, dtype=float)[:n_gen], 0.0
        se = np.sqrt(x[:, :n_gen].var(axis=0, ddof=1) / reps + ref_var)
        departs = np.abs(x[:, :n_gen].mean(axis=0) - ref_value) > crit * se
        departs[0] = departs[0] and ref is not None
        for g in range(n_gen - DEPARTURE_RUN + 1):
            if departs[g : g + DEPARTURE_RUN].all():
                first = min(first, g)
                break
    return first


def lattice_route(dim: int, memory: float = LATTICE_MEMORY) -> tuple[int, int]:
    """Largest lattice side ``L`` (a power of 2) whose two buffers fit in ``memory`` bytes,
    and the generations ``d log2 L - 2d`` lattice mode runs without resampling there."""
    if dim not in (2, 3):
        raise InputError(f"dim: must be 2 or 3, got {dim}")
    member = 8 * (3 if dim == 2 else 18)  # canonical Mandel rows, float64
    log2_side = int(math.floor(math.log2(memory / (2 * member)) / dim))
    return 2**log2_side, dim * log2_side - 2 * dim


def beyond_horizon(dim: int, n: int, trusted: int, needed: int) -> str:
    """What the pool cannot say past ``trusted`` when ``needed`` generations are wanted, and
    the route that reaches further (empty if the horizon suffices)."""
    if trusted >= needed:
        return ""
    return (
        f"pool of N = {n} trusted to g = {trusted}, the verdict needs g = {needed}: "
        f"pool-limited; the tree route (rgflow.stability.tree_rates: no resampling, exact at "
        f"every generation) reaches g = {needed} ({2.0**needed:.2g} grains per block)"
    )


# ------------------------------------------------------------------ replica agreement
AGREEMENT_RULE: Final = f"""Replica agreement ``g_agreement`` (measured from the pool's own
data, no exact law and no expected ancestry): at every generation, for each traced
observable (``rgflow.pool.trace``: the isotropic fraction chi, whose ranks are those of the
distances to the FPA and pressureless sets, ``1 - chi``, and the pair distance
``||P_a - P_b||`` of disjoint member pairs, the law's width without a reference point) and each
quantile level {LAW_QUANTILES}, the log quantile ``l_r`` of every independent replica pool
``r`` (sharing one realisation of the normals) and the sampling error that one pool's members
imply, ``s_r`` (distribution-free: half the log distance between the order statistics at ranks
``n p +- sqrt(n p (1 - p))`` of its ``n`` traced members, valid for heavy tails); quantiles
with ``s = rms_r(s_r)`` above {WELL_POSED_ERROR:g} are not compared (no 10 % statement can be
made on them).  The pool's *design effect* per generation and observable,
``DE = mean over levels of var_r(l_r) / s^2`` (its shared ancestry inflates every quantile's
error by ``sqrt(DE)``; pooled over the levels: ``L (R - 1)`` degrees of freedom, where one
level's ``R - 1`` = 3 cannot resolve it), is significant when it exceeds the
``1 - {AGREEMENT_LEVEL:g} / K`` quantile of ``chi^2(L (R - 1)) / (L (R - 1))`` (``K`` =
generations x observables, Bonferroni).  A generation disagrees when some observable's design
effect is significant and makes a quantile's excess error ``s sqrt(DE - 1)`` exceed
{EXCESS_TOLERANCE:g} in the log (pools that share ancestry always drift apart beyond their
members' iid error, harmlessly at first: what ends the trust is an excess that matters, just
below the departure's {AGREEMENT_TOLERANCE:g}).  ``g_agreement`` is the last generation before
the first disagreeing one (the run length if none).  This is R-hat's between- vs within-chain
comparison (Vehtari, Gelman, Simpson, Carpenter and Buerkner, Bayesian Analysis 16, 667
(2021)) on the quantiles that the rates and verdicts read, with rank-based (order-statistic)
within-pool errors."""


def _log_quantiles(values: np.ndarray) -> np.ndarray:
    """``(len(LAW_QUANTILES), 2)``: the log nearest-rank quantile of the positive ``values`` at
    each level and its order-statistic error (NaN with fewer than 16 values), one sort."""
    x = np.sort(values[np.isfinite(values) & (values > 0)])
    n = x.size
    out = np.full((len(LAW_QUANTILES), 2), np.nan)
    if n < 16:
        return out
    for j, level in enumerate(LAW_QUANTILES):
        k = min(max(int(math.ceil(level * n)) - 1, 0), n - 1)
        half = math.sqrt(n * level * (1.0 - level))
        lo = min(max(int(math.floor(level * n - half)), 0), n - 1)
        hi = min(max(int(math.ceil(level * n + half)), 0), n - 1)
        out[j] = math.log(x[k]), 0.5 * (math.log(x[hi]) - math.log(x[lo]))
    return out


def trace_summary(trace: np.ndarray) -> np.ndarray:
    """``(generation, observable, level, 2)``: :func:`_log_quantiles` of every generation and
    traced observable of one pool's trace ``(generation, observable, member)``, computed once
    for every check that reads it."""
    arr = np.asarray(trace, dtype=float)
    return np.array([[_log_quantiles(arr[g, k]) for k in range(arr.shape[1])]
                     for g in range(arr.shape[0])])


def _columns(observables: Sequence[str]) -> list[int]:
    return [TRACE_OBSERVABLES.index(name) for name in observables]


@dataclass(frozen=True)
class Agreement:
    """The replica-agreement check of :data:`AGREEMENT_RULE`.

    Attributes
    ----------
    horizon : int
        ``g_agreement``.
    statistic : numpy.ndarray
        ``(generation,)`` the largest design effect ``DE`` over the observables whose excess
        error exceeds the tolerance (0 where none does).
    critical : float
        The ``DE`` above which such a generation disagrees.
    spread : numpy.ndarray
        ``(generation,)`` the largest replica spread ``std_r(l_r)`` of a well-posed log
        quantile.
    """

    horizon: int
    statistic: np.ndarray
    critical: float
    spread: np.ndarray


def replica_agreement(traces: Sequence[np.ndarray], level: float = AGREEMENT_LEVEL,
                      tolerance: float = EXCESS_TOLERANCE,
                      observables: Sequence[str] = AGREEMENT_OBSERVABLES) -> Agreement:
    """The replica-agreement horizon (:data:`AGREEMENT_RULE`).

    Parameters
    ----------
    traces : sequence of arrays
        Per replica, ``(generation, observable, member)`` traced values
        (``rgflow.pool.trace.member_trace`` per generation, observables
        ``rgflow.pool.trace.TRACE_OBSERVABLES``); at least two replicas.  The observables of
        :data:`AGREEMENT_OBSERVABLES` are compared.
    level : float
        Family-wise level.
    tolerance : float
        Excess error of a log quantile (``s sqrt(DE - 1)``) below which no generation
        disagrees.
    observables : sequence of str
        The traced observables compared (a rate is trusted as far as the law of what it
        measures is: a width rate compares ``pair_distance`` only).
    """
    if len(traces) < 2:
        raise InputError("traces: the agreement check needs at least two replica pools")
    return _agreement([trace_summary(t)[:, _columns(observables)] for t in traces], level,
                      tolerance)


def _well_posed(quantiles: np.ndarray) -> np.ndarray:
    """``(gen, obs, level)``: finite in every pool, iid error at most :data:`WELL_POSED_ERROR`.
    ``quantiles``: ``(replica, gen, obs, level, 2)``."""
    finite = np.all(np.isfinite(quantiles), axis=(0, 4))
    with np.errstate(invalid="ignore"):
        error = np.sqrt(np.mean(quantiles[..., 1] ** 2, axis=0))
        return finite & (error <= WELL_POSED_ERROR)


def design_effect(quantiles: np.ndarray) -> np.ndarray:
    """``(gen, obs)``: the replicas' variance of the well-posed log quantiles over their iid
    error squared, averaged over the levels (at least 1; 1 where no level is well posed or
    with fewer than two replicas).  ``quantiles``: ``(replica, gen, obs, level, 2)``."""
    if quantiles.shape[0] < 2:
        return np.ones(quantiles.shape[1:3])
    ok = _well_posed(quantiles)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.var(quantiles[..., 0], axis=0, ddof=1) / np.mean(quantiles[..., 1] ** 2, axis=0)
        ratio = np.where(ok & np.isfinite(ratio), ratio, np.nan)
        counts = np.sum(ok, axis=-1)
        effect = np.where(counts > 0, np.nansum(ratio, axis=-1) / np.maximum(counts, 1), 1.0)
    return np.maximum(effect, 1.0)


#: One-sided level of the upper bound on a measured design effect that the size check plugs
#: into its errors (a few replicas estimate it with ``L (R - 1)`` degrees of freedom: with 2
#: replicas its point estimate is often 1 where the pool's is 3, and the check then fires on
#: noise; the bound is 3.1 times the estimate with 2 replicas, 1.75 with 4, 1.4 with 8).
EFFECT_BOUND_LEVEL: Final = 0.1


def _effect_bound(quantiles: np.ndarray) -> np.ndarray:
    """``(gen, obs)``: the :data:`EFFECT_BOUND_LEVEL` upper confidence bound of
    :func:`design_effect` (chi-square with ``levels x (replicas - 1)`` degrees of freedom)."""
    dof = quantiles.shape[3] * max(quantiles.shape[0] - 1, 1)
    return design_effect(quantiles) * dof / float(sps.chi2.ppf(EFFECT_BOUND_LEVEL, dof))


def _agreement(summaries: Sequence[np.ndarray], level: float, tolerance: float) -> Agreement:
    """:func:`replica_agreement` on the replicas' :func:`trace_summary` of the compared
    observables."""
    reps = len(summaries)
    n_gen = min(x.shape[0] for x in summaries)
    quantiles = np.stack([x[:n_gen] for x in summaries])  # (replica, gen, obs, level, 2)
    levels = quantiles.shape[3]
    dof = levels * (reps - 1)
    critical = float(sps.chi2.isf(level / (n_gen * quantiles.shape[2]), dof) / dof)
    ok = _well_posed(quantiles)
    effect = design_effect(quantiles)  # (gen, obs)
    with np.errstate(invalid="ignore"):
        error = np.sqrt(np.mean(quantiles[..., 1] ** 2, axis=0))
        excess = np.where(ok, error * np.sqrt(effect - 1.0)[..., None], 0.0)
        sd = np.where(ok, np.std(quantiles[..., 0], axis=0, ddof=1), 0.0)
    matters = np.any(excess > tolerance, axis=-1)  # (gen, obs)
    stat = np.where(matters, effect, 0.0).max(axis=1)
    bad = np.flatnonzero(stat > critical)
    horizon = n_gen - 1 if bad.size == 0 else max(int(bad[0]) - 1, 0)
    return Agreement(horizon, stat, critical, sd.reshape(n_gen, -1).max(axis=1))


SIZE_RULE: Final = f"""Size agreement ``g_size`` (measured): every compared traced log
quantile at ``N`` and at ``N / 4`` (each the replica mean; its error the members'
order-statistic error times the square root of the pool's measured design effect over the
replicas, :func:`design_effect`, at its {EFFECT_BOUND_LEVEL:g} upper confidence bound;
quantiles that are not well posed at ``N`` left out); a
generation disagrees when the two differ by more than the normal two-sided
``{AGREEMENT_LEVEL:g} / K`` value times their combined error (Bonferroni over generations,
observables and levels) and by more than {AGREEMENT_TOLERANCE:g} in the log.  Shared ancestry
biases every replica of one size alike (two members with common ancestors are alike, so a
law's width shrinks), which replicas of one size cannot see; the quarter pool shares four
times as much at the same generation and shows the bias about two generations earlier."""


def size_agreement(full: Sequence[np.ndarray], quarter: Sequence[np.ndarray],
                   level: float = AGREEMENT_LEVEL, tolerance: float = AGREEMENT_TOLERANCE,
                   observables: Sequence[str] = AGREEMENT_OBSERVABLES) -> int:
    """Last generation at which the pools of ``N`` and ``N / 4`` agree (:data:`SIZE_RULE`).

    ``full``, ``quarter``: per replica, traced members ``(generation, observable, member)``.
    """
    if not full or not quarter:
        raise InputError("full, quarter: the size check needs pools of both sizes")
    columns = _columns(observables)
    return _size(*([trace_summary(t)[:, columns] for t in pools] for pools in (full, quarter)),
                 level=level, tolerance=tolerance)


def _size(full: Sequence[np.ndarray], quarter: Sequence[np.ndarray], level: float,
          tolerance: float) -> int:
    """:func:`size_agreement` on the pools' :func:`trace_summary` of the compared
    observables."""
    n_gen = min(x.shape[0] for x in [*full, *quarter])
    a = np.stack([x[:n_gen] for x in full])  # (replica, gen, obs, level, 2)
    b = np.stack([x[:n_gen] for x in quarter])
    tests = n_gen * a.shape[2] * a.shape[3]
    critical = float(sps.norm.isf(level / tests / 2.0))
    usable = _well_posed(a) & np.all(np.isfinite(b), axis=(0, 4))
    diff = np.abs(a[..., 0].mean(axis=0) - b[..., 0].mean(axis=0))
    se = np.sqrt(_effect_bound(a)[..., None] * np.mean(a[..., 1] ** 2, axis=0) / a.shape[0]
                 + _effect_bound(b)[..., None] * np.mean(b[..., 1] ** 2, axis=0) / b.shape[0])
    with np.errstate(invalid="ignore"):
        bad_cells = usable & (diff > tolerance) & (diff > critical * se)
    bad = np.flatnonzero(bad_cells.reshape(n_gen, -1).any(axis=1))
    return n_gen - 1 if bad.size == 0 else max(int(bad[0]) - 1, 0)


# ------------------------------------------------------------------ departure from the tree
#: Tree nodes a generation needs for its law to be a truth to judge a pool against (fewer:
#: the order-statistic errors of a few dozen nodes are too rough; no departure is judged).
DEPARTURE_MIN_NODES: Final = 256


#: Bootstrap resamples of the replica pools behind the departure's interval, and its levels.
DEPARTURE_BOOTSTRAP: Final = 200
DEPARTURE_INTERVAL: Final = (0.1, 0.9)

DEPARTURE_RULE: Final = f"""Departure of a pool from the exact route (``departure``): per
generation, each traced observable of the agreement check ({", ".join(AGREEMENT_OBSERVABLES)})
and each quantile level {LAW_QUANTILES}, the log quantile ``l_r`` of every replica pool (its
order-statistic error ``s_r``; ``R`` replicas, mean ``m``, variance ``v``, ``s^2`` the mean of
``s_r^2``) against the tree route's ``l_t`` (``rgflow.tree.run_tree`` on the same realisation
of the normals, all its runs' nodes pooled; error ``s_t``).  Only well-posed quantiles are
judged: ``s`` and ``s_t`` at most {WELL_POSED_ERROR:g}, and a tree level of at least
{DEPARTURE_MIN_NODES} nodes (fewer: no truth to judge against there).  One pool's error beyond
its members' iid sampling error is ``E = sqrt(max(v - s^2, 0) + max((m - l_t)^2 - s^2 / R -
s_t^2, 0))`` (its excess scatter and its bias); a generation departs when ``E`` exceeds
{AGREEMENT_TOLERANCE:g} in the log and is significant: ``D = (R - 1) v / s^2 + (m - l_t)^2 /
(s^2 / R + s_t^2)`` above the ``1 - {AGREEMENT_LEVEL:g} / K`` quantile of ``chi^2(R)`` (``K`` =
generations x observables x levels).  The departure is the first such generation.  Its
interval is the {DEPARTURE_INTERVAL[0]:g} - {DEPARTURE_INTERVAL[1]:g} quantiles of the
departure over {DEPARTURE_BOOTSTRAP} bootstrap resamples of the replica pools (where the
excess grows by a few % per generation near the tolerance, the first crossing is uncertain by
several generations: a truth with an error bar)."""


def tree_departure(pool: Sequence[np.ndarray], tree: Sequence[np.ndarray],
                   level: float = AGREEMENT_LEVEL,
                   tolerance: float = AGREEMENT_TOLERANCE,
                   observables: Sequence[str] = AGREEMENT_OBSERVABLES) -> int | None:
    """First generation at which a pool's law leaves the tree route's (:data:`DEPARTURE_RULE`).

    Parameters
    ----------
    pool : sequence of arrays
        Per replica pool, traced members ``(generation, observable, member)``
        (``rgflow.pool.trace.member_trace``).
    tree : sequence of arrays
        Per generation, the tree route's traced nodes ``(observable, node)`` (all runs).
    level, tolerance, observables
        As in :func:`replica_agreement`.

    Returns
    -------
    int or None
    """
    if len(pool) < 1:
        raise InputError("pool: the departure needs at least one pool replica")
    nodes = np.array([np.asarray(level).shape[1] for level in tree])
    reference = np.array([[_log_quantiles(np.asarray(level[k], dtype=float))
                           for k in range(np.asarray(level).shape[0])] for level in tree])
    return departure_of_summaries([trace_summary(t) for t in pool], reference, nodes, level,
                                  tolerance, observables)


def departure_of_summaries(pool: Sequence[np.ndarray], tree: np.ndarray, nodes: np.ndarray,
                           level: float = AGREEMENT_LEVEL,
                           tolerance: float = AGREEMENT_TOLERANCE,
                           observables: Sequence[str] = AGREEMENT_OBSERVABLES) -> int | None:
    """:func:`tree_departure` on :func:`trace_summary` arrays: ``pool`` per replica
    ``(generation, observable, level, 2)``, ``tree`` the same of the tree's nodes, ``nodes``
    the tree's node count per generation."""
    columns = _columns(observables)
    pools = [np.asarray(x)[:, columns] for x in pool]
    n_gen = min(min(x.shape[0] for x in pools), len(tree))
    quantiles = np.stack([x[:n_gen] for x in pools])  # (replica, gen, obs, level, 2)
    return _departure(quantiles, np.asarray(tree)[:n_gen, columns], np.asarray(nodes)[:n_gen],
                      level, tolerance)


def _departure(quantiles: np.ndarray, tree: np.ndarray, nodes: np.ndarray, level: float,
               tolerance: float) -> int | None:
    reps, n_gen = quantiles.shape[0], quantiles.shape[1]
    tests = n_gen * quantiles.shape[2] * quantiles.shape[3]
    critical = float(sps.chi2.isf(level / tests, reps))
    lt, st2 = tree[..., 0], tree[..., 1] ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        ok = (_well_posed(quantiles) & np.isfinite(lt) & (np.sqrt(st2) <= WELL_POSED_ERROR)
              & (nodes >= DEPARTURE_MIN_NODES)[:, None, None])
        logs = quantiles[..., 0]
        m = logs.mean(axis=0)
        v = logs.var(axis=0, ddof=1) if reps > 1 else np.zeros_like(m)
        s2 = np.mean(quantiles[..., 1] ** 2, axis=0)
        excess = np.sqrt(np.maximum(v - s2, 0.0)
                         + np.maximum((m - lt) ** 2 - s2 / reps - st2, 0.0))
        stat = (reps - 1) * v / s2 + (m - lt) ** 2 / (s2 / reps + st2)
        bad = ok & (excess > tolerance) & (stat > critical)
    hits = np.flatnonzero(bad.reshape(n_gen, -1).any(axis=1))
    return None if hits.size == 0 else int(hits[0])


def departure_interval(pool: Sequence[np.ndarray], tree: np.ndarray, nodes: np.ndarray,
                       seed: int, observables: Sequence[str] = AGREEMENT_OBSERVABLES,
                       resamples: int = DEPARTURE_BOOTSTRAP) -> tuple[int | None, int | None]:
    """The departure's interval (:data:`DEPARTURE_RULE`): the
    :data:`DEPARTURE_INTERVAL` quantiles of :func:`departure_of_summaries` over bootstrap
    resamples of the replica pools (seeded).  ``None`` stands for "no departure within the
    judged generations" (an end of the interval past them)."""
    columns = _columns(observables)
    pools = [np.asarray(x)[:, columns] for x in pool]
    n_gen = min(min(x.shape[0] for x in pools), len(tree))
    quantiles = np.stack([x[:n_gen] for x in pools])
    reference, count = np.asarray(tree)[:n_gen, columns], np.asarray(nodes)[:n_gen]
    rng = np.random.default_rng(seed)
    reps = quantiles.shape[0]
    found = []
    for _ in range(resamples):
        d = _departure(quantiles[rng.integers(0, reps, reps)], reference, count,
                       AGREEMENT_LEVEL, AGREEMENT_TOLERANCE)
        found.append(n_gen if d is None else d)
    lo, hi = (int(np.quantile(found, q, method="lower" if q < 0.5 else "higher"))
              for q in DEPARTURE_INTERVAL)
    return (None if lo >= n_gen else lo), (None if hi >= n_gen else hi)
