"""Measured stress of a packing with contact forces, and the constraint tested against it.

Pure numerics.  Conventions (forces: :mod:`rgflow.grains.packing`):

* Love-Weber stress of grain ``g``: ``sigma^g = (1 / A_g) sum_c (x_c - x_g) (x) F_c^g`` over
  its contacts (and wall forces), ``F_c^g`` the force on ``g`` at the contact point ``x_c``.
  Sign: continuum mechanics, tension positive, so a compressed packing has ``tr sigma < 0``
  and pressure ``P = -tr(sigma) / 2``.  The antisymmetric part of the sum is the net torque
  on the grain (``S_xy - S_yx = sum (x_c - x_g) x F``, see :func:`force_balance`), zero in
  equilibrium; :func:`love_weber_stress` returns the full tensor so that this can be seen.
  ``A_g`` is the disk area ``pi r^2`` by default: then ``sigma^g`` is exactly the mean stress
  inside the grain (divergence theorem with point loads).
* Coarse cells: ``Sigma_cell = (1 / A_cell) sum_{g in cell} A_g sigma^g`` (the sum of the
  grains' first moments over the cell area, voids included).
* Residual of a constraint ``q`` against a stress ``s`` (symmetric parts):
  ``|q : s| / (|q| |s|)`` with Frobenius norms, in ``[0, 1]``; blind to the sign of ``q``
  (the sign of eq. 2 is a convention, :mod:`rgflow.grains.constraints`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rgflow.errors import InputError
from rgflow.grains.packing import Packing, PackingError, minimum_image


def _first_moments(packing: Packing) -> np.ndarray:
    """``S^g = sum_c (x_c - x_g) (x) F_c^g`` ``(G, 2, 2)``, contacts and wall forces."""
    f = packing.contact_forces()
    a, b = packing.contact_grains[:, 0], packing.contact_grains[:, 1]
    pts = packing.contact_points
    ra = minimum_image(pts - packing.centroids[a], packing.cell)
    rb = minimum_image(pts - packing.centroids[b], packing.cell)
    S = np.zeros((packing.n_grains, 2, 2))
    np.add.at(S, a, ra[:, :, None] * f[:, None, :])
    np.add.at(S, b, rb[:, :, None] * (-f)[:, None, :])
    if packing.wall_grains is not None and packing.wall_grains.size:
        w = packing.wall_grains
        rw = minimum_image(packing.wall_points - packing.centroids[w], packing.cell)
        np.add.at(S, w, rw[:, :, None] * packing.wall_forces[:, None, :])
    return S


def grain_areas(packing: Packing) -> np.ndarray:
    """Disk areas ``pi r^2`` ``(G,)``."""
    if packing.radii is None:
        raise PackingError("packing: carries no radii, so grain areas are unknown; pass areas=")
    return np.pi * packing.radii**2


def love_weber_stress(packing: Packing, areas=None) -> np.ndarray:
    """Love-Weber stress of every grain ``(G, 2, 2)`` (full tensor; module doc for signs).

    Parameters
    ----------
    packing : Packing
        With contact forces.
    areas : array_like, shape (G,), optional
        Normalising area of each grain (default the disk area ``pi r^2``).
    """
    A = grain_areas(packing) if areas is None else np.asarray(areas, dtype=float)
    if A.shape != (packing.n_grains,) or np.any(~(A > 0)):
        raise InputError(f"areas: expected {packing.n_grains} positive areas")
    return _first_moments(packing) / A[:, None, None]


@dataclass(frozen=True)
class ForceBalance:
    """Net force and torque on every grain against the typical contact force.

    Attributes
    ----------
    net_force : numpy.ndarray, shape (G, 2)
    net_torque : numpy.ndarray, shape (G,)
        ``sum_c (x_c - x_g) x F_c`` (z component).
    force_scale : float
        Mean magnitude of the contact force vectors.
    force_residual : numpy.ndarray, shape (G,)
        ``|net_force| / force_scale``.
    torque_residual : numpy.ndarray, shape (G,)
        ``|net_torque| / (force_scale r_g)`` (``r_g`` the radius, or the mean branch length).
    """

    net_force: np.ndarray
    net_torque: np.ndarray
    force_scale: float
    force_residual: np.ndarray
    torque_residual: np.ndarray

    @property
    def worst(self) -> float:
        """Largest force or torque residual of any grain."""
        return float(max(self.force_residual.max(), self.torque_residual.max()))


def force_balance(packing: Packing) -> ForceBalance:
    """Per-grain force and torque balance from the contact (and wall) forces."""
    f = packing.contact_forces()
    a, b = packing.contact_grains[:, 0], packing.contact_grains[:, 1]
    net = np.zeros((packing.n_grains, 2))
    np.add.at(net, a, f)
    np.add.at(net, b, -f)
    if packing.wall_grains is not None and packing.wall_grains.size:
        np.add.at(net, packing.wall_grains, packing.wall_forces)
    S = _first_moments(packing)
    torque = S[:, 0, 1] - S[:, 1, 0]
    scale = float(np.mean(np.linalg.norm(f, axis=1))) if f.size else 0.0
    if not scale > 0:
        raise PackingError("packing: all contact forces vanish; force balance is undefined")
    if packing.radii is not None:
        length = packing.radii
    else:
        pts = packing.contact_points
        arm = np.linalg.norm(minimum_image(pts - packing.centroids[a], packing.cell), axis=1)
        length = np.bincount(a, arm, packing.n_grains) / np.maximum(
            np.bincount(a, minlength=packing.n_grains), 1)
    return ForceBalance(net, torque, scale, np.linalg.norm(net, axis=1) / scale,
                        np.abs(torque) / (scale * length))


def pressure(packing: Packing) -> float:
    """Mean pressure ``-tr(sum_g S^g) / (2 A_box)`` of a periodic packing (force / length)."""
    if packing.cell is None:
        raise PackingError("packing: the pressure needs the periodic box (cell is None)")
    S = _first_moments(packing).sum(axis=0)
    return float(-np.trace(S) / (2.0 * abs(np.linalg.det(packing.cell))))


def symmetric(t: np.ndarray) -> np.ndarray:
    """Symmetric part of ``(..., 2, 2)`` tensors."""
    return 0.5 * (t + np.swapaxes(t, -1, -2))


def constraint_residual(q, sigma) -> np.ndarray:
    """``|q : s| / (|q| |s|)`` row by row (symmetric parts; NaN where either norm is zero).

    Parameters
    ----------
    q, sigma : array_like, shape (..., 2, 2)
    """
    q = symmetric(np.asarray(q, dtype=float))
    s = symmetric(np.asarray(sigma, dtype=float))
    num = np.abs(np.einsum("...ij,...ij->...", q, s))
    den = np.linalg.norm(q, axis=(-2, -1)) * np.linalg.norm(s, axis=(-2, -1))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)


def cell_index(packing: Packing, n_side: int) -> np.ndarray:
    """Coarse cell ``i * n_side + j`` of every grain (``n_side x n_side`` sub-cells of ``cell``)."""
    if packing.cell is None:
        raise PackingError("packing: coarse cells need the periodic box (cell is None)")
    if int(n_side) != n_side or n_side < 1:
        raise InputError(f"n_side: expected an integer >= 1, got {n_side}")
    frac = np.mod(packing.centroids @ np.linalg.inv(packing.cell), 1.0)
    idx = np.minimum((frac * n_side).astype(np.int64), n_side - 1)
    return idx[:, 0] * n_side + idx[:, 1]


def coarse_stress(packing: Packing, n_side: int) -> np.ndarray:
    """Coarse-cell stress ``(n_side^2, 2, 2)`` (module doc), cells as in :func:`cell_index`."""
    idx = cell_index(packing, n_side)
    S = np.zeros((n_side * n_side, 2, 2))
    np.add.at(S, idx, _first_moments(packing))
    return S / (abs(np.linalg.det(packing.cell)) / n_side**2)


def coarse_sum(values: np.ndarray, idx: np.ndarray, n_cells: int) -> np.ndarray:
    """Sum of per-grain ``(G, 2, 2)`` values over cells (e.g. constraints ``q``)."""
    out = np.zeros((n_cells, 2, 2))
    np.add.at(out, idx, values)
    return out


def fit_constraint(stresses) -> tuple[np.ndarray, float]:
    """The constraint ``q`` (unit Frobenius norm) best obeyed by a set of stresses.

    Minimises ``sum_k (q : s_k)^2 / |s_k|^2`` over symmetric ``q`` with ``|q| = 1``: the
    smallest right singular vector of the normalised Mandel rows.

    Returns
    -------
    q : numpy.ndarray, shape (2, 2)
    residual : float
        Root mean square of ``q : s_k / |s_k|`` at the optimum.
    """
    s = symmetric(np.asarray(stresses, dtype=float)).reshape(-1, 2, 2)
    rows = np.stack([s[:, 0, 0], s[:, 1, 1], np.sqrt(2.0) * s[:, 0, 1]], axis=1)
    norms = np.linalg.norm(rows, axis=1)
    rows = rows[norms > 0] / norms[norms > 0, None]
    if rows.shape[0] < 2:
        raise InputError("stresses: need at least two nonzero stresses to fit a constraint")
    _, sv, vt = np.linalg.svd(rows, full_matrices=True)
    v = vt[-1]
    q = np.array([[v[0], v[2] / np.sqrt(2.0)], [v[2] / np.sqrt(2.0), v[1]]])
    res = float(np.sqrt(np.mean((rows @ v) ** 2)))
    return q, res
