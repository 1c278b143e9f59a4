"""Compiled first-principles join for the pairs that leave the closed form.

Pairs in which both blocks are (nearly) degenerate, or whose closed-form composite lost rank,
are solved from first principles: the same linear algebra as
``rgflow.blockmap.reference_projectors`` (numpy SVD), reduced to small exact steps that run per
pair in a compiled loop.

With ``s = (s' + s'') / 2`` and the jump ``(s' - s'') / 2 = T t`` (force balance leaves only the
tangential components ``T``, an orthonormal ``m x c`` basis, free), the blocks' equations are
``Q' s = -A t`` and ``Q'' s = B t`` with ``A = Q' T``, ``B = Q'' T``.  An average ``s`` is
allowed iff ``G s = (Q'; Q'') s`` lies in the range of ``K = (-A; B)`` (``2c x c``), i.e. iff
``w . G s = 0`` for every ``w`` in the left null space of ``K``.  The composite constraint
space is therefore the span of ``G^T w`` over that left null space:

1. an orthonormal basis of ``range(K)`` by Gram-Schmidt (two passes), a column counted as
   independent when its residual exceeds ``rank_tol`` (absolute: canonical rows and an
   orthonormal ``T`` make ``K`` of order one, as the reference's system is);
2. its orthogonal complement in ``R^{2c}``, completed greedily from the unit vectors (the one
   with the largest residual first, ties to the lowest index), two passes;
3. the vectors ``G^T w`` orthonormalised by Gram-Schmidt (two passes), independent when the
   residual exceeds ``rank_tol`` times the largest of their norms: their number is the
   composite's rank, their span its constraint space.

Each pair depends only on its own inputs (fixed operation order, no reductions across pairs),
so results do not depend on the chunking or the thread count.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from rgflow._numba import jit

N_CHUNKS = 64  # fixed work split: results never depend on the thread count


@jit(inline="always")
def _orthonormalise_into(vec, count, dim, basis, nbasis, tol):
    """Append to ``basis[nbasis:]`` the parts of ``vec[0:count]`` (each of length ``dim``)
    orthogonal to the basis so far and to each other, Gram-Schmidt in two passes; a vector
    whose residual norm is at most ``tol`` is dropped.  Returns the new basis size."""
    for a in range(count):
        for k in range(dim):
            basis[nbasis, k] = vec[a, k]
        for _sweep in range(2):
            for b in range(nbasis):
                dot = 0.0
                for k in range(dim):
                    dot += basis[nbasis, k] * basis[b, k]
                for k in range(dim):
                    basis[nbasis, k] -= dot * basis[b, k]
        nrm2 = 0.0
        for k in range(dim):
            nrm2 += basis[nbasis, k] * basis[nbasis, k]
        if nrm2 > tol * tol and nrm2 > 0.0:
            inv = 1.0 / math.sqrt(nrm2)
            for k in range(dim):
                basis[nbasis, k] *= inv
            nbasis += 1
    return nbasis


@jit(inline="always")
def _complete_basis(basis, nbasis, dim, trial):
    """Complete an orthonormal ``basis[0:nbasis]`` of a subspace of ``R^dim`` to all of it,
    greedily from the unit vectors (largest residual first, ties to the lowest index)."""
    while nbasis < dim:
        best = -1.0
        pick = 0
        for j in range(dim):
            # residual of e_j: e_j - sum_b basis[b, j] basis[b]
            r2 = 1.0
            for b in range(nbasis):
                r2 -= basis[b, j] * basis[b, j]
            if r2 > best:
                best = r2
                pick = j
        for k in range(dim):
            trial[k] = 0.0
        trial[pick] = 1.0
        for _sweep in range(2):
            for b in range(nbasis):
                dot = 0.0
                for k in range(dim):
                    dot += trial[k] * basis[b, k]
                for k in range(dim):
                    trial[k] -= dot * basis[b, k]
        nrm2 = 0.0
        for k in range(dim):
            nrm2 += trial[k] * trial[k]
        inv = 1.0 / math.sqrt(nrm2)
        for k in range(dim):
            basis[nbasis, k] = trial[k] * inv
        nbasis += 1
    return nbasis


@jit(inline="always")
def first_principles_pair(rows1, i1, rows2, i2, tangential, rank_tol, work, rows_out, proj, ip):
    """Composite of blocks ``rows1[i1]``, ``rows2[i2]`` (``c x m`` canonical rows) from first
    principles (module docs).

    Writes the orthonormal composite rows into ``rows_out[0:rank]`` and the composite projector
    into ``proj[ip]`` (``m x m``); returns the rank (``c`` for a block constraint).  Arrays and
    indices rather than views: views in a loop cost numba more than this arithmetic.
    """
    kcols, kbasis, trial, gw, cbasis = work
    m, c = tangential.shape
    two_c = 2 * c
    # columns of K = (-A; B): kcols[j, r] = K[r, j]
    for j in range(c):
        for r in range(c):
            a = 0.0
            b = 0.0
            for k in range(m):
                a += rows1[i1, r, k] * tangential[k, j]
                b += rows2[i2, r, k] * tangential[k, j]
            kcols[j, r] = -a
            kcols[j, c + r] = b
    rank_k = _orthonormalise_into(kcols, c, two_c, kbasis, 0, rank_tol)
    _complete_basis(kbasis, rank_k, two_c, trial)
    # G^T w for the left null space w = kbasis[rank_k:]
    count = two_c - rank_k
    largest = 0.0
    for a in range(count):
        nrm2 = 0.0
        for k in range(m):
            s = 0.0
            for r in range(c):
                s += rows1[i1, r, k] * kbasis[rank_k + a, r]
                s += rows2[i2, r, k] * kbasis[rank_k + a, c + r]
            gw[a, k] = s
            nrm2 += s * s
        largest = max(largest, nrm2)
    rank = _orthonormalise_into(gw, count, m, cbasis, 0, rank_tol * math.sqrt(largest))
    for i in range(m):
        for j in range(m):
            acc = 0.0
            for a in range(rank):
                acc += cbasis[a, i] * cbasis[a, j]
            proj[ip, i, j] = acc
    for a in range(min(rank, rows_out.shape[0])):
        for k in range(m):
            rows_out[a, k] = cbasis[a, k]
    return rank


@jit(inline="always")
def pair_work(m, c):
    """Scratch arrays of one thread for ``first_principles_pair``."""
    return (
        np.empty((c, 2 * c)),
        np.empty((2 * c, 2 * c)),
        np.empty(2 * c),
        np.empty((2 * c, m)),
        np.empty((2 * c, m)),
    )


@jit(parallel=True)
def first_principles_join(
    rows1, idx1, rows2, idx2, tangential, rank_tol, out, dest, ranks, proj
):
    """Join ``rows1[idx1[p]]`` with ``rows2[idx2[p]]`` (canonical ``(N, c, m)`` rows) for every
    ``p`` from first principles.

    Outputs: ``out[dest[p]]`` the canonical composite rows (d = 2: unit norm, largest component
    positive; d = 3: orthonormal) where ``ranks[p] == c`` (untouched elsewhere); ``ranks[p]``
    the number of independent composite constraints; ``proj[p]`` the composite projector
    ``(m, m)``.
    """
    npairs = idx1.shape[0]
    m, c = tangential.shape
    for chunk in numba.prange(N_CHUNKS):
        work = pair_work(m, c)
        rows_out = np.empty((2 * c, m))
        for p in range(chunk * npairs // N_CHUNKS, (chunk + 1) * npairs // N_CHUNKS):
            rank = first_principles_pair(
                rows1, idx1[p], rows2, idx2[p], tangential, rank_tol, work, rows_out, proj, p
            )
            ranks[p] = rank
            if rank == c:
                o = dest[p]
                if c == 1:
                    big = rows_out[0, 0]
                    for k in range(1, m):
                        big = rows_out[0, k] if abs(rows_out[0, k]) > abs(big) else big
                    sign = math.copysign(1.0, big)
                    for k in range(m):
                        out[o, 0, k] = rows_out[0, k] * sign
                else:
                    for r in range(c):
                        for k in range(m):
                            out[o, r, k] = rows_out[r, k]
