"""Genealogy of a pool: how many independent original draws stand behind its members.

Pure numerics.  After ``g`` pool generations a member is (in the chart where the join is an
arithmetic mean) the average of ``2^g`` leaves of its family tree, each a member of generation
0.  Without shared ancestry these leaves are distinct, independent draws, and the pool is an
exact sample of the map's law; the pool has only ``N`` originals, so once ``2^g`` approaches
``N`` the members' trees overlap and the members become weighted averages of the same draws.

A member's ancestry is its weight vector ``w`` over the ``N`` originals (non-negative, summing
to one; leaf weight ``2^-g`` times the number of times an original appears in its tree).  The
quantities here:

* *self overlap* ``T = |w|^2`` (its inverse is the effective number of distinct ancestors,
  ``2^g`` while the tree has no repeats),
* *pair overlap* ``S = w_a . w_b`` of two distinct members,
* *effective sample size* ``N_eff = N T / (T + (N - 1) S)``: the number of independent members
  that would give the pool mean of a linear observable the same variance (the design effect of
  the correlated sample),
* *unshared fraction* ``|w_a - w_b|_1 / 2`` of a member pair: the share of their ancestry they
  do not have in common.  For a law that is a fixed point of averaging with Cauchy tails (the
  d = 2 axis law of ``fpa_random_axes``) the difference of two members is Cauchy with scale
  proportional to ``|w_a - w_b|_1``: the pool's chart spread falls with this fraction.

:func:`ancestry_moments` gives the expectations of ``T`` and ``S`` exactly (a linear recursion,
parents drawn uniformly with replacement); :func:`ancestor_weights` traces the actual parents
of a few members back to generation 0 (``rgflow.pool.step.pair_indices``, counter-based, so
the genealogy of any run is recomputed from its seed; pairs redrawn after a rank change, an
event of measure zero, are not followed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse

from rgflow.errors import InputError
from rgflow.pool.step import pair_indices

__all__ = [
    "AncestryStatistics",
    "ancestor_weights",
    "ancestry_moments",
    "ancestry_statistics",
    "forward_weights",
    "tracked_ancestry",
]


def _check_n(n: int) -> None:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise InputError(f"n: population size must be an integer >= 2, got {n!r}")


def ancestry_moments(n: int, generations: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Expected self overlap ``T_g``, pair overlap ``S_g`` and effective sample size.

    Exact expectations for a pool of ``n`` whose parents are drawn uniformly with replacement:
    a member ``(w_p + w_q) / 2`` has ``E|w|^2 = (T + P) / 2`` and two distinct members have
    ``E[w_a . w_b] = P``, with ``P = T / n + (1 - 1/n) S`` the overlap of two parents drawn
    independently (the same one with probability ``1/n``).  ``T_0 = 1``, ``S_0 = 0``.

    Returns
    -------
    self_overlap, pair_overlap, effective_size : arrays of shape ``(generations + 1,)``
    """
    _check_n(n)
    if generations < 0:
        raise InputError(f"generations: must be >= 0, got {generations}")
    t = np.empty(generations + 1)
    s = np.empty(generations + 1)
    t[0], s[0] = 1.0, 0.0
    for g in range(1, generations + 1):
        parents = t[g - 1] / n + (1.0 - 1.0 / n) * s[g - 1]
        t[g] = 0.5 * (t[g - 1] + parents)
        s[g] = parents
    return t, s, n * t / (t + (n - 1) * s)


def ancestor_weights(n: int, seed: int, generation: int, members: np.ndarray) -> np.ndarray:
    """Weights ``(len(members), n)`` of the given members of ``generation`` over generation 0.

    Traced backwards through the parents of :func:`rgflow.pool.step.pair_indices`; each row
    sums to one.  Cost ``len(members) * n`` per generation traced.
    """
    _check_n(n)
    members = np.asarray(members, dtype=np.int64)
    if members.ndim != 1 or members.size == 0 or members.min() < 0 or members.max() >= n:
        raise InputError(f"members: a non-empty 1-d array of indices in 0..{n - 1}")
    k = members.size
    weights = np.zeros((k, n))
    weights[np.arange(k), members] = 1.0
    offsets = (np.arange(k, dtype=np.int64) * n)[:, None]
    for g in range(generation, 0, -1):
        parents = pair_indices(n, seed, g).astype(np.int64)  # (n, 2)
        half = 0.5 * weights
        flat = np.concatenate(
            [(offsets + parents[None, :, 0]).ravel(), (offsets + parents[None, :, 1]).ravel()]
        )
        weights = np.bincount(
            flat, weights=np.concatenate([half.ravel(), half.ravel()]), minlength=k * n
        ).reshape(k, n)
    return weights


