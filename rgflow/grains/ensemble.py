"""From a packing's grain constraints to initial populations of the RG, and where they flow.

* :func:`grain_ensemble`: one full ``p`` per interior grain, shape ``(N, 2, 2, 2, 2)``, for the
  pool engine (``rgflow.run_pool(2, "from_array", N, ..., population=p)``).  The 2x1 join is
  covariant under ``q -> -q`` of either block, so the grain signs do not matter here.
* :func:`grain_grid`: a ``(2^k, 2^k, 2, 2, 2, 2)`` grid for the lattice mode, by binning grains
  into cells and summing their (signed) ``q``.  Why the sum: a cell carries one uniform stress
  ``s``; each of its grains asks ``q^g : s = 0``, more equations than one constraint can hold,
  and the unit-weight combination ``(sum_g q^g) : s = 0`` is the one that survives averaging
  the grain equations over the cell -- the "local spatial average of p" of the paper.  This is
  where the sign dilemma bites: with raw signs the sum cancels to a boundary term (exactly
  zero for a cell made of whole unit cells of the lattice), with 'even grain' signs it is
  coherent.  Both are offered (``signs="raw"`` or ``"even"``); cells whose sum vanishes raise
  an error naming the cell rather than passing a zero constraint on.
* :func:`replica_flow_report`: the same for several independent packings (replicas), each
  iterated on its own, with the verdict of the median quantiles, its support across replicas
  and its standard errors (the rule is spelled out in :class:`ReplicaFlowReport`).
* :func:`flow_report`: iterate an ensemble with the pool engine (``rgflow.run_pool`` when it
  is available, otherwise a small local iteration with ``rgflow.combine``) and classify where
  it flows: towards FPA (``chi -> 0``), towards pressureless (``chi -> 1``), a narrow fixed
  distribution, or a broad one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from rgflow.blockmap import combine
from rgflow.errors import InputError
from rgflow.grains.constraints import LoopCentroid, grain_constraints
from rgflow.grains.ground_state import exact_signs
from rgflow.grains.packing import Packing, PackingError
from rgflow.pool.run import run_pool
from rgflow.pool.step import pair_indices
from rgflow.representation import isotropic_fraction, propagation_type, q_to_p
from rgflow.schedules import SCHEDULE_RECORDS
from rgflow.verdicts import location_class

ALTERNATING = SCHEDULE_RECORDS["alternating"]  # the schedule of the local iteration

Signs = Literal["raw", "even"]

#: Relative size below which a grain's or a cell's ``|q|`` counts as zero (no constraint).
ZERO_TOL = 1e-9


def _signed_q(packing: Packing, signs: Signs, loop_centroid: LoopCentroid) -> np.ndarray:
    """Grain ``q`` with the requested signs; refuses grains whose ``q`` vanishes.

    "Vanishes" is relative to the grain's own geometric scale ``sum_corners |r| |R|``.
    """
    if signs not in ("raw", "even"):
        raise InputError(f"signs: expected 'raw' or 'even', got {signs!r}")
    gc = grain_constraints(packing, loop_centroid)
    scale = np.zeros(packing.n_grains)
    np.add.at(scale, gc.corner_grain, np.linalg.norm(gc.r, axis=1) * np.linalg.norm(gc.R, axis=1))
    norms = np.linalg.norm(np.nan_to_num(gc.q), axis=(1, 2))
    bad = packing.interior & (norms <= ZERO_TOL * scale)
    if np.any(bad):
        g = int(np.flatnonzero(bad)[0])
        raise PackingError(
            f"grain {g}: its constraint q vanishes (|q| = {norms[g]:.3g} against a geometric "
            f"scale {scale[g]:.3g}; {int(bad.sum())} such grains): the geometry gives it no "
            "torque-balance constraint (e.g. contacts at the bond midpoints of a "
            "centrosymmetric lattice)"
        )
    q = gc.q
    if signs == "even":
        q = q * exact_signs(packing).signs[:, None, None]
    return q


def grain_ensemble(
    packing: Packing, *, signs: Signs = "raw", loop_centroid: LoopCentroid = "contacts"
) -> np.ndarray:
    """Full constraint tensors ``p`` of the interior grains, an initial pool population.

    Parameters
    ----------
    packing : Packing
    signs : {"raw", "even"}
        Raw signs of eq. 2, or multiplied by the 'even grain' signs (irrelevant to the join).
    loop_centroid : {"contacts", "area"}
        See :func:`rgflow.grains.constraints.loop_centroids`.

    Returns
    -------
    numpy.ndarray, shape (N, 2, 2, 2, 2)
        ``p_ijkl = e_ij q_kl`` for the ``N`` interior grains, in grain order.

    Raises
    ------
    PackingError
        If a grain's constraint vanishes (for example every grain of a lattice symmetric under
        inversion through its contacts); such a grain constrains nothing.
    """
    q = _signed_q(packing, signs, loop_centroid)[packing.interior]
    if q.shape[0] == 0:
        raise PackingError("packing: has no interior grain, so no grain constraint is defined")
    return q_to_p(q[:, None])


def grain_grid(
    packing: Packing,
    k: int,
    *,
    signs: Signs = "raw",
    loop_centroid: LoopCentroid = "contacts",
    offset=(1e-6, 1e-6),
) -> np.ndarray:
    """Lattice-mode initial grid: grains binned into ``2^k x 2^k`` cells, ``q`` summed per cell.

    Bins are the ``2^k x 2^k`` sub-cells of the periodic cell, along its lattice vectors (so
    grid axis 0 is ``cell[0]``, axis 1 ``cell[1]``; for the x / y joins of the lattice mode to
    be faithful use a rectangular cell, e.g. a Voronoi packing or
    ``honeycomb_packing(..., bonds=BRICK_BONDS)``).  For an open packing the bins split the
    bounding box of the interior grains.  A grain belongs to the bin of its centroid.

    Parameters
    ----------
    packing : Packing
    k : int
        ``2^k`` cells per side (``k >= 1``).
    signs : {"raw", "even"}
        Sum raw signed ``q`` (default) or 'even grain' signed ``q``.
    loop_centroid : {"contacts", "area"}
    offset : tuple of float
        Shift of the bin edges in units of a bin (keeps lattice grains off the edges).

    Returns
    -------
    numpy.ndarray, shape (2^k, 2^k, 2, 2, 2, 2)
        ``grid[i, j]`` is ``p`` of the cell ``i`` along axis 0 and ``j`` along axis 1.

    Raises
    ------
    PackingError
        If a cell holds no grain, or its summed ``q`` vanishes (complete cancellation, the
        sign dilemma; try ``signs="even"``).
    """
    if int(k) != k or k < 1:
        raise InputError(f"k: expected an integer >= 1, got {k}")
    n_side = 2 ** int(k)
    q = _signed_q(packing, signs, loop_centroid)
    use = packing.interior
    x = packing.centroids[use]
    if packing.cell is not None:
        frac = x @ np.linalg.inv(packing.cell)
    else:
        lo, hi = x.min(axis=0), x.max(axis=0)
        frac = (x - lo) / np.where(hi > lo, hi - lo, 1.0) * (1 - 1e-12)
    frac = np.mod(frac + np.asarray(offset, dtype=float) / n_side, 1.0)
    idx = np.minimum((frac * n_side).astype(np.int64), n_side - 1)
    flat = idx[:, 0] * n_side + idx[:, 1]
    sums = np.zeros((n_side * n_side, 2, 2))
    np.add.at(sums, flat, q[use])
    abs_sums = np.zeros(n_side * n_side)
    np.add.at(abs_sums, flat, np.linalg.norm(q[use], axis=(1, 2)))
    counts = np.bincount(flat, minlength=n_side * n_side)
    if np.any(counts == 0):
        i, j = divmod(int(np.flatnonzero(counts == 0)[0]), n_side)
        raise PackingError(
            f"cell ({i}, {j}) of the {n_side}x{n_side} grid holds no grain; use a smaller k "
            f"({int(np.sum(counts == 0))} empty cells)"
        )
    norms = np.linalg.norm(sums, axis=(1, 2))
    bad = norms <= ZERO_TOL * abs_sums
    if np.any(bad):
        i, j = divmod(int(np.flatnonzero(bad)[0]), n_side)
        raise PackingError(
            f"cell ({i}, {j}): the {signs} q of its {int(counts[i * n_side + j])} grains sum to "
            f"zero ({int(bad.sum())} such cells): the raw signs of neighbouring grains cancel "
            "(sign dilemma); use signs='even' or another k/offset"
        )
    return q_to_p(sums.reshape(n_side, n_side, 1, 2, 2))


# ---------------------------------------------------------------------------- the flow
#: Quantile levels reported by :func:`flow_report`.
REPORT_QUANTILES = np.array([0.1, 0.5, 0.9])


@dataclass(frozen=True)
class FlowReport:
    """Where an ensemble of real-geometry constraints flows under the RG.

    Attributes
    ----------
    label : str
    mode : str
        ``"pool"`` or ``"lattice"``.
    engine : str
        ``"run_pool"`` (the core engine) or ``"local"`` (fallback iteration).
    n_members : int
        Initial population (pool) or number of cells (lattice).
    chi : numpy.ndarray, shape (generations + 1, 3)
        10%, 50% and 90% quantiles of ``chi`` per generation (generation 0 = the packing).
    verdict : str
        ``"FPA"`` (final 90% quantile of chi below ``fpa_tol``), ``"pressureless"`` (final 10%
        quantile above ``1 - fpa_tol``), ``"narrow"`` (10-90% spread below ``narrow_tol``: a
        constant-constraint fixed point), otherwise ``"broad"``.
    hyperbolic_fraction : numpy.ndarray, shape (generations + 1,)
        Fraction with ``det q < 0`` per generation.
    """

    label: str
    mode: str
    engine: str
    n_members: int
    chi: np.ndarray
    verdict: str
    hyperbolic_fraction: np.ndarray = field(repr=False)

    def summary(self) -> str:
        """One line: initial and final chi quantiles and the verdict."""
        c0, c1 = self.chi[0], self.chi[-1]
        return (
            f"{self.label:<28s} {self.mode:<7s} N={self.n_members:<6d} "
            f"chi[10,50,90]% {c0[0]:.3f} {c0[1]:.3f} {c0[2]:.3f} -> "
            f"{c1[0]:.3f} {c1[1]:.3f} {c1[2]:.3f}  (gen {self.chi.shape[0] - 1}, "
            f"hyperbolic {self.hyperbolic_fraction[0]:.2f} -> {self.hyperbolic_fraction[-1]:.2f})"
            f"  => {self.verdict}"
        )


def classify_flow(chi_final: np.ndarray, fpa_tol: float = 0.05, narrow_tol: float = 0.02) -> str:
    """Where the flow ends, from the final ``[10%, 50%, 90%]`` quantiles of ``chi``: the named
    view :func:`rgflow.verdicts.location_class` (its rule: ``rgflow.verdicts.LOCATION_RULE``)."""
    return location_class(chi_final, fpa_tol, narrow_tol)


def _chi_stats(p: np.ndarray) -> tuple[np.ndarray, float]:
    flat = p.reshape(-1, 2, 2, 2, 2)
    chi = isotropic_fraction(flat)
    hyper = float(np.mean(propagation_type(flat) == -1))
    return np.quantile(chi, REPORT_QUANTILES), hyper


def local_pool_iteration(
    population: np.ndarray, generations: int, *, seed: int = 0, mode: str = "pool"
) -> list[np.ndarray]:
    """RG iteration with :func:`rgflow.combine` (alternating x / y normals), keeping every
    generation (the core keeps only statistics and the last population).

    Pool: each generation joins ``N`` random pairs (with replacement), drawn from the core's
    counter-based streams (:func:`rgflow.pool.pair_indices`), so the pairs are those of
    ``rgflow.run_pool`` with the same seed.  Lattice: neighbours ``2i, 2i+1`` along axis
    ``(generation - 1) % 2`` are joined and the grid halves.

    Returns
    -------
    list of numpy.ndarray
        The population after each generation, generation 0 first.
    """
    out = [np.asarray(population, dtype=float)]
    cur = out[0]
    for gen in range(1, generations + 1):
        axis = ALTERNATING.normal(2, gen, seed)
        if mode == "pool":
            pairs = pair_indices(cur.shape[0], seed, gen)
            cur = combine(cur[pairs[:, 0]], cur[pairs[:, 1]], axis)
        else:
            moved = np.moveaxis(cur, axis, 0)
            cur = np.moveaxis(combine(moved[0::2], moved[1::2], axis), 0, axis)
        out.append(cur)
    return out


def flow_report(
    population,
    generations: int,
    *,
    label: str = "",
    mode: Literal["pool", "lattice"] = "pool",
    seed: int = 0,
    engine: Literal["auto", "run_pool", "local"] = "auto",
) -> FlowReport:
    """Iterate a real-geometry ensemble and classify where it flows.

    Parameters
    ----------
    population : numpy.ndarray or list of numpy.ndarray
        ``(N, 2, 2, 2, 2)`` from :func:`grain_ensemble` (pool), or the grid of
        :func:`grain_grid` (lattice).  In lattice mode a list of grids from independent
        packings may be given: the lattice map is deterministic and each grid shrinks to a few
        cells, so the statistics of each generation pool the cells of all replicas (computed
        with :func:`local_pool_iteration`, which in lattice mode is the same map as the core's).
    generations : int
        RG generations (lattice: at most ``2 k``).
    label : str
        Name in the summary.
    mode : {"pool", "lattice"}
    seed : int
    engine : {"auto", "run_pool", "local"}
        ``"auto"`` uses ``rgflow.run_pool`` for a single population and
        :func:`local_pool_iteration` for a list of replicas; ``"local"`` always the latter
        (same pairs as the core in pool mode).

    Returns
    -------
    FlowReport
    """
    replicas = list(population) if isinstance(population, (list, tuple)) else [population]
    if len(replicas) > 1 and mode != "lattice":
        raise InputError("population: a list of replicas is only supported in lattice mode")
    if engine not in ("auto", "run_pool", "local"):
        raise InputError(f"engine: unknown {engine!r}; allowed: auto, run_pool, local")
    if engine == "run_pool" and len(replicas) > 1:
        raise InputError("engine: 'run_pool' iterates one population; use 'auto' or 'local'")
    use_core = len(replicas) == 1 and engine in ("auto", "run_pool")
    n_members = int(sum(np.prod(r.shape[:-4]) for r in replicas))
    chis, hypers = [], []
    if use_core:
        res = run_pool(
            2, "from_array", n_members, generations, seed=seed, mode=mode, population=replicas[0]
        )
        ds = res.stats
        for gen in range(generations + 1):
            sel = ds["chi"].sel(generation=gen)
            chis.append([float(sel.sel(quantile=qv)) for qv in REPORT_QUANTILES])
            hypers.append(float(ds["hyperbolic_fraction"].sel(generation=gen)))
        name = "run_pool"
    else:
        runs = [local_pool_iteration(r, generations, seed=seed, mode=mode) for r in replicas]
        for gen in range(generations + 1):
            pooled = np.concatenate([run[gen].reshape(-1, 2, 2, 2, 2) for run in runs])
            c, h = _chi_stats(pooled)
            chis.append(c)
            hypers.append(h)
        name = "local"
    chi = np.array(chis)
    return FlowReport(
        label=label,
        mode=mode,
        engine=name,
        n_members=n_members,
        chi=chi,
        verdict=classify_flow(chi[-1]),
        hyperbolic_fraction=np.array(hypers),
    )


# ---------------------------------------------------------------------------- replicas
#: Fraction of replicas that must share the ensemble verdict for it to be firm.
AGREEMENT = 2.0 / 3.0
#: Standard errors by which a firm verdict must clear (or miss) its thresholds.
N_SE = 2.0


def median_and_error(values: np.ndarray, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Median over replicas and its standard error ``1.2533 s / sqrt(R)`` (normal-theory)."""
    v = np.asarray(values, dtype=float)
    r = v.shape[axis]
    med = np.median(v, axis=axis)
    se = 1.2533 * np.std(v, axis=axis, ddof=1) / np.sqrt(r) if r > 1 else np.full_like(med, np.nan)
    return med, se


def replica_verdict(
    final: np.ndarray,
    *,
    fpa_tol: float = 0.05,
    narrow_tol: float = 0.02,
    agreement: float = AGREEMENT,
    n_se: float = N_SE,
) -> tuple[str, tuple[str, ...], float, bool]:
    """The replica-based verdict rule (see :class:`ReplicaFlowReport`).

    Parameters
    ----------
    final : numpy.ndarray, shape (R, 3)
        Final ``[10%, 50%, 90%]`` chi quantiles of each replica.

    Returns
    -------
    verdict : str
        :func:`classify_flow` of the median quantiles.
    per_replica : tuple of str
        :func:`classify_flow` of each replica.
    agreement : float
        Fraction of replicas whose own verdict is ``verdict``.
    firm : bool
        At least ``agreement`` of the replicas agree, and every threshold that decides the
        verdict is cleared by more than ``n_se`` standard errors of the median.
    """
    final = np.asarray(final, dtype=float)
    if final.ndim != 2 or final.shape[1] != 3 or final.shape[0] < 2:
        raise InputError(f"final: expected shape (R >= 2, 3), got {final.shape}")
    med, se = median_and_error(final)
    spread = final[:, 2] - final[:, 0]
    _, se_spread = median_and_error(spread)
    q10, _q50, q90 = med
    verdict = classify_flow(med, fpa_tol, narrow_tol)
    per = tuple(classify_flow(f, fpa_tol, narrow_tol) for f in final)
    agree = float(np.mean([v == verdict for v in per]))
    width = float(np.median(spread))
    # signed margins, positive when the verdict's conditions hold (in units of their SE)
    with np.errstate(divide="ignore", invalid="ignore"):
        m_fpa = np.float64(fpa_tol - q90) / se[2]
        m_pl = np.float64(q10 - (1.0 - fpa_tol)) / se[0]
        m_nar = np.float64(narrow_tol - width) / se_spread
        margins = {
            "FPA": [m_fpa],
            "pressureless": [-m_fpa, m_pl],
            "narrow": [-m_fpa, -m_pl, m_nar],
            "broad": [-m_fpa, -m_pl, -m_nar],
        }[verdict]
    clear = all(m > n_se for m in margins)  # an exact tie (0/0 = nan) is not clear
    return verdict, per, agree, bool(agree >= agreement and clear)


@dataclass(frozen=True)
class ReplicaFlowReport:
    """Where independent replicas (packings) of a real-geometry ensemble flow under the RG.

    The verdict rule, explicitly:

    1. each replica ``r`` is iterated on its own (pool: its own grain ensemble and seed;
       lattice: its own grid) and its final chi quantiles ``(q10, q50, q90)_r`` are
       classified by :func:`classify_flow` (FPA: ``q90 < 0.05``; pressureless:
       ``q10 > 0.95``; narrow: ``q90 - q10 < 0.02``; otherwise broad);
    2. the ensemble verdict is :func:`classify_flow` of the *median* quantiles over replicas;
    3. it is **firm** when at least 2/3 of the replicas have that verdict themselves and each
       threshold deciding it is cleared by more than 2 standard errors of the median
       (``1.2533 s / sqrt(R)``); otherwise it is **tentative**;
    4. the **drift** is the median over replicas of ``q50(final) - q50(0)`` with its standard
       error: significant (chi rising towards pressureless, or falling towards FPA) when it
       exceeds 2 standard errors, otherwise "no drift".

    Attributes
    ----------
    label, mode, engine : str
    n_members : numpy.ndarray of int, shape (R,)
        Members (grains or cells) of each replica at generation 0.
    chi : numpy.ndarray, shape (R, generations + 1, 3)
        Per-replica 10/50/90 % quantiles of chi per generation.
    chi_median, chi_error : numpy.ndarray, shape (generations + 1, 3)
        Median over replicas and its standard error.
    hyperbolic_fraction : numpy.ndarray, shape (R, generations + 1)
    verdict : str
    per_replica : tuple of str
    agreement : float
    firm : bool
    drift, drift_error : float
        Median change of the chi median from generation 0 to the end, and its error.
    """

    label: str
    mode: str
    engine: str
    n_members: np.ndarray
    chi: np.ndarray = field(repr=False)
    chi_median: np.ndarray = field(repr=False)
    chi_error: np.ndarray = field(repr=False)
    hyperbolic_fraction: np.ndarray = field(repr=False)
    verdict: str
    per_replica: tuple[str, ...]
    agreement: float
    firm: bool
    drift: float
    drift_error: float

    @property
    def n_replicas(self) -> int:
        """Number of replicas ``R``."""
        return int(self.chi.shape[0])

    @property
    def trend(self) -> str:
        """``"chi rising"``, ``"chi falling"`` or ``"no drift"`` (2 standard errors)."""
        if abs(self.drift) <= max(N_SE * self.drift_error, 1e-9):
            return "no drift"
        return "chi rising" if self.drift > 0 else "chi falling"

    def summary(self) -> str:
        """Initial and final median quantiles with errors, the verdict and its support."""

        def fmt(gen: int) -> str:
            m, e = self.chi_median[gen], self.chi_error[gen]
            return " ".join(f"{a:.3f}({b:.3f})" for a, b in zip(m, e, strict=True))

        hyp = np.median(self.hyperbolic_fraction, axis=0)
        h0, h1 = hyp[0], hyp[-1]
        return (
            f"{self.label:<24s} {self.mode:<7s} R={self.n_replicas} "
            f"N~{int(np.median(self.n_members)):<5d} chi[10,50,90]% {fmt(0)} -> {fmt(-1)} "
            f"(gen {self.chi.shape[1] - 1}; hyperbolic {h0:.2f} -> {h1:.2f}; "
            f"drift {self.drift:+.3f}({self.drift_error:.3f}) {self.trend}) => {self.verdict} "
            f"[{'firm' if self.firm else 'tentative'}, {self.agreement:.0%} agree]"
        )


def replica_flow_report(
    replicas,
    generations: int,
    *,
    label: str = "",
    mode: Literal["pool", "lattice"] = "pool",
    seed: int = 0,
    engine: Literal["auto", "run_pool", "local"] = "auto",
) -> ReplicaFlowReport:
    """Iterate each replica on its own and report the replica-based verdict.

    Parameters
    ----------
    replicas : list of numpy.ndarray
        At least two populations from independent packings: :func:`grain_ensemble` arrays
        (pool) or :func:`grain_grid` grids (lattice).
    generations : int
    label : str
    mode : {"pool", "lattice"}
    seed : int
        Replica ``r`` uses ``seed + r``.
    engine : {"auto", "run_pool", "local"}
        As in :func:`flow_report`.

    Returns
    -------
    ReplicaFlowReport
    """
    replicas = list(replicas)
    if len(replicas) < 2:
        raise InputError(f"replicas: need at least 2 independent replicas, got {len(replicas)}")
    reps = [
        flow_report(p, generations, label=label, mode=mode, seed=seed + r, engine=engine)
        for r, p in enumerate(replicas)
    ]
    chi = np.stack([rep.chi for rep in reps])
    med, err = median_and_error(chi)
    verdict, per, agree, firm = replica_verdict(chi[:, -1])
    drift, drift_err = median_and_error(chi[:, -1, 1] - chi[:, 0, 1])
    return ReplicaFlowReport(
        label=label,
        mode=mode,
        engine=reps[0].engine,
        n_members=np.array([rep.n_members for rep in reps]),
        chi=chi,
        chi_median=med,
        chi_error=err,
        hyperbolic_fraction=np.stack([rep.hyperbolic_fraction for rep in reps]),
        verdict=verdict,
        per_replica=per,
        agreement=agree,
        firm=firm,
        drift=float(drift),
        drift_error=float(drift_err),
    )
