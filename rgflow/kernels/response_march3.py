"""Compiled kernel of the d = 3 depth march: dimension-split f-wave sweeps along x and y.

Per row (constant in depth) the traction ``t = (s_xz, s_yz, s_zz)`` obeys
``d_z t + d_x (A t) + d_y (B t) = 0`` with cell matrices ``A``, ``B`` (3 x 3).  Each sub-step is
an x sweep (``d_z t + d_x (A t) = 0`` along every x line) and a y sweep, in alternating order
(x then y, then y then x: second order on average).  A sweep is the d = 2 f-wave method with
three waves: at each interface the flux jump ``F_i t_i - F_{i-1} t_{i-1}`` is split on the
eigenvectors of the interface's mean matrix (given, with its inverse and sorted speeds), and
each wave enters the cell it moves into; second order by Lax-Wendroff corrections with a wave
limiter.  Every sweep is conservative, so the plane sums of ``t`` are preserved to rounding.

Serial, so results are bit-identical for any thread count.
"""

from __future__ import annotations

import numpy as np

from rgflow._numba import jit
from rgflow.kernels.response_march import LIMITER_NONE, _phi


@jit
def _sweep(t, flux, speeds, vecs, inv, nu, limiter, z, dt):
    """One sweep along axis 0 of ``t`` (n, 3); ``flux`` (n, 3, 3) the cell matrices, ``speeds``
    (n, 3), ``vecs`` / ``inv`` (n, 3, 3) the interface eigenvectors (columns) and inverse;
    interface ``i`` lies between cells ``i - 1`` and ``i`` (periodic).  ``z`` (n, 3, 3) and
    ``dt`` (n, 3) are work arrays."""
    n = t.shape[0]
    df = np.empty(3)
    for i in range(n):
        left = i - 1 if i > 0 else n - 1
        for r in range(3):
            acc = 0.0
            for c in range(3):
                acc += flux[i, r, c] * t[i, c] - flux[left, r, c] * t[left, c]
            df[r] = acc
        for p in range(3):
            beta = inv[i, p, 0] * df[0] + inv[i, p, 1] * df[1] + inv[i, p, 2] * df[2]
            for r in range(3):
                z[i, p, r] = beta * vecs[i, r, p]
    for i in range(n):
        for r in range(3):
            dt[i, r] = 0.0
    for i in range(n):
        left = i - 1 if i > 0 else n - 1
        right = i + 1 if i < n - 1 else 0
        for p in range(3):
            s = speeds[i, p]
            target = i if s >= 0.0 else left
            for r in range(3):
                dt[target, r] -= nu * z[i, p, r]
            if limiter == LIMITER_NONE:
                continue
            up = left if s >= 0.0 else right
            norm = 0.0
            dot = 0.0
            for r in range(3):
                norm += z[i, p, r] * z[i, p, r]
                dot += z[up, p, r] * z[i, p, r]
            phi = _phi(dot / norm, limiter) if norm > 0.0 else 0.0
            sign = 1.0 if s >= 0.0 else -1.0
            c = 0.5 * sign * (1.0 - nu * abs(s)) * phi * nu
            for r in range(3):
                dt[i, r] += c * z[i, p, r]
                dt[left, r] -= c * z[i, p, r]
    for i in range(n):
        for r in range(3):
            t[i, r] += dt[i, r]


@jit
def march_row_d3(t, fa, fb, sx, rx, ix, sy, ry, iy, substeps, parity, limiter):
    """Advance ``t`` (Lx, Ly, 3) through one row in ``substeps`` split steps.

    ``fa``, ``fb`` (Lx, Ly, 3, 3): cell matrices ``A``, ``B``; ``sx, rx, ix``: speeds,
    eigenvectors and inverses of the x interfaces (interface ``(i, j)`` between cells
    ``(i - 1, j)`` and ``(i, j)``); ``sy, ry, iy`` those of the y interfaces.  ``parity``: the
    sweep order of the first sub-step (0: x first).  Returns the parity after the row.
    """
    nx, ny = t.shape[0], t.shape[1]
    nu = 1.0 / substeps
    n = max(nx, ny)
    z = np.empty((n, 3, 3))
    dt = np.empty((n, 3))
    for _ in range(substeps):
        for half in range(2):
            along_x = (parity + half) % 2 == 0
            if along_x:
                for j in range(ny):
                    _sweep(t[:, j, :], fa[:, j], sx[:, j], rx[:, j], ix[:, j], nu, limiter,
                           z[:nx], dt[:nx])  # fmt: skip (the line is a view of t)
            else:
                for i in range(nx):
                    _sweep(t[i], fb[i], sy[i], ry[i], iy[i], nu, limiter, z[:ny], dt[:ny])
        parity = 1 - parity
    return parity
