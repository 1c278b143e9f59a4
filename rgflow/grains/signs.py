"""The sign dilemma: anticorrelation of neighbouring grains, 'even grain' signs, frustration.

The constraint ``q^g : s = 0`` of a grain is blind to the sign of ``q^g``, but spatial averages
of raw ``q`` are not.  With the orientation convention of :mod:`rgflow.grains.constraints`:

* neighbouring grains are strongly anticorrelated (``q^A = -q^B`` on the periodic lattice) and
  the average of raw ``q`` over a region decays faster than for independent grains, because
  the sum over a region reduces to a boundary term (:func:`spatial_average_decay`);
* a sign field ``sigma_g = +-1`` that makes ``sigma_g q^g`` coherent ('even' and 'odd'
  grains) is a 2-colouring of the contact graph.  Going round a loop the colour alternates,
  so it exists iff every loop (and, on a torus, every winding cycle) is even.  Odd loops
  frustrate it.

"Best" sign choice, as used here: the colouring that minimises the number of *frustrated
contacts* (contacts whose two grains get the same sign; the antiferromagnetic Ising ground
state of the contact graph, the complement of a maximum cut).  It is computed by
:func:`rgflow.grains.ground_state.exact_signs`: a minimum-weight T-join of the odd loops on the
dual graph, exact on open (planar) packings and bipartite networks, and on a torus exact when
certified, otherwise bracketed between the rigorous four-sector lower bound and the sign choice
found.  :func:`even_grain_signs` is the old fast heuristic (BFS spanning-tree gauge followed
by greedy single-grain flips), kept as a fallback; it is exact only on bipartite networks.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from rgflow.errors import InputError
from rgflow.grains.ground_state import SignGroundState, exact_signs
from rgflow.grains.packing import Packing, minimum_image


def _adjacency(packing: Packing) -> list[np.ndarray]:
    nbrs: list[list[int]] = [[] for _ in range(packing.n_grains)]
    for a, b in packing.contact_grains:
        nbrs[a].append(int(b))
        nbrs[b].append(int(a))
    return [np.array(n, dtype=np.int64) for n in nbrs]


def even_grain_signs(packing: Packing, *, max_sweeps: int = 1000) -> np.ndarray:
    """Heuristic 'even grain' sign choice ``sigma_g = +-1`` (fast fallback, not the optimum).

    Exact on bipartite networks; otherwise a local minimum (BFS gauge, then greedy flips),
    typically some 50 % above the optimum on Voronoi packings.  The best sign choice is
    :func:`rgflow.grains.ground_state.exact_signs`.

    Parameters
    ----------
    packing : Packing
    max_sweeps : int
        Bound on greedy improvement sweeps (only used on non-bipartite networks).

    Returns
    -------
    numpy.ndarray of int8, shape (G,)
        ``+1`` for 'even' grains, ``-1`` for 'odd' ones (grain 0 of every connected component
        of the contact graph is even).
    """
    nbrs = _adjacency(packing)
    sigma = np.zeros(packing.n_grains, dtype=np.int8)
    for root in range(packing.n_grains):
        if sigma[root]:
            continue
        sigma[root] = 1
        queue = deque([root])
        while queue:
            g = queue.popleft()
            for h in nbrs[g]:
                if sigma[h] == 0:
                    sigma[h] = -sigma[g]
                    queue.append(int(h))
    # greedy descent: flip a grain if most of its contacts are frustrated
    for _ in range(max_sweeps):
        changed = False
        for g in range(packing.n_grains):
            same = int(np.sum(sigma[nbrs[g]] == sigma[g]))
            if 2 * same > nbrs[g].size:
                sigma[g] = -sigma[g]
                changed = True
        if not changed:
            break
    return sigma


@dataclass(frozen=True)
class Frustration:
    """Frustration of the 'even grain' sign choice.

    Attributes
    ----------
    n_loops, n_odd_loops : int
        Number of loops, and of loops with an odd number of sides.
    odd_loop_fraction : float
        ``n_odd_loops / n_loops``.
    n_contacts, n_frustrated : int
        Contacts, and contacts whose two grains get the same sign under the returned signs.
    frustrated_fraction : float
        ``n_frustrated / n_contacts``.
    frustrated_fraction_lower_bound : float
        Minimum-weight T-join of the odd loops on the dual graph over ``n_contacts``: no sign
        choice does better (on a torus, the exact minimum over the four homology sectors).
    odd_loop_bound_fraction : float
        ``ceil(n_odd / 2) / n_contacts``, the weaker counting bound.
    exact : bool
        ``n_frustrated`` is the minimum (certified, see ``method``).
    method : str
        How the signs were obtained: ``"bipartite"``, ``"T-join"``, ``"T-join+repair"``,
        ``"enumeration"`` (see :class:`~rgflow.grains.ground_state.SignGroundState`),
        ``"heuristic"`` or ``"given"``.
    raw_average : float
        ``|sum_g q^g| / sum_g |q^g|`` (Frobenius norms): what is left of the raw constraints
        on averaging (exactly 0 on a periodic packing).
    signed_average : float
        ``|sum_g sigma_g q^g| / sum_g |q^g|``: the coherent part after the sign choice
        (1 on the periodic lattice).
    nn_correlation_raw, nn_correlation_signed : float
        ``sum_contacts q^a : q^b / sum_contacts (|q^a|^2 + |q^b|^2) / 2`` for raw and signed
        ``q`` (-1 / +1 on the lattice).
    signs : numpy.ndarray of int8
        The sign choice used.
    """

    n_loops: int
    n_odd_loops: int
    odd_loop_fraction: float
    n_contacts: int
    n_frustrated: int
    frustrated_fraction: float
    frustrated_fraction_lower_bound: float
    odd_loop_bound_fraction: float
    exact: bool
    method: str
    raw_average: float
    signed_average: float
    nn_correlation_raw: float
    nn_correlation_signed: float
    signs: np.ndarray


def neighbour_correlation(packing: Packing, q: np.ndarray) -> float:
    """Normalised correlation of ``q`` across contacts, in ``[-1, 1]``.

    ``sum_c q^a : q^b / sum_c (|q^a|^2 + |q^b|^2) / 2`` over contacts ``c = (a, b)`` whose two
    grains have a finite ``q`` (boundary grains of an open packing are left out).
    """
    ok = np.all(np.isfinite(q.reshape(q.shape[0], -1)), axis=1)
    edges = packing.contact_grains[ok[packing.contact_grains].all(axis=1)]
    a, b = edges[:, 0], edges[:, 1]
    num = np.sum(q[a] * q[b])
    den = 0.5 * np.sum(q[a] ** 2 + q[b] ** 2)
    return float(num / den)


def frustration(
    packing: Packing,
    q: np.ndarray,
    signs: np.ndarray | None = None,
    *,
    method: str = "exact",
    ground_state: SignGroundState | None = None,
) -> Frustration:
    """Measure the frustration of the 'even grain' sign choice on a packing.

    Parameters
    ----------
    packing : Packing
    q : numpy.ndarray, shape (G, 2, 2)
        Raw grain constraints (finite for the grains used; boundary grains of an open packing
        are excluded from the averages and correlations).
    signs : numpy.ndarray, optional
        A sign choice to measure instead (``method`` is then ``"given"``).
    method : {"exact", "heuristic"}
        Best sign choice by :func:`~rgflow.grains.ground_state.exact_signs` (default), or the
        fast heuristic :func:`even_grain_signs`.  The T-join lower bound is computed either
        way.
    ground_state : SignGroundState, optional
        A precomputed :func:`~rgflow.grains.ground_state.exact_signs` result to reuse.

    Returns
    -------
    Frustration
    """
    if method not in ("exact", "heuristic"):
        raise InputError(f"method: expected 'exact' or 'heuristic', got {method!r}")
    gs = exact_signs(packing) if ground_state is None else ground_state
    if signs is not None:
        sigma, how = np.asarray(signs, dtype=np.int8), "given"
    elif method == "heuristic":
        sigma, how = even_grain_signs(packing), "heuristic"
    else:
        sigma, how = gs.signs, gs.method
    sizes = packing.loop_sizes
    n_odd = int(np.sum(sizes % 2 == 1))
    a, b = packing.contact_grains[:, 0], packing.contact_grains[:, 1]
    n_frus = int(np.sum(sigma[a] == sigma[b]))
    ok = np.all(np.isfinite(q.reshape(q.shape[0], -1)), axis=1)
    qs = q * sigma[:, None, None]
    norm = float(np.sum(np.linalg.norm(q[ok], axis=(-2, -1))))
    return Frustration(
        n_loops=packing.n_loops,
        n_odd_loops=n_odd,
        odd_loop_fraction=n_odd / max(packing.n_loops, 1),
        n_contacts=packing.n_contacts,
        n_frustrated=n_frus,
        frustrated_fraction=n_frus / packing.n_contacts,
        frustrated_fraction_lower_bound=gs.lower_bound / packing.n_contacts,
        odd_loop_bound_fraction=int(np.ceil(n_odd / 2)) / packing.n_contacts,
        exact=n_frus == gs.lower_bound or (how == gs.method and gs.exact),
        method=how,
        raw_average=float(np.linalg.norm(q[ok].sum(axis=0)) / norm),
        signed_average=float(np.linalg.norm(qs[ok].sum(axis=0)) / norm),
        nn_correlation_raw=neighbour_correlation(packing, q),
        nn_correlation_signed=neighbour_correlation(packing, qs),
        signs=sigma,
    )


# ------------------------------------------------------------------------- spatial averages
@dataclass(frozen=True)
class PowerLawFit:
    """Least-squares fit ``y = A x^exponent`` in log-log coordinates.

    Attributes
    ----------
    exponent, exponent_error : float
        Slope and its standard error.
    amplitude : float
    x, y, y_error : numpy.ndarray
        The fitted data (``y_error`` the standard errors used as weights).
    reduced_chi2 : float
        Weighted residual sum of squares per degree of freedom; the exponent error is
        inflated by ``sqrt(max(1, reduced_chi2))``.
    """

    exponent: float
    exponent_error: float
    amplitude: float
    x: np.ndarray
    y: np.ndarray
    y_error: np.ndarray
    reduced_chi2: float


def fit_power_law(x, y, y_error) -> PowerLawFit:
    """Weighted least-squares power law through positive data.

    Parameters
    ----------
    x, y : array_like, shape (n,)
        Positive abscissae and values (``n >= 3``).
    y_error : array_like, shape (n,)
        Standard errors of ``y`` (converted to errors of ``log y``).

    Returns
    -------
    PowerLawFit
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ye = np.asarray(y_error, dtype=float)
    if x.size < 3 or np.any(x <= 0) or np.any(y <= 0) or np.any(ye <= 0):
        raise InputError("fit_power_law: need >= 3 points with x, y, y_error > 0")
    lx, ly, w = np.log(x), np.log(y), (y / ye) ** 2
    design = np.stack([np.ones_like(lx), lx], axis=1)
    cov = np.linalg.inv(design.T @ (w[:, None] * design))
    coef = cov @ design.T @ (w * ly)
    resid = ly - design @ coef
    dof = max(x.size - 2, 1)
    chi2 = float(np.sum(w * resid**2) / dof)
    err = float(np.sqrt(cov[1, 1] * max(1.0, chi2)))
    return PowerLawFit(
        exponent=float(coef[1]),
        exponent_error=err,
        amplitude=float(np.exp(coef[0])),
        x=x,
        y=y,
        y_error=ye,
        reduced_chi2=chi2,
    )


