"""Compiled kernel of the streamed tree route: full binary join trees of fresh draws, depth first.

Member ``b`` of a run is the root of a full binary tree of ``2^G`` leaves; node ``k`` of level
``g + 1`` is the join (normal of generation ``g + 1``) of nodes ``2k`` and ``2k + 1`` of level
``g``.  Leaf ``l`` of member ``b`` is member ``l`` of the ensemble's batch draw
(``kernels.ensembles``) under the member's own key, so the tree is a pure function of
(seed, member, leaf) and nothing else.  The tree is walked in leaf order with one pending node
per level (a binary counter): memory is ``O(G)`` per member, never ``O(2^G)``.  The first
``keep[g]`` nodes of every level are copied out (a choice made without looking at values: any
such choice of disjoint subtrees is an i.i.d. sample of the law at ``g``).

A join whose closed form fails (both blocks degenerate, or the composite loses rank: events of
measure zero for the drawn laws) makes its node *dropped*: it and every ancestor are marked
invalid (first component NaN) and counted, as the materialised reference does.

Members are independent, each walked by one thread from start to end, so the result does not
depend on the number of threads.
"""

from __future__ import annotations

import numba
import numpy as np

from rgflow._numba import jit
from rgflow.kernels.ensembles import (
    member_base_plus_noise,
    member_gaussian,
    member_isotropic_part,
    member_rotated_base,
)
from rgflow.kernels.join import (
    STATUS_OK,
    canonicalise_row_d2,
    join_pair_d2,
    join_pair_d3,
    join_work,
    orthonormalise_work,
)
from rgflow.kernels.rng import mix64

#: Leaf laws of the kernel (``rgflow.stability.tree.leaf_law`` maps ensembles onto them).
LAW_BASE_PLUS_NOISE = 0  # base + eps G (near_pressureless, near_fpa)
LAW_ROTATED_ISOTROPIC = 1  # Haar-rotated base + (isotropic + eps xi) I / sqrt d (fpa_random_axes)
LAW_GAUSSIAN = 2  # GOE rows (gaussian)

_C_TREE_MEMBER = np.uint64(0x8CB92BA72F3D8DD7)


@jit(inline="always")
def member_key(key, member):
    """Key of member ``member``'s leaves (a bijective remix of the run key and the member)."""
    return mix64(key ^ (np.uint64(member) * _C_TREE_MEMBER))


@jit
def tree_member_key(key, member):
    """:func:`member_key` callable from Python (the materialised reference)."""
    return member_key(key, member)


@jit(inline="always")
def _draw_leaf(law, base, eps, isotropic, noise_mask, pairs, key, leaf, rot, q, raw):
    """Raw Mandel rows of one leaf into ``raw[0]`` (not yet canonical)."""
    if law == LAW_BASE_PLUS_NOISE:
        member_base_plus_noise(base, eps, key, noise_mask, leaf, raw, 0)
    elif law == LAW_ROTATED_ISOTROPIC:
        member_rotated_base(base, pairs, key, 0.0, True, leaf, rot, q, raw, 0)
        member_isotropic_part(raw, isotropic, eps, key, 0, leaf, 0)
    else:
        member_gaussian(key, leaf, raw, 0)


@jit(inline="always")
def _keep_d2(level, index, node, src, keep, sample, b):
    if index < keep[level]:
        for r in range(3):
            sample[b, level, index, 0, r] = src[node, r]


@jit(inline="always")
def _keep_d3(level, index, node, src, keep, sample, b):
    if index < keep[level]:
        for a in range(3):
            for r in range(6):
                sample[b, level, index, a, r] = src[node, a, r]


@jit(parallel=True)
def tree_d2(law, base, eps, isotropic, noise_mask, pairs, key, first_member, generations,
            tangentials, degenerate_tol, keep, sample, dropped):  # fmt: skip
    """Stream ``sample.shape[0]`` d = 2 trees of ``2^generations`` leaves each.

    Parameters
    ----------
    law, base, eps, isotropic, noise_mask, pairs
        The leaf law (``LAW_*``) and its data (``base`` ``(1, 3)`` raw Mandel rows).
    key : uint64
        Run key; member ``first_member + b`` draws its leaves with ``member_key(key, .)``.
    generations : int
        ``G``.
    tangentials : (G + 1, 3) float64
        Row ``g``: the tangential Mandel vector of the normal of generation ``g`` (row 0
        unused).
    keep : (G + 1,) int64
        Nodes copied out per member and level (at most ``sample.shape[2]``).
    sample : (members, G + 1, K, 1, 3) float64
        Output: the kept nodes (NaN where dropped).
    dropped : (members, G + 1) int64
        Output: nodes of each level whose own join failed.
    """
    members = sample.shape[0]
    n_leaves = np.int64(1) << generations
    for b in numba.prange(members):
        mkey = member_key(key, first_member + b)
        stack = np.empty((generations + 1, 3))
        cur = np.empty((2, 3))  # slot 0: the node in hand; slot 1: join output
        raw = np.empty((1, 1, 3))
        rot = np.empty((2, 2))
        q = np.empty((2, 2))
        count = np.zeros(generations + 1, dtype=np.int64)
        for g in range(generations + 1):
            dropped[b, g] = 0
        for leaf in range(n_leaves):
            _draw_leaf(law, base, eps, isotropic, noise_mask, pairs, mkey, leaf, rot, q, raw)
            for r in range(3):
                cur[0, r] = raw[0, 0, r]
            if not canonicalise_row_d2(cur, 0):
                cur[0, 0] = np.nan
                dropped[b, 0] += 1
            _keep_d2(0, count[0], 0, cur, keep, sample, b)
            count[0] += 1
            level = 0
            # a right child completes every pending left sibling below it (binary carry)
            while (count[level] & 1) == 0 and level < generations:
                left_ok = stack[level, 0] == stack[level, 0]
                right_ok = cur[0, 0] == cur[0, 0]
                if left_ok and right_ok:
                    status = join_pair_d2(stack, level, cur, 0, tangentials[level + 1], cur, 1,
                                          degenerate_tol)
                    if status == STATUS_OK:
                        for r in range(3):
                            cur[0, r] = cur[1, r]
                    else:
                        cur[0, 0] = np.nan
                        dropped[b, level + 1] += 1
                else:
                    cur[0, 0] = np.nan
                level += 1
                _keep_d2(level, count[level], 0, cur, keep, sample, b)
                count[level] += 1
            if level < generations:
                for r in range(3):
                    stack[level, r] = cur[0, r]


