"""The d = 3 depth march: the point-load response of a slab of three-row constraints.

Layout: ``p_field`` of shape ``(L_x, L_y, H, 3, 3, 3, 3)``, axes 0, 1 = x, y (periodic, unit
cells), axis 2 = depth z (row 0 at the loaded surface); ``p_ijkl = eps_ija q_akl``.  With the
traction ``t = (s_xz, s_yz, s_zz)`` on horizontal planes, the three constraints fix the
in-plane stresses ``tau = (s_xx, s_yy, s_xy) = M t``, ``M = -Q_tt^{-1} Q_tn`` (a 3 x 3
inversion per cell; ``Q_tt`` the constraints' coefficients on ``tau``), and force balance is
``d_z t + d_x (A t) + d_y (B t) = 0`` with ``A t = (s_xx, s_xy, s_xz)``,
``B t = (s_xy, s_yy, s_yz)``.  The march is hyperbolic along the axes when ``A`` and ``B`` have
real eigenvalues (the characteristic slopes ``dx/dz``, ``dy/dz``) and complete eigenvectors;
fields that are not are refused.  Scheme: :mod:`rgflow.kernels.response_march3` (dimension-split
f-wave sweeps, each split on the eigenvectors of the interface's mean matrix).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Final

import numpy as np

from rgflow import representation as rep
from rgflow.errors import InputError, MixedTypeFieldError, NearHorizontalCharacteristicError
from rgflow.kernels import response_march3 as _k3
from rgflow.response.fields import MAX_SUBSTEPS, NAMED_CELLS
from rgflow.response.functionals import displacement
from rgflow.response.march import LIMITERS

#: ``|det Q_tt|`` (rows orthonormal) below this: the constraints do not fix the in-plane
#: stresses from the traction (the d = 3 analogue of ``q_xx = 0``).
TANGENTIAL_TOL: Final = 1e-8
#: Eigenvalues with ``|imag| > this (1 + |real|)`` are complex: not hyperbolic along the axis.
COMPLEX_TOL: Final = 1e-9
#: Eigenvector matrices with a condition number above this are treated as incomplete.
CONDITION_TOL: Final = 1e8
#: Horizontal directions at which hyperbolicity is checked (angles k pi / n in [0, pi)): the
#: axes alone do not suffice (a field can have real slopes along x and y and complex ones
#: along a diagonal, and its split march would then run without being well posed).
DIRECTIONS: Final = 16
_WEIGHTS = np.array([1.0, 1.0, 1.0, math.sqrt(2.0), math.sqrt(2.0), math.sqrt(2.0)])
#: Mandel columns of the in-plane stresses (xx, yy, xy) and of the traction (xz, yz, zz).
_TANGENTIAL = [0, 1, 5]
_NORMAL = [4, 3, 2]


def _cells(mask: np.ndarray) -> str:
    where = np.argwhere(mask)
    named = ", ".join("(" + ", ".join(str(int(v)) for v in w) + ")" for w in where[:NAMED_CELLS])
    return named + (f" and {len(where) - NAMED_CELLS} more" if len(where) > NAMED_CELLS else "")


def traction_map(p_field, name: str = "p_field") -> np.ndarray:
    """``M`` ``(L_x, L_y, H, 3, 3)`` with ``(s_xx, s_yy, s_xy) = M (s_xz, s_yz, s_zz)`` per cell.

    Raises
    ------
    InputError
        Wrong shape, non-finite or non-symmetric input, dependent rows.
    NearHorizontalCharacteristicError
        Cells whose constraints do not fix the in-plane stresses (``|det Q_tt|`` small).
    """
    shape = np.shape(p_field)
    if len(shape) != 7 or shape[3:] != (3, 3, 3, 3):
        raise InputError(
            f"{name}: expected shape (L_x, L_y, H, 3, 3, 3, 3) (x, y, depth, d = 3 tensor), "
            f"got {shape}"
        )
    if min(shape[:3]) < 1:
        raise InputError(f"{name}: every grid axis needs at least one cell, got {shape}")
    arr = rep.validate_p(p_field, name)
    rows = rep.canonical_rows(rep.p_to_rows(arr), name)  # orthonormal (L_x, L_y, H, 3, 6)
    coeff = rows * _WEIGHTS  # coefficients on (xx, yy, zz, yz, xz, xy) stress components
    tt = coeff[..., _TANGENTIAL]
    tn = coeff[..., _NORMAL]
    det = np.linalg.det(tt)
    bad = ~(np.abs(det) > TANGENTIAL_TOL)
    if bad.any():
        raise NearHorizontalCharacteristicError(
            f"{name}: at cells (x, y, z) {_cells(bad)} the constraints do not fix the in-plane "
            f"stresses (|det Q_tt| <= {TANGENTIAL_TOL:g}): characteristics horizontal"
        )
    return -np.linalg.solve(tt, tn)


def flux_matrices(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cell matrices ``A``, ``B`` (``..., 3, 3``) of the x and y fluxes from ``M``."""
    a = np.zeros(m.shape)
    b = np.zeros(m.shape)
    a[..., 0, :] = m[..., 0, :]  # s_xx
    a[..., 1, :] = m[..., 2, :]  # s_xy
    a[..., 2, 0] = 1.0  # s_xz
    b[..., 0, :] = m[..., 2, :]  # s_xy
    b[..., 1, :] = m[..., 1, :]  # s_yy
    b[..., 2, 1] = 1.0  # s_yz
    return a, b


