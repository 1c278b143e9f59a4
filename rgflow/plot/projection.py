"""The d = 2 constraint plane: RP^2 drawn as the unit disk (Lambert equal-area projection).

A d = 2 constraint is one symmetric 2x2 matrix ``q`` up to a nonzero factor (sign included), so
its unit Mandel vector ``(q_xx, q_yy, sqrt2 q_xy) / |q|`` is a point of the sphere S^2 up to
the antipodal map: a point of the projective plane RP^2.  We write the unit vector in the
orthonormal basis

    u_iso = (q_xx + q_yy) / sqrt2        (along I / sqrt2, the pressureless point)
    u_1   = (q_xx - q_yy) / sqrt2        (normal-stress-difference deviator)
    u_2   = sqrt2 q_xy                   (shear deviator)

and fix the sign ``u_iso >= 0`` (one hemisphere; on its rim ``u_iso = 0``, antipodal points are
still identified).  Then

* ``chi = u_iso^2 = (tr q)^2 / (2 |q|^2)``: the isotropic fraction;
* ``det q = (u_iso^2 - u_1^2 - u_2^2) / 2 = (2 chi - 1) / 2``: hyperbolic iff ``chi < 1/2``;
* the deviator direction ``phi = atan2(u_2, u_1) = 2 theta``, with ``theta`` the principal-axis
  angle of ``q`` (the direction of the eigenvector of the larger eigenvalue, ``tr q >= 0``).

The hemisphere is drawn with the Lambert azimuthal equal-area projection centred on the
pressureless pole, scaled to the unit disk::

    R = sqrt(1 - u_iso) = sqrt(1 - sqrt(chi)),    (x, y) = R (cos 2 theta, sin 2 theta).

Equal areas on the sphere (the rotation-invariant measure of RP^2) have equal areas in the disk,
so a uniform distribution of constraints is a uniform density in the disk (area fraction of a
region = its measure fraction).  Landmarks: the pressureless point ``q ~ I`` at the centre; the
FPA circle (``chi = 0``, traceless ``q``) is the rim ``R = 1`` (opposite rim points are the same
constraint ``q ~ -q``: principal axes ``theta`` and ``theta + 90 deg``); the parabolic circle
``det q = 0`` (``chi = 1/2``) has radius ``sqrt(1 - 1/sqrt2) = 0.541``; inside it constraints are
elliptic, between it and the rim hyperbolic.  The elliptic cap is 29.3 % of RP^2.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np

from rgflow.errors import InputError

SQRT2: Final = math.sqrt(2.0)
#: Disk radius of the parabolic circle det q = 0 (chi = 1/2).
PARABOLIC_RADIUS: Final = math.sqrt(1.0 - 1.0 / SQRT2)


def _unit_vectors(rows) -> np.ndarray:
    """(N, 3) unit Mandel vectors from d = 2 rows of shape (N, 3), (N, 1, 3) or (3,)."""
    arr = np.asarray(rows, dtype=np.float64)
    if arr.ndim >= 2 and arr.shape[-2:] == (1, 3):
        arr = arr[..., 0, :]
    if arr.shape[-1] != 3:
        raise InputError(
            f"rows: the constraint plane is for d = 2 constraints (Mandel rows of length 3), "
            f"got shape {np.shape(rows)}"
        )
    arr = arr.reshape(-1, 3)
    norm = np.linalg.norm(arr, axis=1)
    if np.any(~np.isfinite(norm)) or np.any(norm == 0):
        raise InputError("rows: every constraint must be finite and nonzero")
    return arr / norm[:, None]


def plane_coordinates(rows) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(u_iso, u_1, u_2)`` of unit d = 2 constraints with the sign fixed by ``u_iso >= 0``."""
    v = _unit_vectors(rows)
    u_iso = (v[:, 0] + v[:, 1]) / SQRT2
    u_1 = (v[:, 0] - v[:, 1]) / SQRT2
    u_2 = v[:, 2].copy()
    sign = np.where(u_iso < 0, -1.0, 1.0)
    return np.abs(u_iso), sign * u_1, sign * u_2


