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
* :func:`flow_report`: iterate an ensemble with the pool engine (``rgflow.run_pool`` when it
  is available, otherwise a small local iteration with ``rgflow.combine``) and classify where
  it flows: towards FPA (``chi -> 0``), towards pressureless (``chi -> 1``), a narrow fixed
  distribution, or a broad one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

import rgflow
from rgflow.grains.constraints import LoopCentroid, grain_constraints
from rgflow.grains.ground_state import exact_signs
from rgflow.grains.packing import Packing, PackingError

Signs = Literal["raw", "even"]

#: Relative size below which a grain's or a cell's ``|q|`` counts as zero (no constraint).
ZERO_TOL = 1e-9


def _signed_q(packing: Packing, signs: Signs, loop_centroid: LoopCentroid) -> np.ndarray:
    """Grain ``q`` with the requested signs; refuses grains whose ``q`` vanishes.

    "Vanishes" is relative to the grain's own geometric scale ``sum_corners |r| |R|``.
    """
    if signs not in ("raw", "even"):
        raise ValueError(f"signs: expected 'raw' or 'even', got {signs!r}")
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
    return rgflow.q_to_p(q[:, None])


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
        raise ValueError(f"k: expected an integer >= 1, got {k}")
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
    return rgflow.q_to_p(sums.reshape(n_side, n_side, 1, 2, 2))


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
    """Verdict from the final ``[10%, 50%, 90%]`` quantiles of ``chi`` (see :class:`FlowReport`)."""
    q10, _q50, q90 = (float(v) for v in chi_final)
    if q90 < fpa_tol:
        return "FPA"
    if q10 > 1.0 - fpa_tol:
        return "pressureless"
    if q90 - q10 < narrow_tol:
        return "narrow"
    return "broad"


def _chi_stats(p: np.ndarray) -> tuple[np.ndarray, float]:
    flat = p.reshape(-1, 2, 2, 2, 2)
    chi = rgflow.isotropic_fraction(flat)
    hyper = float(np.mean(rgflow.propagation_type(flat) == -1))
    return np.quantile(chi, REPORT_QUANTILES), hyper


def local_pool_iteration(
    population: np.ndarray, generations: int, *, seed: int = 0, mode: str = "pool"
) -> list[np.ndarray]:
    """Fallback RG iteration with :func:`rgflow.combine` (alternating x / y normals).

    Pool: each generation joins ``N`` random pairs (with replacement).  Lattice: neighbours
    ``2i, 2i+1`` along axis ``(generation - 1) % 2`` are joined and the grid halves.

    Returns
    -------
    list of numpy.ndarray
        The population after each generation, generation 0 first.
    """
    rng = np.random.default_rng(seed)
    out = [np.asarray(population, dtype=float)]
    cur = out[0]
    for gen in range(1, generations + 1):
        axis = (gen - 1) % 2
        if mode == "pool":
            n = cur.shape[0]
            i, j = rng.integers(0, n, size=(2, n))
            cur = rgflow.combine(cur[i], cur[j], axis)
        else:
            moved = np.moveaxis(cur, axis, 0)
            cur = np.moveaxis(rgflow.combine(moved[0::2], moved[1::2], axis), 0, axis)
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
        ``"auto"`` uses ``rgflow.run_pool`` if the core provides it (single population), else
        :func:`local_pool_iteration`.

    Returns
    -------
    FlowReport
    """
    replicas = list(population) if isinstance(population, (list, tuple)) else [population]
    if len(replicas) > 1 and mode != "lattice":
        raise ValueError("population: a list of replicas is only supported in lattice mode")
    run_pool = getattr(rgflow, "run_pool", None)
    use_core = len(replicas) == 1 and (
        engine == "run_pool" or (engine == "auto" and run_pool is not None)
    )
    n_members = int(sum(np.prod(r.shape[:-4]) for r in replicas))
    chis, hypers = [], []
    if use_core:
        if run_pool is None:
            raise RuntimeError("engine='run_pool' but rgflow.run_pool is not available")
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
