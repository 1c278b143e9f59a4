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
  half of the subsample): the law's width with no reference point and no chart (the chart
  spread ``|X - X_med|`` is not traced: measured from each pool's own median, its low
  quantiles move by more than their order-statistic error).
"""

from __future__ import annotations

from typing import Final

import numpy as np

from rgflow import representation as rep

#: Members traced per generation at most (stride subsample).
TRACE_MEMBERS: Final = 8192
#: The traced observables, in the order of :func:`member_trace`'s rows.
TRACE_OBSERVABLES: Final = ("chi", "one_minus_chi", "pair_distance")


def trace_stride(n: int, members: int = TRACE_MEMBERS) -> int:
    """Stride of the traced subsample of at most ``members`` of ``n``."""
    return max(1, -(-n // members))


def member_trace(rows: np.ndarray, dim: int, members: int = TRACE_MEMBERS) -> np.ndarray:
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
    return np.stack([chi, one_minus_chi, pair])


def pair_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``||P_a - P_b||_F`` of orthonormal rows ``a[i]``, ``b[i]`` ``(k, c, m)``, without
    cancellation: ``2 ||(I - P_b) Q_a^T||_F^2`` (the part of ``a``'s rows off ``b``'s row
    space), exact for nearby constraints where ``2c - 2 ||Q_a Q_b^T||^2`` is rounding."""
    overlap = np.einsum("nci,ndi->ncd", a, b)
    off = a - np.einsum("ncd,ndi->nci", overlap, b)
    return np.sqrt(2.0 * np.sum(off * off, axis=(1, 2)))
