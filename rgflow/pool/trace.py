"""Per-member observables of a population, for the replica-agreement check (pure numerics).

The pool's statistics (:mod:`rgflow.pool.statistics`) keep quantiles only; the agreement check
of :mod:`rgflow.trust` ranks the members of independent replica pools together, so it needs
the members' own values.  :func:`member_trace` gives them for a stride subsample chosen by
position (never by value):

* ``chi``: the isotropic fraction ``|P_q (I / sqrt d)|^2`` (the distances to the FPA and
  pressureless sets are monotone in it, so they have the same ranks);
* ``one_minus_chi``: ``1 - chi``, without cancellation (the distance to the pressureless set
  is its square root times sqrt 2; near that set chi's logarithm sees nothing);
* ``pair_distance``: ``||P_a - P_b||_F`` of disjoint member pairs (first half against second
  half of the subsample): the law's width with no reference point and no chart;
* ``chart_spread``: ``|X - X_med|`` in the chart ``Q_tt = I`` of the generation's normal, the
  member's distance from the population's coordinate-wise median (the pool's own width
  statistic).
"""

from __future__ import annotations

from typing import Final

import numpy as np

from rgflow import blockmap as bm
from rgflow import representation as rep
from rgflow.pool.statistics import complement_basis

#: Members traced per generation at most (stride subsample).
TRACE_MEMBERS: Final = 8192
#: The traced observables, in the order of :func:`member_trace`'s rows.
TRACE_OBSERVABLES: Final = ("chi", "one_minus_chi", "pair_distance", "chart_spread")


def trace_stride(n: int, members: int = TRACE_MEMBERS) -> int:
    """Stride of the traced subsample of at most ``members`` of ``n``."""
    return max(1, -(-n // members))


def member_trace(rows: np.ndarray, dim: int, normal, members: int = TRACE_MEMBERS
                 ) -> np.ndarray:
    """Values ``(len(TRACE_OBSERVABLES), k)`` of the traced observables of canonical rows
    ``(N, c, m)``, over the stride subsample of at most ``members`` members (NaN rows of
    dropped members removed first)."""
    rows = np.asarray(rows, dtype=float)
    rows = rows[np.isfinite(rows[:, 0, 0])]
    sub = rows[:: trace_stride(rows.shape[0], members)]
    iso = rep.isotropic_unit(dim)
    along = np.einsum("kcm,m->kc", sub, iso)
    chi = np.sum(along**2, axis=1)
    # rows orthonormal: 1 - chi = |u - Q^T Q u|^2, the part of I/sqrt d off the row space
    off = iso[None, :] - np.einsum("kc,kcm->km", along, sub)
    one_minus_chi = np.sum(off**2, axis=1)
    half = sub.shape[0] // 2
    a, b = sub[:half], sub[half : 2 * half]
    pair = pair_distance(a, b)
    pair = np.concatenate([pair, np.full(sub.shape[0] - half, np.nan)])
    tangential = bm.tangential_basis(normal, dim)
    complement = complement_basis(tangential)
    q_t = np.einsum("kcm,mt->kct", sub, tangential)
    q_n = np.einsum("kcm,mj->kcj", sub, complement)
    with np.errstate(divide="ignore", invalid="ignore"):
        if dim == 2:
            coords = (q_n[:, 0, :] / q_t[:, 0, :]).reshape(sub.shape[0], -1)
        else:
            det = np.linalg.det(q_t)
            safe = np.where(np.abs(det)[:, None, None] > 0, q_t, np.eye(3))
            coords = np.linalg.solve(safe, q_n).reshape(sub.shape[0], -1)
            coords[np.abs(det) == 0] = np.inf
    finite = np.all(np.isfinite(coords), axis=1)
    centre = np.median(coords[finite], axis=0) if finite.any() else 0.0
    spread = np.where(finite, np.linalg.norm(np.where(finite[:, None], coords - centre, 0.0),
                                             axis=1), np.inf)
    return np.stack([chi, one_minus_chi, pair, spread])


def pair_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``||P_a - P_b||_F`` of orthonormal rows ``a[i]``, ``b[i]`` ``(k, c, m)``, without
    cancellation: ``2 ||(I - P_b) Q_a^T||_F^2`` (the part of ``a``'s rows off ``b``'s row
    space), exact for nearby constraints where ``2c - 2 ||Q_a Q_b^T||^2`` is rounding."""
    overlap = np.einsum("nci,ndi->ncd", a, b)
    off = a - np.einsum("ncd,ndi->nci", overlap, b)
    return np.sqrt(2.0 * np.sum(off * off, axis=(1, 2)))