def forward_weights(n: int, seed: int, generations: int) -> list[np.ndarray]:
    """Brute force: the ``(n, n)`` weight matrix of every member, generations ``0..G``.

    ``W_g = A_g W_{g-1}`` with ``A_g`` half a unit at each parent (dense; small ``n`` only).
    The direct measurement :func:`ancestor_weights` and :func:`ancestry_moments` are tested
    against.
    """
    _check_n(n)
    if n > 4096:
        raise InputError(f"n: forward_weights is dense, n must be <= 4096, got {n}")
    out = [np.eye(n)]
    rows = np.repeat(np.arange(n), 2)
    for g in range(1, generations + 1):
        parents = pair_indices(n, seed, g).ravel()
        # duplicate entries (a member whose two parents coincide) are summed by the format
        step = sparse.csr_matrix((np.full(2 * n, 0.5), (rows, parents)), shape=(n, n))
        out.append(step @ out[-1])
    return out


@dataclass(frozen=True)
class AncestryStatistics:
    """Ancestry of a set of tracked members (see the module docstring)."""

    self_overlap: float  # mean |w|^2
    pair_overlap: float  # mean w_a . w_b over distinct tracked pairs
    effective_ancestors: float  # 1 / self_overlap
    unshared_fraction: float  # mean |w_a - w_b|_1 / 2 over distinct tracked pairs


def ancestry_statistics(weights: np.ndarray) -> AncestryStatistics:
    """Overlaps of the rows of ``weights`` (members x originals), at least two rows."""
    w = np.asarray(weights, dtype=float)
    if w.ndim != 2 or w.shape[0] < 2:
        raise InputError("weights: need a (members >= 2, originals) array")
    k = w.shape[0]
    gram = w @ w.T
    self_overlap = float(np.mean(np.diag(gram)))
    off = ~np.eye(k, dtype=bool)
    pair_overlap = float(np.mean(gram[off]))
    i, j = np.triu_indices(k, 1)
    unshared = float(np.mean(np.abs(w[i] - w[j]).sum(axis=1))) / 2.0
    return AncestryStatistics(self_overlap, pair_overlap, 1.0 / self_overlap, unshared)


def tracked_ancestry(
    n: int, seed: int, generations: int, members: int = 16, stop_below: float = 0.0
) -> dict[str, np.ndarray]:
    """Per-generation ancestry of ``members`` stride-sampled members of a run.

    For each generation ``g = 0..generations`` the members ``0, n/k, 2n/k, ...`` of
    generation ``g`` are traced back to generation 0 (cost ``members * n * g``).  Tracking
    stops once the unshared fraction falls below ``stop_below`` (later entries NaN): past it
    the pool is no longer a sample of independent draws, and the cost grows as ``g^2``.

    Returns
    -------
    dict of arrays ``(generations + 1,)``: ``self_overlap``, ``pair_overlap``,
    ``effective_ancestors``, ``unshared_fraction``.
    """
    _check_n(n)
    if members < 2:
        raise InputError(f"members: need at least 2 tracked members, got {members}")
    k = min(members, n)
    idx = (np.arange(k) * (n // k)).astype(np.int64)
    names = ("self_overlap", "pair_overlap", "effective_ancestors", "unshared_fraction")
    out = {name: np.full(generations + 1, np.nan) for name in names}
    for g in range(generations + 1):
        stats = ancestry_statistics(ancestor_weights(n, seed, g, idx))
        for name in names:
            out[name][g] = getattr(stats, name)
        if stats.unshared_fraction < stop_below:
            break
    return out
