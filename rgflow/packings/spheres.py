"""Three-dimensional sphere packings: the contact network, rattlers, Love-Weber stress, balance.

Pure numerics (no engine, no files: the netCDF round trip is in
:mod:`rgflow.packings.importers`).  The two-dimensional :class:`rgflow.grains.Packing` carries
loops and the rotation system of a planar network, which have no analogue here; a
:class:`SpherePacking` is the plain contact network of spheres with vector contact forces.

Conventions (the d = 3 versions of :mod:`rgflow.packings.stress`):

* ``forces[c]`` is the force on grain ``contact_grains[c, 0]`` (the other grain feels minus
  it); ``normal`` is the unit vector from the first grain to the second, so a repulsive
  contact has ``forces[c] . n < 0`` and its normal force ``f_n = -forces[c] . n > 0``.
* Contact point: ``x_a + n (r_a - delta / 2)`` with ``delta = r_a + r_b - |x_b - x_a|``, the
  middle of the overlap (as in d = 2, and the torque arm of LAMMPS's ``pair_style granular``).
* Love-Weber stress of grain ``g``: ``sigma^g = (1 / V_g) sum_c (x_c - x_g) (x) F_c^g`` with
  ``V_g = 4 pi r^3 / 3`` (exactly the mean stress inside the sphere); tension positive, so
  the pressure of a periodic packing is ``P = -tr(sum_g V_g sigma^g) / (3 V_box)``.
* Rattlers: grains with fewer than ``min_contacts`` contacts, removed recursively (removing
  one can leave a neighbour below the bound).  Issue 33 sets ``min_contacts = 3`` in d = 3.
  A frictional sphere can be in equilibrium with two contacts (the two forces along the chord
  joining the contact points), so a removed two-contact grain may carry force: the packing
  keeps every contact and marks the rattlers instead of deleting them, so that the force and
  torque balance of a kept grain is over *all* its contacts, and the coordination ``z`` is
  counted over contacts between kept grains.  The largest force on a removed grain (relative
  to the mean contact force) is recorded as ``rattler_force_fraction``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from rgflow.errors import InputError

__all__ = [
    "SpherePacking",
    "assemble_spheres",
    "contacts_from_spheres",
    "rattler_mask",
    "sphere_balance",
    "sphere_love_weber",
    "sphere_pressure",
]

def _minimum_image(d: np.ndarray, sides: np.ndarray | None) -> np.ndarray:
    if sides is None:
        return d
    return d - sides * np.round(d / sides)


def contacts_from_spheres(positions, radii, cell=None, *, gap_tolerance: float = 0.0
                          ) -> np.ndarray:
    """Pairs ``a < b`` of spheres with ``|x_b - x_a| <= r_a + r_b + gap_tolerance`` ``(C, 2)``.

    ``cell``: diagonal periodic box ``(3, 3)`` (minimum image), or ``None``.
    """
    x = np.asarray(positions, dtype=float)
    r = np.asarray(radii, dtype=float)
    if gap_tolerance < 0:
        raise InputError(f"gap_tolerance: expected >= 0, got {gap_tolerance}")
    reach = 2.0 * float(r.max()) + gap_tolerance
    sides = None
    if cell is None:
        tree = cKDTree(x)
    else:
        box = np.asarray(cell, dtype=float)
        if box.shape != (3, 3) or np.any(box[~np.eye(3, dtype=bool)] != 0):
            raise InputError("cell: expected a diagonal (3, 3) box")
        sides = np.diag(box)
        tree = cKDTree(np.mod(x, sides), boxsize=sides)
    pairs = tree.query_pairs(reach, output_type="ndarray")
    if pairs.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    d = _minimum_image(x[pairs[:, 1]] - x[pairs[:, 0]], sides)
    keep = np.linalg.norm(d, axis=1) <= r[pairs[:, 0]] + r[pairs[:, 1]] + gap_tolerance
    out = np.sort(pairs[keep], axis=1).astype(np.int64)
    return out[np.lexsort((out[:, 1], out[:, 0]))]


def rattler_mask(n_grains: int, pairs: np.ndarray, min_contacts: int = 3) -> np.ndarray:
    """Grains with fewer than ``min_contacts`` contacts among the kept ones, removed recursively.

    Returns
    -------
    numpy.ndarray of bool, shape (G,)
        True for rattlers.
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    keep = np.ones(n_grains, dtype=bool)
    while True:
        live = pairs[keep[pairs[:, 0]] & keep[pairs[:, 1]]]
        deg = np.bincount(live.ravel(), minlength=n_grains)
        low = keep & (deg < min_contacts)
        if not low.any():
            return ~keep
        keep &= ~low


