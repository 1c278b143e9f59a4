"""Functionals of a point-load response: row sums, moments, smoothed profiles, rays, negative mass.

All take the stress ``(H + 1, L, 2, 2)`` on the planes (tensor indices (x, z)).  Horizontal
positions are periodic displacements from the load column ``x0`` in ``[-L/2, L/2)``, so moments
are meaningful before the response wraps round the period.
"""

from __future__ import annotations

import numpy as np

from rgflow.errors import InputError


def displacement(n_cols: int, x0: int) -> np.ndarray:
    """Periodic displacement ``x - x0`` of every column, in ``[-L/2, L/2)``."""
    half = n_cols // 2
    return ((np.arange(n_cols) - x0 + half) % n_cols - half).astype(np.float64)


def row_sums(stress: np.ndarray) -> np.ndarray:
    """``(sum s_xx, sum s_xz, sum s_zz)`` over the columns of every plane, ``(H + 1, 3)``.

    Force balance makes ``sum s_xz`` and ``sum s_zz`` independent of depth (the load's ``F_x``
    and ``F_z`` for the march).
    """
    return np.stack(
        [stress[..., 0, 0].sum(-1), stress[..., 0, 1].sum(-1), stress[..., 1, 1].sum(-1)], -1
    )


def moments(stress: np.ndarray, x0: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(M0, M1, M2)`` of ``s_zz`` per plane: ``M_n(z) = sum_x (x - x0)^n s_zz(x, z)``.

    Force balance gives ``dM1/dz = sum s_xz`` (so ``M1 = F_x z`` for a point load at ``x0``)
    and ``d^2 M2/dz^2 = 2 sum s_xx``.  The discrete march keeps the first-moment rule only in
    its linear modes, and on disordered fields only with ``"unlimited"``: with the default van
    Leer limiter (and MC) ``M1`` is off by up to 0.25 ``sum |s_zz|`` on a constant field (a
    centroid offset of 0.1-0.2 cells, saturating with depth), and more, growing with depth, on
    disordered fields; measured in :data:`rgflow.response.march.FIRST_MOMENT_OFFSET`.
    """
    szz = stress[..., 1, 1]
    dx = displacement(szz.shape[-1], x0)
    return szz.sum(-1), szz @ dx, szz @ (dx * dx)


def second_moment(stress: np.ndarray, x0: int) -> np.ndarray:
    """``M2(z) = sum_x (x - x0)^2 s_zz(x, z)`` ``(H + 1,)``."""
    return moments(stress, x0)[2]


def negative_mass(stress: np.ndarray) -> np.ndarray:
    """``sum_x max(-s_zz, 0)`` per plane ``(H + 1,)`` (tension in a compressive load's response).

    A nonlinear functional: it converges under refinement only where the positive and negative
    parts of the response separate.  Measured (every cell split into ``s x s``, the unit load
    on one fine column, depth ``Z`` in original cells; tested in ``tests/test_response.py``):

    * constant hyperbolic field with a negative ray (slopes 0.3, 0.9, exact ``|w_+| F = 0.5``):
      converges with the default (van Leer) and upwind ("none") marches: at ``Z = 2`` the van
      Leer error is 0.18, 0.065, 3.3e-3, < 1e-5 for ``s = 1, 2, 4, 8`` (exact to 1e-5 once
      ``Z / h >= 16``); with "unlimited" (Lax-Wendroff) it does **not** converge: 1.14, 1.25,
      1.36, 1.48 at ``Z = 32`` (the dispersive oscillations grow with resolution);
    * disordered near-FPA fields (eps 0.03 and 0.1, 64 x 32 cells, two seeds, s = 1, 2, 4,
      8): it does **not** converge at Z = 16 and 32: it grows at every halving, still by
      1.25-1.8x from s = 4 to 8 (eps 0.1, Z = 32: 0.08, 0.36, 0.90, 1.40), as ray splitting at
      the cell interfaces makes rays of both signs that the scheme's diffusion (width
      ~ sqrt(h Z)) partly cancels; at Z = 4 and 8 the growth slows to 1.01-1.3x from s = 4 to 8
      (not established either way).  The negative part of the profile smoothed over 2
      original cells converges at Z = 8 (eps 0.1: 0.0039-0.0043 for s = 1..8) and still grows
      at Z = 32.  Quote it for disordered fields only with its resolution.
    """
    return np.maximum(-stress[..., 1, 1], 0.0).sum(-1)


def smoothed_profiles(stress: np.ndarray, width: float) -> np.ndarray:
    """``s_zz`` of every plane convolved (periodically) with a normalised Gaussian of standard
    deviation ``width`` cells, ``(H + 1, L)``; ``width = 0`` returns ``s_zz`` itself.

    The Gaussian is applied in Fourier space (``exp(-k^2 width^2 / 2)``), so the row sums are
    unchanged.
    """
    if not (np.isfinite(width) and width >= 0.0):
        raise InputError(f"width: the smoothing width must be a number >= 0 (cells), got {width!r}")
    szz = stress[..., 1, 1]
    if width == 0.0:
        return szz.copy()
    k = 2.0 * np.pi * np.fft.rfftfreq(szz.shape[-1])
    kernel = np.exp(-0.5 * (k * width) ** 2)
    return np.fft.irfft(np.fft.rfft(szz, axis=-1) * kernel, n=szz.shape[-1], axis=-1)


def ray_components(stress: np.ndarray, slopes: np.ndarray) -> np.ndarray:
    """Split the traction of each column into its two characteristic rays, ``(H + 1, L, 2)``.

    ``t = w_lo (s_lo, 1) + w_hi (s_hi, 1)`` with the slopes ``(H, L, 2)`` of the row above each
    plane (row 0 for plane 0); ``w`` is each ray's share of ``s_zz``.  For a constant field the
    rays are exact characteristic variables: each is carried without change along its slope.
    """
    rows = np.concatenate([[0], np.arange(slopes.shape[0])])
    lo, hi = slopes[rows, :, 0], slopes[rows, :, 1]
    sxz, szz = stress[..., 0, 1], stress[..., 1, 1]
    w_hi = (sxz - lo * szz) / (hi - lo)
    return np.stack([szz - w_hi, w_hi], axis=-1)


def rays(stress: np.ndarray, slopes: np.ndarray, x0: int) -> dict[str, np.ndarray]:
    """Weights, centres and widths of the two rays on every plane (hyperbolic fields).

    Returns
    -------
    dict
        ``weight`` ``(H + 1, 2)`` (slot 0 the smaller slope), ``centre`` (absolute column
        position ``x0 + mean displacement``) and ``width`` (standard deviation of the ray's
        weight about its centre), each ``(H + 1, 2)``.  The centres carry the march's
        first-moment offset (:func:`moments`): exact for a constant field with the linear
        modes, off by a fraction of a cell with the default limiter.
    """
    w = ray_components(stress, slopes)
    dx = displacement(w.shape[1], x0)
    weight = w.sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        mean = np.einsum("hlr,l->hr", w, dx) / weight
        var = np.einsum("hlr,l->hr", w, dx * dx) / weight - mean * mean
    return {"weight": weight, "centre": x0 + mean, "width": np.sqrt(np.maximum(var, 0.0))}