def window_averages(
    packing: Packing,
    values: np.ndarray,
    size: float,
    n_windows: int,
    *,
    seed: int | np.random.Generator | None = None,
) -> np.ndarray:
    """Means of per-grain ``values`` over random square windows of side ``size``.

    A grain is in a window when its centroid is.  Window centres are uniform in the periodic
    cell (``size`` must be below the cell's width); empty windows are skipped.

    Parameters
    ----------
    packing : Packing
        A periodic packing.
    values : numpy.ndarray, shape (G, ...)
    size : float
    n_windows : int
    seed : int or numpy.random.Generator, optional

    Returns
    -------
    numpy.ndarray, shape (n, ...)
        One mean per non-empty window.
    """
    if packing.cell is None:
        raise InputError("window_averages: needs a periodic packing (cell set)")
    cell = packing.cell
    width = abs(np.linalg.det(cell)) / np.max(np.linalg.norm(cell, axis=1))
    if not 0 < size < width:
        raise InputError(f"size: must be in (0, {width:.4g}) (the cell width), got {size}")
    rng = np.random.default_rng(seed)
    centres = rng.uniform(size=(n_windows, 2)) @ cell
    d = minimum_image(packing.centroids[None, :, :] - centres[:, None, :], cell)
    inside = np.all(np.abs(d) < 0.5 * size, axis=-1)
    counts = inside.sum(axis=1)
    flat = values.reshape(values.shape[0], -1)
    sums = inside.astype(float) @ flat
    keep = counts > 0
    return (sums[keep] / counts[keep, None]).reshape((int(keep.sum()),) + values.shape[1:])