@dataclass(frozen=True)
class SpherePacking:
    """A (periodic or open) packing of spheres with vector contact forces (module doc).

    Attributes
    ----------
    centroids : (G, 3)
    radii : (G,)
    contact_grains : (C, 2) int
    contact_points : (C, 3)
    forces : (C, 3)
        Force on ``contact_grains[:, 0]``.
    rattlers : (G,) bool
    cell : (3, 3) or None
        Diagonal periodic box (rows are lattice vectors).
    grain_ids : (G,) int
    provenance : dict
    """

    centroids: np.ndarray
    radii: np.ndarray
    contact_grains: np.ndarray
    contact_points: np.ndarray
    forces: np.ndarray
    rattlers: np.ndarray
    cell: np.ndarray | None = None
    grain_ids: np.ndarray | None = None
    provenance: dict[str, Any] = field(default_factory=dict)

    dim = 3

    @property
    def n_grains(self) -> int:
        """Number of non-rattler grains."""
        return int(np.sum(~self.rattlers))

    @property
    def n_rattlers(self) -> int:
        return int(np.sum(self.rattlers))

    @property
    def n_contacts(self) -> int:
        """Number of contacts between non-rattler grains."""
        return int(np.sum(self.backbone))

    @property
    def backbone(self) -> np.ndarray:
        """Contacts ``(C,)`` between two non-rattler grains."""
        a, b = self.contact_grains[:, 0], self.contact_grains[:, 1]
        return ~self.rattlers[a] & ~self.rattlers[b]

    @property
    def coordination(self) -> np.ndarray:
        """Contacts of each grain among non-rattlers ``(G,)`` (zero for rattlers)."""
        cg = self.contact_grains[self.backbone]
        return np.bincount(cg.ravel(), minlength=self.centroids.shape[0])

    @property
    def mean_coordination(self) -> float:
        """``z = 2 C / G`` over non-rattler grains and the contacts between them."""
        return 2.0 * self.n_contacts / self.n_grains if self.n_grains else float("nan")

    @property
    def sides(self) -> np.ndarray | None:
        return None if self.cell is None else np.diag(self.cell).copy()

    @property
    def normals(self) -> np.ndarray:
        """Unit vectors ``(C, 3)`` from the first grain of each contact to the second."""
        a, b = self.contact_grains[:, 0], self.contact_grains[:, 1]
        d = _minimum_image(self.centroids[b] - self.centroids[a], self.sides)
        return d / np.linalg.norm(d, axis=1)[:, None]

    @property
    def normal_forces(self) -> np.ndarray:
        """``f_n = -F . n`` ``(C,)`` (positive for repulsion)."""
        return -np.einsum("ci,ci->c", self.forces, self.normals)

    @property
    def tangential_forces(self) -> np.ndarray:
        """Tangential force vectors ``(C, 3)`` on the first grain."""
        n = self.normals
        return self.forces - np.einsum("ci,ci->c", self.forces, n)[:, None] * n


def assemble_spheres(positions, radii, pairs, forces, *, cell=None, ids=None,
                     min_contacts: int = 3, provenance=None) -> SpherePacking:
    """A :class:`SpherePacking` from raw contacts (each unordered pair once), rattlers marked.

    Parameters
    ----------
    positions : (N, 3); radii : (N,); pairs : (K, 2) int
    forces : (K, 3)
        Force on ``pairs[:, 0]``.
    cell : (3, 3), optional
        Diagonal periodic box.
    min_contacts : int
        Rattler bound (module doc).
    """
    x = np.asarray(positions, dtype=float)
    r = np.asarray(radii, dtype=float)
    n = x.shape[0]
    if x.ndim != 2 or x.shape[1] != 3 or r.shape != (n,):
        raise InputError(f"positions, radii: expected shapes (N, 3) and (N,), got {x.shape}, "
                         f"{r.shape}")
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    f = np.asarray(forces, dtype=float).reshape(-1, 3)
    if f.shape[0] != pairs.shape[0]:
        raise InputError(f"forces: expected {pairs.shape[0]} rows, got {f.shape[0]}")
    if pairs.size and (pairs.min() < 0 or pairs.max() >= n or np.any(pairs[:, 0] == pairs[:, 1])):
        raise InputError(f"pairs: indices must be two different grains in 0..{n - 1}")
    key = np.sort(pairs, axis=1)
    if np.unique(key, axis=0).shape[0] != key.shape[0]:
        raise InputError("pairs: a contact is listed twice")
    cel = None if cell is None else np.asarray(cell, dtype=float)
    if cel is not None and (cel.shape != (3, 3) or np.any(cel[~np.eye(3, dtype=bool)] != 0)):
        raise InputError("cell: expected a diagonal (3, 3) box")
    sides = None if cel is None else np.diag(cel)
    a, b = pairs[:, 0], pairs[:, 1]
    d = _minimum_image(x[b] - x[a], sides)
    dist = np.linalg.norm(d, axis=1)
    if np.any(~(dist > 0)):
        raise InputError("positions: two grains of a contact coincide")
    nrm = d / dist[:, None]
    points = x[a] + nrm * (r[a] - 0.5 * (r[a] + r[b] - dist))[:, None]
    if sides is not None:
        points = np.mod(points, sides)
    ratt = rattler_mask(n, pairs, min_contacts)
    prov = dict(provenance or {})
    scale = float(np.mean(np.linalg.norm(f, axis=1))) if f.size else 0.0
    on_ratt = ratt[a] | ratt[b]
    frac = float(np.max(np.linalg.norm(f[on_ratt], axis=1)) / scale) if (
        on_ratt.any() and scale > 0) else 0.0
    prov.update({"grains_in": int(n), "rattlers": int(ratt.sum()), "contacts_in": int(len(a)),
                 "rattler_min_contacts": int(min_contacts), "rattler_force_fraction": frac})
    return SpherePacking(x, r, pairs, points, f, ratt, cel,
                         np.arange(n) if ids is None else np.asarray(ids, dtype=np.int64), prov)