def complex_directions(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Boolean mask of cells whose ``cos(t) A + sin(t) B`` has complex eigenvalues for one of
    the :data:`DIRECTIONS` angles ``t`` (the discriminant of the characteristic cubic < 0)."""
    angles = np.pi * np.arange(DIRECTIONS) / DIRECTIONS
    extra = (None,) * (a.ndim - 2)
    cos = np.cos(angles)[(slice(None),) + extra + (None, None)]
    sin = np.sin(angles)[(slice(None),) + extra + (None, None)]
    n = cos * a[None] + sin * b[None]
    tr = np.trace(n, axis1=-2, axis2=-1)
    tr2 = np.einsum("...ij,...ji->...", n, n)
    det = np.linalg.det(n)
    # lambda^3 + c2 lambda^2 + c1 lambda + c0
    c2, c1, c0 = -tr, 0.5 * (tr * tr - tr2), -det
    disc = 18 * c2 * c1 * c0 - 4 * c2**3 * c0 + c2**2 * c1**2 - 4 * c1**3 - 27 * c0**2
    scale = (1.0 + np.abs(n).max(axis=(-1, -2))) ** 6
    return (disc < -COMPLEX_TOL * scale).any(axis=0)


def hyperbolic_cells(p_field) -> np.ndarray:
    """``(L_x, L_y, H)`` mask of the cells that fix their in-plane stresses and have real
    characteristic slopes in every checked horizontal direction (a type map for d = 3)."""
    arr = rep.validate_p(p_field, "p_field")
    rows = rep.canonical_rows(rep.p_to_rows(arr), "p_field") * _WEIGHTS
    tt = rows[..., _TANGENTIAL]
    ok = np.abs(np.linalg.det(tt)) > TANGENTIAL_TOL
    safe = np.where(ok[..., None, None], tt, np.eye(3))
    a, b = flux_matrices(-np.linalg.solve(safe, rows[..., _NORMAL]))
    return ok & ~complex_directions(a, b)


def check_directions(a: np.ndarray, b: np.ndarray, row: int, name: str) -> None:
    """Refuse a row whose cells have complex slopes in some horizontal direction."""
    bad = complex_directions(a, b)
    if bad.any():
        where = np.argwhere(bad)[:NAMED_CELLS]
        cells = ", ".join(f"({int(i)}, {int(j)}, {row})" for i, j in where)
        raise MixedTypeFieldError(
            f"{name}: not hyperbolic: complex characteristic slopes in some horizontal "
            f"direction at cells (x, y, z) {cells} ({int(bad.sum())} in row {row}); the d = 3 "
            "march needs real slopes in every direction"
        )


def _interfaces(mean: np.ndarray, axis_name: str, row: int, name: str):
    """Sorted real speeds, eigenvectors and inverses of interface matrices ``(Lx, Ly, 3, 3)``."""
    values, vectors = np.linalg.eig(mean)
    complex_ = np.abs(values.imag) > COMPLEX_TOL * (1.0 + np.abs(values.real))
    bad = complex_.any(axis=-1)
    if not bad.any():
        cond = np.linalg.cond(vectors.real)
        bad = ~(cond < CONDITION_TOL)
    if bad.any():
        where = np.argwhere(bad)[:NAMED_CELLS]
        cells = ", ".join(f"({int(i)}, {int(j)}, {row})" for i, j in where)
        raise MixedTypeFieldError(
            f"{name}: not hyperbolic along {axis_name} (complex or defective characteristic "
            f"slopes d{axis_name}/dz) at interfaces beside cells (x, y, z) {cells}; the d = 3 "
            "march needs real slopes with complete eigenvectors along both axes"
        )
    values, vectors = values.real, vectors.real
    order = np.argsort(values, axis=-1)
    values = np.take_along_axis(values, order, axis=-1)
    vectors = np.take_along_axis(vectors, order[..., None, :], axis=-1)
    return (np.ascontiguousarray(values), np.ascontiguousarray(vectors),
            np.ascontiguousarray(np.linalg.inv(vectors)))  # fmt: skip


@dataclass(frozen=True)
class Response3:
    """Stress of a d = 3 slab under a point load.

    Attributes
    ----------
    stress : numpy.ndarray, shape (H + 1, L_x, L_y, 3, 3)
        Stress tensor (indices x, y, z) on each horizontal plane in each column.
    method : str
        ``"march"``.
    x0 : tuple of int
        Load column ``(x0, y0)``.
    force : tuple of float
        ``(F_x, F_y, F_z)``.
    substeps : numpy.ndarray, shape (H,)
        Split sub-steps per row.
    details : dict
    """

    stress: np.ndarray
    method: str
    x0: tuple[int, int]
    force: tuple[float, float, float]
    substeps: np.ndarray
    details: dict = field(default_factory=dict)

    @property
    def depth(self) -> int:
        return int(self.stress.shape[0] - 1)

    def _displacements(self) -> tuple[np.ndarray, np.ndarray]:
        return (displacement(self.stress.shape[1], self.x0[0]),
                displacement(self.stress.shape[2], self.x0[1]))  # fmt: skip

    @property
    def row_sums(self) -> np.ndarray:
        """``(sum s_xz, sum s_yz, sum s_zz, sum (s_xx + s_yy))`` per plane ``(H + 1, 4)``."""
        s = self.stress
        return np.stack([s[..., 0, 2].sum((1, 2)), s[..., 1, 2].sum((1, 2)),
                         s[..., 2, 2].sum((1, 2)),
                         (s[..., 0, 0] + s[..., 1, 1]).sum((1, 2))], -1)  # fmt: skip

    @property
    def m2(self) -> np.ndarray:
        """``M2(z) = sum ((x - x0)^2 + (y - y0)^2) s_zz``; ``d^2 M2/dz^2 = 2 sum (s_xx + s_yy)``."""
        dx, dy = self._displacements()
        r2 = dx[:, None] ** 2 + dy[None, :] ** 2
        return np.einsum("hxy,xy->h", self.stress[..., 2, 2], r2)


def march_d3(
    p_field,
    x0,
    force=(0.0, 0.0, 1.0),
    *,
    limiter: str = "vanleer",
    max_substeps: int = MAX_SUBSTEPS,
    courant: float = 0.9,
    name: str = "p_field",
) -> Response3:
    """Point-load response of a d = 3 hyperbolic slab by the split depth march.

    Parameters
    ----------
    p_field : array_like, shape (L_x, L_y, H, 3, 3, 3, 3)
    x0 : (int, int)
        Load column.
    force : (float, float, float)
        ``(F_x, F_y, F_z)``, the traction ``(s_xz, s_yz, s_zz)`` of the load column.
    limiter, max_substeps
        As in :func:`rgflow.response.point_load`.
    courant : float
        Largest Courant number of a sweep, in (0, 1]: a row with slopes up to ``s`` takes
        ``ceil(s / courant)`` sub-steps.  At 1 a constant FPA field is shifted exactly, but
        the split scheme then decouples the lattice parities (a checkerboard inside the cone);
        below 1 it does not, at the price of numerical diffusion (default 0.9).

    Returns
    -------
    Response3

    Raises
    ------
    MixedTypeFieldError
        Interfaces whose slopes along x or y are complex (or eigenvectors incomplete).
    NearHorizontalCharacteristicError
        In-plane stresses not fixed by the constraints, or slopes above ``max_substeps``.
    InputError
        Bad shapes, non-finite input, a bad load.
    """
    if limiter not in LIMITERS:
        raise InputError(f"limiter: expected one of {', '.join(LIMITERS)}, got {limiter!r}")
    if isinstance(max_substeps, bool) or not isinstance(max_substeps, (int, np.integer)) or (
        max_substeps < 1
    ):
        raise InputError(f"max_substeps: must be an integer >= 1, got {max_substeps!r}")
    if not (isinstance(courant, (int, float)) and 0.0 < float(courant) <= 1.0):
        raise InputError(f"courant: must be a number in (0, 1], got {courant!r}")
    m = traction_map(p_field, name)
    nx, ny, nz = m.shape[:3]
    try:
        ix, iy = (int(v) for v in x0)
        ok = all(float(v) == int(v) for v in x0)
    except (TypeError, ValueError):
        ok = False
    if not ok or not (0 <= ix < nx and 0 <= iy < ny):
        raise InputError(f"x0: the load column must be a pair of integers in "
                         f"0..{nx - 1} x 0..{ny - 1}, got {x0!r}")  # fmt: skip
    try:
        load = tuple(float(v) for v in force)
    except (TypeError, ValueError):
        load = ()
    if len(load) != 3 or not all(math.isfinite(v) for v in load) or not any(load):
        raise InputError(f"force: d = 3 needs three finite numbers (F_x, F_y, F_z), not all "
                         f"zero; got {force!r}")  # fmt: skip
    fa, fb = flux_matrices(m)
    t = np.zeros((nx, ny, 3))
    t[ix, iy] = load
    planes = np.empty((nz + 1, nx, ny, 3))
    planes[0] = t
    substeps = np.empty(nz, dtype=np.int64)
    parity = 0
    for j in range(nz):
        a, b = np.ascontiguousarray(fa[:, :, j]), np.ascontiguousarray(fb[:, :, j])
        check_directions(a, b, j, name)
        sx, rx, inv_x = _interfaces(0.5 * (a + np.roll(a, 1, axis=0)), "x", j, name)
        sy, ry, inv_y = _interfaces(0.5 * (b + np.roll(b, 1, axis=1)), "y", j, name)
        speed = max(float(np.abs(sx).max()), float(np.abs(sy).max())) / float(courant)
        if not speed <= max_substeps:
            raise NearHorizontalCharacteristicError(
                f"{name}: characteristic slopes up to {speed * courant:.3g} in row z = {j} need "
                f"more than max_substeps = {max_substeps} sub-steps at Courant number "
                f"{courant:g} (characteristics too close to horizontal)"
            )
        substeps[j] = max(1, math.ceil(speed - 1e-12))
        parity = _k3.march_row_d3(t, a, b, sx, rx, inv_x, sy, ry, inv_y, int(substeps[j]),
                                  parity, LIMITERS[limiter])  # fmt: skip
        planes[j + 1] = t
    stress = np.empty((nz + 1, nx, ny, 3, 3))
    rows = np.concatenate([[0], np.arange(nz)])
    tau = np.einsum("xyhab,hxyb->hxya", m[:, :, rows], planes)
    stress[..., 0, 0], stress[..., 1, 1], stress[..., 2, 2] = tau[..., 0], tau[..., 1], planes[
        ..., 2]
    stress[..., 0, 1] = stress[..., 1, 0] = tau[..., 2]
    stress[..., 0, 2] = stress[..., 2, 0] = planes[..., 0]
    stress[..., 1, 2] = stress[..., 2, 1] = planes[..., 1]
    details = {"limiter": limiter, "splitting": "x and y sweeps, order alternating per sub-step",
               "interfaces": "eigenvectors of the mean of the two cells' matrices"}  # fmt: skip
    return Response3(stress, "march", (ix, iy), load, substeps, details)