def principal_angle(rows) -> np.ndarray:
    """Principal-axis angle ``theta`` in radians, in ``[0, pi)``, of d = 2 constraints.

    ``theta`` is the direction of the eigenvector of the larger eigenvalue of ``q`` in the gauge
    ``tr q >= 0`` (for traceless ``q`` the two gauges give ``theta`` and ``theta + pi/2``).
    """
    _, u_1, u_2 = plane_coordinates(rows)
    return np.mod(0.5 * np.arctan2(u_2, u_1), np.pi)


def chi_of_rows(rows) -> np.ndarray:
    """Isotropic fraction ``chi = (tr q)^2 / (2 |q|^2)`` of d = 2 constraints."""
    u_iso, _, _ = plane_coordinates(rows)
    return u_iso**2


def radius_of_chi(chi) -> np.ndarray:
    """Disk radius ``R = sqrt(1 - sqrt(chi))`` of the circle of constant ``chi``."""
    return np.sqrt(1.0 - np.sqrt(np.clip(np.asarray(chi, dtype=float), 0.0, 1.0)))


def chi_of_radius(radius) -> np.ndarray:
    """Inverse of :func:`radius_of_chi`: ``chi = (1 - R^2)^2``."""
    return (1.0 - np.asarray(radius, dtype=float) ** 2) ** 2


def to_disk(rows) -> tuple[np.ndarray, np.ndarray]:
    """Disk coordinates ``(x, y)`` of d = 2 constraints (equal-area; see the module docs)."""
    u_iso, u_1, u_2 = plane_coordinates(rows)
    # 1 - u_iso = (u_1^2 + u_2^2) / (1 + u_iso): no cancellation near the pressureless pole
    radius = np.sqrt(np.clip((u_1 * u_1 + u_2 * u_2) / (1.0 + u_iso), 0.0, 1.0))
    phi = np.arctan2(u_2, u_1)
    return radius * np.cos(phi), radius * np.sin(phi)


def from_disk(x, y) -> np.ndarray:
    """Unit Mandel vectors ``(..., 3)`` (with ``u_iso >= 0``) of disk points (inverse map)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    r2 = x * x + y * y
    if np.any(r2 > 1.0 + 1e-12):
        raise InputError("from_disk: points must lie in the closed unit disk")
    u_iso = 1.0 - np.clip(r2, 0.0, 1.0)
    lateral = np.sqrt(np.clip(1.0 - u_iso**2, 0.0, None))
    phi = np.arctan2(y, x)
    u_1, u_2 = lateral * np.cos(phi), lateral * np.sin(phi)
    return np.stack([(u_iso + u_1) / SQRT2, (u_iso - u_1) / SQRT2, u_2], axis=-1)


def polar_edges(n_radial: int, n_angular: int) -> tuple[np.ndarray, np.ndarray]:
    """Equal-area polar bin edges of the unit disk: ``R^2`` and ``phi`` uniformly spaced.

    Every bin has area ``pi / (n_radial n_angular)`` and the rings are circles of constant
    ``chi``, so the histogram is a density of the RP^2 measure up to one constant factor.
    """
    if n_radial < 1 or n_angular < 1:
        raise InputError("bins: need at least one radial and one angular bin")
    r_edges = np.sqrt(np.linspace(0.0, 1.0, n_radial + 1))
    phi_edges = np.linspace(-math.pi, math.pi, n_angular + 1)
    return r_edges, phi_edges


def disk_histogram(rows, n_radial: int = 20, n_angular: int = 48) -> np.ndarray:
    """Counts ``(n_radial, n_angular)`` of constraints in the equal-area polar bins.

    The counts sum to the number of constraints (points on the rim go to the outer ring).
    """
    x, y = to_disk(rows)
    radius2 = np.clip(x * x + y * y, 0.0, 1.0)
    phi = np.arctan2(y, x)
    i = np.minimum((radius2 * n_radial).astype(np.int64), n_radial - 1)
    j = np.minimum(((phi + math.pi) / (2 * math.pi) * n_angular).astype(np.int64), n_angular - 1)
    counts = np.zeros((n_radial, n_angular), dtype=np.int64)
    np.add.at(counts, (i, j), 1)
    return counts
