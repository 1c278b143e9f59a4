"""Compiled draws of initial ensembles, member by member from the counter-based generator.

Member ``i`` of an ensemble is a function of (seed, i) only.  Every kernel writes raw Mandel rows
(``(N, c, m)``, not yet in the canonical gauge); the caller canonicalises.  Gaussian symmetric
perturbations have i.i.d. standard-normal Mandel components, i.e. they are GOE matrices, whose
law is rotation invariant.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from rgflow._numba import jit
from rgflow.kernels.rng import draw_normal, draw_uniform

SQRT2 = math.sqrt(2.0)


@jit(inline="always")
def _rotation2(theta, out):
    c = math.cos(theta)
    s = math.sin(theta)
    out[0, 0] = c
    out[0, 1] = -s
    out[1, 0] = s
    out[1, 1] = c


@jit(inline="always")
def _haar_rotation3(key, member, stream, out):
    """Uniform rotation from a normalised Gaussian quaternion (4 normals from ``stream``)."""
    w = draw_normal(key, member, stream)
    x = draw_normal(key, member, stream + 1)
    y = draw_normal(key, member, stream + 2)
    z = draw_normal(key, member, stream + 3)
    nrm = math.sqrt(w * w + x * x + y * y + z * z)
    w /= nrm
    x /= nrm
    y /= nrm
    z /= nrm
    out[0, 0] = 1 - 2 * (y * y + z * z)
    out[0, 1] = 2 * (x * y - z * w)
    out[0, 2] = 2 * (x * z + y * w)
    out[1, 0] = 2 * (x * y + z * w)
    out[1, 1] = 1 - 2 * (x * x + z * z)
    out[1, 2] = 2 * (y * z - x * w)
    out[2, 0] = 2 * (x * z - y * w)
    out[2, 1] = 2 * (y * z + x * w)
    out[2, 2] = 1 - 2 * (x * x + y * y)


@jit(inline="always")
def _rotate_mandel(row, rot, pairs, q, out):
    """Mandel row of ``R q R^T`` for the Mandel row of ``q`` (``q``: a ``(d, d)`` scratch,
    every entry overwritten)."""
    d = rot.shape[0]
    m = pairs.shape[0]
    for r in range(m):
        i, j = pairs[r, 0], pairs[r, 1]
        v = row[r] if i == j else row[r] / SQRT2
        q[i, j] = v
        q[j, i] = v
    for r in range(m):
        i, j = pairs[r, 0], pairs[r, 1]
        acc = 0.0
        for a in range(d):
            for b in range(d):
                acc += rot[i, a] * q[a, b] * rot[j, b]
        out[r] = acc if i == j else acc * SQRT2


# ----------------------------------------------------------------- one member (inlined)
# The batch kernels below and the streamed tree (``kernels.tree``) draw member ``i`` with
# these functions, so that a leaf of the tree is bit for bit the member of the batch draw.


@jit(inline="always")
def member_base_plus_noise(base, eps, key, noise_mask, i, out, io):
    """``out[io] = base + eps * G_i`` (GOE noise on the rows where ``noise_mask`` is True)."""
    c, m = base.shape
    for a in range(c):
        for r in range(m):
            g = draw_normal(key, i, a * m + r) if noise_mask[a] else 0.0
            out[io, a, r] = base[a, r] + eps * g


@jit(inline="always")
def member_rotated_base(base, pairs, key, angle_fixed, random_axes, i, rot, q, out, io):
    """``out[io]`` = base rows rotated by a fixed angle about z / in-plane, or by a uniformly
    random rotation (``random_axes``); ``rot`` ``(d, d)`` and ``q`` ``(d, d)`` scratch."""
    c = base.shape[0]
    d = rot.shape[0]
    for a in range(d):
        for b in range(d):
            rot[a, b] = 1.0 if a == b else 0.0
    if d == 2:
        theta = 2 * math.pi * draw_uniform(key, i, 1000) if random_axes else angle_fixed
        _rotation2(theta, rot)
    elif random_axes:
        _haar_rotation3(key, i, 1000, rot)
    else:
        _rotation2(angle_fixed, rot[:2, :2])
    for a in range(c):
        _rotate_mandel(base[a], rot, pairs, q, out[io, a])


@jit(inline="always")
def member_isotropic_part(rows, isotropic, eps, key, row_index, i, io):
    """Add ``(isotropic + eps xi_i) I / sqrt(d)`` to row ``row_index`` of ``rows[io]``."""
    m = rows.shape[2]
    d = 2 if m == 3 else 3
    inv = 1.0 / math.sqrt(d)
    # without noise the draw is skipped (the same amplitude bit for bit: isotropic + 0.0)
    amp = isotropic + eps * draw_normal(key, i, 2000) if eps != 0.0 else isotropic + 0.0
    for r in range(d):
        rows[io, row_index, r] += amp * inv


@jit(inline="always")
def member_gaussian(key, i, out, io):
    """GOE rows of member ``i``: every Mandel component i.i.d. standard normal."""
    c, m = out.shape[1], out.shape[2]
    for a in range(c):
        for r in range(m):
            out[io, a, r] = draw_normal(key, i, a * m + r)


@jit(parallel=True)
def draw_base_plus_noise(base, eps, key, noise_mask, out):
    """``out[i] = base + eps * G_i`` with GOE noise on the rows where ``noise_mask`` is True."""
    for i in numba.prange(out.shape[0]):
        member_base_plus_noise(base, eps, key, noise_mask, i, out, i)


@jit(parallel=True)
def draw_rotated_base(base, pairs, key, angle_fixed, random_axes, out):
    """``out[i]`` = base rows rotated by a fixed angle about z / x (d = 2: in-plane) or by a
    uniformly random rotation (``random_axes``)."""
    n, c, m = out.shape
    d = 2 if m == 3 else 3
    for i in numba.prange(n):
        rot = np.empty((d, d))
        q = np.empty((d, d))
        member_rotated_base(base, pairs, key, angle_fixed, random_axes, i, rot, q, out, i)


@jit(parallel=True)
def add_isotropic_part(rows, isotropic, eps, key, row_index):
    """Add ``(isotropic + eps xi_i) I / sqrt(d)`` to row ``row_index`` of every member."""
    for i in numba.prange(rows.shape[0]):
        member_isotropic_part(rows, isotropic, eps, key, row_index, i, i)


@jit(parallel=True)
def draw_gaussian(key, out):
    """GOE rows: every Mandel component i.i.d. standard normal."""
    for i in numba.prange(out.shape[0]):
        member_gaussian(key, i, out, i)


@jit  # not inlined: parfors would see the loop index being overwritten
def _parity_and_block(cell, shape):
    """Parity of the coordinates of a C-order cell index and the index of its 2^d block."""
    d = shape.shape[0]
    rem = cell
    parity = 0
    block = 0
    stride_half = 1
    for ax in range(d - 1, -1, -1):
        coord = rem % shape[ax]
        rem = rem // shape[ax]
        parity += coord
        block += (coord // 2) * stride_half
        stride_half *= shape[ax] // 2
    return parity, block


@jit(parallel=True)
def draw_staggered(base, eps, anticorrelation, key, shape, out):
    """Staggered lattice field: ``q_x = sigma_x (base + eps delta_x)``, ``sigma_x = (-1)^parity``.

    ``delta_x = sqrt(a) sigma_x zeta_B + sqrt(1 - a) eta_x`` with ``zeta_B`` one GOE draw per
    ``2^d`` block B of cells and ``eta_x`` one per cell: neighbours inside a block have
    perturbations with correlation ``-a``.  ``shape`` is the grid shape, cells in C order.
    """
    n, c, m = out.shape
    a_sq = math.sqrt(anticorrelation)
    b_sq = math.sqrt(1.0 - anticorrelation)
    for i in numba.prange(n):
        parity, block = _parity_and_block(i, shape)
        sigma = 1.0 if parity % 2 == 0 else -1.0
        for a in range(c):
            for r in range(m):
                zeta = draw_normal(key, n + block, a * m + r)  # block streams after cells
                eta = draw_normal(key, i, a * m + r)
                delta = a_sq * sigma * zeta + b_sq * eta
                out[i, a, r] = sigma * (base[a, r] + eps * delta)