def _first_moments(sp: SpherePacking) -> np.ndarray:
    """``S^g = sum_c (x_c - x_g) (x) F_c^g`` ``(N, 3, 3)`` over every contact of every grain."""
    a, b = sp.contact_grains[:, 0], sp.contact_grains[:, 1]
    ra = _minimum_image(sp.contact_points - sp.centroids[a], sp.sides)
    rb = _minimum_image(sp.contact_points - sp.centroids[b], sp.sides)
    S = np.zeros((sp.centroids.shape[0], 3, 3))
    np.add.at(S, a, ra[:, :, None] * sp.forces[:, None, :])
    np.add.at(S, b, rb[:, :, None] * (-sp.forces)[:, None, :])
    return S


def sphere_love_weber(sp: SpherePacking) -> np.ndarray:
    """Love-Weber stress ``(N, 3, 3)`` of every grain (rattlers included; full tensor)."""
    return _first_moments(sp) / (4.0 * np.pi * sp.radii**3 / 3.0)[:, None, None]


def sphere_pressure(sp: SpherePacking) -> float:
    """``-tr(sum_g S^g) / (3 V_box)`` of a periodic packing (every contact)."""
    if sp.cell is None:
        raise InputError("packing: the pressure needs the periodic box (cell is None)")
    return float(-np.trace(_first_moments(sp).sum(axis=0)) / (3.0 * abs(np.linalg.det(sp.cell))))


@dataclass(frozen=True)
class SphereBalance:
    """Net force and torque of every grain, relative to the mean contact force (and radius)."""

    net_force: np.ndarray
    net_torque: np.ndarray
    force_scale: float
    force_residual: np.ndarray
    torque_residual: np.ndarray
    grains: np.ndarray

    @property
    def worst(self) -> float:
        """Largest force or torque residual over :attr:`grains` (the non-rattlers)."""
        g = self.grains
        return float(max(self.force_residual[g].max(), self.torque_residual[g].max()))


def sphere_balance(sp: SpherePacking) -> SphereBalance:
    """Force and torque balance, every grain, over all its contacts (module doc)."""
    a, b = sp.contact_grains[:, 0], sp.contact_grains[:, 1]
    n = sp.centroids.shape[0]
    net = np.zeros((n, 3))
    np.add.at(net, a, sp.forces)
    np.add.at(net, b, -sp.forces)
    ra = _minimum_image(sp.contact_points - sp.centroids[a], sp.sides)
    rb = _minimum_image(sp.contact_points - sp.centroids[b], sp.sides)
    tq = np.zeros((n, 3))
    np.add.at(tq, a, np.cross(ra, sp.forces))
    np.add.at(tq, b, np.cross(rb, -sp.forces))
    scale = float(np.mean(np.linalg.norm(sp.forces, axis=1))) if sp.forces.size else 0.0
    if not scale > 0:
        raise InputError("packing: all contact forces vanish; force balance is undefined")
    return SphereBalance(net, tq, scale, np.linalg.norm(net, axis=1) / scale,
                         np.linalg.norm(tq, axis=1) / (scale * sp.radii),
                         np.flatnonzero(~sp.rattlers))
