"""Compiled kernel of the d = 2 hyperbolic depth march (f-wave finite volumes, LeVeque style).

Per row ``j`` (constant in depth, varying in x) the traction ``t = (s_xz, s_zz)`` obeys
``d_z t + d_x (A t) = 0`` with ``A = [[a11, a12], [1, 0]]``, eigenvalues (characteristic slopes
``dx/dz``) ``s_lo < s_hi`` and eigenvectors ``(s, 1)``.  At the interface between cells ``i-1``
and ``i`` the flux jump ``A_i t_i - A_{i-1} t_{i-1}`` is split into two f-waves: the left-going
one on the left cell's eigenvector and the right-going one on the right cell's (the classic
f-wave choice), or, when the left cell has no left-going wave (both its slopes >= 0), on the
right cell's two eigenvectors, and symmetrically.  Any split is conservative, so the row sums of
``t`` are preserved to rounding.  Second order: the Lax-Wendroff correction fluxes with a
wave limiter (none / van Leer / MC / unlimited).

The kernel is serial (one row depends on the previous one, and a row is too short to be worth
threads), so results are bit-identical for any thread count.
"""

from __future__ import annotations

import numpy as np

from rgflow._numba import jit

LIMITER_NONE = 0  # first-order upwind
LIMITER_VANLEER = 1
LIMITER_MC = 2
LIMITER_UNLIMITED = 3  # Lax-Wendroff (linear; dispersive near kinks)


@jit
def _phi(theta, limiter):
    if limiter == LIMITER_VANLEER:
        a = abs(theta)
        return (theta + a) / (1.0 + a)
    if limiter == LIMITER_MC:
        v = min((1.0 + theta) / 2.0, 2.0, 2.0 * theta)
        return max(0.0, v)
    if limiter == LIMITER_UNLIMITED:
        return 1.0
    return 0.0


@jit
def march_d2(a11, a12, slopes, substeps, t0, limiter, out):
    """March ``t0`` (L, 2) through the rows; ``out`` (H + 1, L, 2) receives every plane.

    ``a11, a12`` (H, L): the first row of ``A`` per cell; ``slopes`` (H, L, 2) sorted
    characteristic slopes; ``substeps`` (H,) sub-steps per row (the Courant number of a row is
    ``max |s| / substeps <= 1``).
    """
    n_rows, n_cols = a11.shape
    t = t0.copy()
    out[0] = t
    sa = np.empty(n_cols)
    sb = np.empty(n_cols)
    za = np.empty((n_cols, 2))
    zb = np.empty((n_cols, 2))
    dt = np.empty((n_cols, 2))
    for j in range(n_rows):
        nu = 1.0 / substeps[j]
        # wave speeds of each interface (fixed within a row)
        for i in range(n_cols):
            left = i - 1 if i > 0 else n_cols - 1
            if slopes[j, left, 0] < 0.0 and slopes[j, i, 1] > 0.0:
                sa[i] = slopes[j, left, 0]
                sb[i] = slopes[j, i, 1]
            elif slopes[j, left, 0] >= 0.0:
                sa[i] = slopes[j, i, 0]
                sb[i] = slopes[j, i, 1]
            else:
                sa[i] = slopes[j, left, 0]
                sb[i] = slopes[j, left, 1]
        for _ in range(substeps[j]):
            for i in range(n_cols):
                left = i - 1 if i > 0 else n_cols - 1
                df0 = (a11[j, i] * t[i, 0] + a12[j, i] * t[i, 1]) - (
                    a11[j, left] * t[left, 0] + a12[j, left] * t[left, 1]
                )
                df1 = t[i, 0] - t[left, 0]
                beta_b = (df0 - sa[i] * df1) / (sb[i] - sa[i])
                beta_a = df1 - beta_b
                za[i, 0] = beta_a * sa[i]
                za[i, 1] = beta_a
                zb[i, 0] = beta_b * sb[i]
                zb[i, 1] = beta_b
            for i in range(n_cols):
                dt[i, 0] = 0.0
                dt[i, 1] = 0.0
            for i in range(n_cols):  # interface i: between cells i-1 and i
                left = i - 1 if i > 0 else n_cols - 1
                right = i + 1 if i < n_cols - 1 else 0
                for wave in range(2):
                    s = sa[i] if wave == 0 else sb[i]
                    z0 = za[i, 0] if wave == 0 else zb[i, 0]
                    z1 = za[i, 1] if wave == 0 else zb[i, 1]
                    # first order: the wave enters the cell it moves into
                    if s >= 0.0:
                        dt[i, 0] -= nu * z0
                        dt[i, 1] -= nu * z1
                    else:
                        dt[left, 0] -= nu * z0
                        dt[left, 1] -= nu * z1
                    if limiter == LIMITER_NONE:
                        continue
                    up = left if s >= 0.0 else right
                    u0 = za[up, 0] if wave == 0 else zb[up, 0]
                    u1 = za[up, 1] if wave == 0 else zb[up, 1]
                    norm = z0 * z0 + z1 * z1
                    phi = 0.0
                    if norm > 0.0:
                        phi = _phi((u0 * z0 + u1 * z1) / norm, limiter)
                    sign = 1.0 if s >= 0.0 else -1.0
                    c = 0.5 * sign * (1.0 - nu * abs(s)) * phi
                    # correction flux F~ at interface i: cell i loses nu F~, cell i-1 gains it
                    dt[i, 0] += nu * c * z0
                    dt[i, 1] += nu * c * z1
                    dt[left, 0] -= nu * c * z0
                    dt[left, 1] -= nu * c * z1
            for i in range(n_cols):
                t[i, 0] += dt[i, 0]
                t[i, 1] += dt[i, 1]
        out[j + 1] = t