@jit(parallel=True)
def tree_d3(law, base, eps, isotropic, noise_mask, pairs, key, first_member, generations,
            tangentials, degenerate_tol, rank_tol, keep, sample, dropped):  # fmt: skip
    """Stream d = 3 trees: as :func:`tree_d2` with ``(3, 6)`` rows, ``tangentials``
    ``(G + 1, 6, 3)`` and the rank tolerance of the Gram-Schmidt gauge."""
    members = sample.shape[0]
    n_leaves = np.int64(1) << generations
    for b in numba.prange(members):
        mkey = member_key(key, first_member + b)
        stack = np.empty((generations + 1, 3, 6))
        cur = np.empty((2, 3, 6))
        raw = np.empty((1, 3, 6))
        w = np.empty((3, 6))
        rot = np.empty((3, 3))
        q = np.empty((3, 3))
        work = join_work()
        count = np.zeros(generations + 1, dtype=np.int64)
        for g in range(generations + 1):
            dropped[b, g] = 0
        for leaf in range(n_leaves):
            _draw_leaf(law, base, eps, isotropic, noise_mask, pairs, mkey, leaf, rot, q, raw)
            for a in range(3):
                for r in range(6):
                    w[a, r] = raw[0, a, r]
            if orthonormalise_work(w, rank_tol):
                for a in range(3):
                    for r in range(6):
                        cur[0, a, r] = w[a, r]
            else:
                cur[0, 0, 0] = np.nan
                dropped[b, 0] += 1
            _keep_d3(0, count[0], 0, cur, keep, sample, b)
            count[0] += 1
            level = 0
            while (count[level] & 1) == 0 and level < generations:
                left_ok = stack[level, 0, 0] == stack[level, 0, 0]
                right_ok = cur[0, 0, 0] == cur[0, 0, 0]
                if left_ok and right_ok:
                    status = join_pair_d3(stack, level, cur, 0, tangentials[level + 1], cur, 1,
                                          degenerate_tol, rank_tol, work)
                    if status == STATUS_OK:
                        for a in range(3):
                            for r in range(6):
                                cur[0, a, r] = cur[1, a, r]
                    else:
                        cur[0, 0, 0] = np.nan
                        dropped[b, level + 1] += 1
                else:
                    cur[0, 0, 0] = np.nan
                level += 1
                _keep_d3(level, count[level], 0, cur, keep, sample, b)
                count[level] += 1
            if level < generations:
                for a in range(3):
                    for r in range(6):
                        stack[level, a, r] = cur[0, a, r]


@jit(parallel=True)
def leaves_only(law, base, eps, isotropic, noise_mask, pairs, key, rank_tol, n, out):
    """Draw and canonicalise ``n`` leaves, keeping a running sum (the leaf-draw baseline of
    the benchmark: the tree's leaf work without its joins)."""
    m = base.shape[1]
    c = base.shape[0]
    d = 2 if m == 3 else 3
    chunks = out.shape[0]
    for ch in numba.prange(chunks):
        raw = np.empty((1, c, m))
        w = np.empty((3, 6))
        row = np.empty((1, 3))
        rot = np.empty((d, d))
        q = np.empty((d, d))
        acc = 0.0
        for leaf in range(ch * n // chunks, (ch + 1) * n // chunks):
            _draw_leaf(law, base, eps, isotropic, noise_mask, pairs, key, leaf, rot, q, raw)
            if m == 3:
                for r in range(3):
                    row[0, r] = raw[0, 0, r]
                canonicalise_row_d2(row, 0)
                acc += row[0, 0]
            else:
                for a in range(3):
                    for r in range(6):
                        w[a, r] = raw[0, a, r]
                orthonormalise_work(w, rank_tol)
                acc += w[0, 0]
        out[ch] = acc