def spatial_average_decay(
    packings: list[Packing],
    qs: list[np.ndarray],
    sizes,
    *,
    n_windows: int = 200,
    seed: int | np.random.Generator | None = None,
) -> PowerLawFit:
    """Decay of the window average of raw ``q`` with the window size, with a fitted exponent.

    For each size ``L`` the statistic is ``rms_windows |<q>_L| / rms_grains |q|`` (Frobenius
    norms), computed on each independent packing; its mean over packings is fitted by a power
    law ``L^exponent`` with standard errors from the spread between packings (so at least two
    packings are needed).  Independent grains would give ``exponent = -1`` (``N^{-1/2}``); the
    loop-force construction cancels the bulk sum, leaving a boundary term, and the decay is
    faster.

    Parameters
    ----------
    packings : list of Packing
        Independent periodic packings of the same kind (``>= 2``).
    qs : list of numpy.ndarray, shape (G_i, 2, 2)
        Their raw grain constraints (or any per-grain field to test).
    sizes : array_like
        Window sides (below every cell width).
    n_windows : int
        Windows per size and packing.
    seed : int or numpy.random.Generator, optional

    Returns
    -------
    PowerLawFit
    """
    if len(packings) < 2 or len(packings) != len(qs):
        raise InputError("spatial_average_decay: need >= 2 packings and one q per packing")
    rng = np.random.default_rng(seed)
    sizes = np.asarray(sizes, dtype=float)
    stats = np.empty((len(packings), sizes.size))
    for i, (pk, q) in enumerate(zip(packings, qs, strict=True)):
        scale = np.sqrt(np.mean(np.sum(q**2, axis=(-2, -1))))
        for j, size in enumerate(sizes):
            means = window_averages(pk, q, size, n_windows, seed=rng)
            stats[i, j] = np.sqrt(np.mean(np.sum(means**2, axis=(-2, -1)))) / scale
    mean = stats.mean(axis=0)
    err = stats.std(axis=0, ddof=1) / np.sqrt(len(packings))
    return fit_power_law(sizes, mean, err)
