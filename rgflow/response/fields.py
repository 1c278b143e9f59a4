"""Validation and classification of a d = 2 response field (pure numerics).

Layout (the issue's): ``p_field`` of shape ``(L, H, 2, 2, 2, 2)``, axis 0 = x (periodic, ``L``
cells of unit width), axis 1 = depth z (``H`` rows, row 0 at the loaded surface); the tensor
indices are (x, z).  ``p_ijkl = e_ij q_kl`` (``rgflow.representation``), so the constraint of a
cell is ``q_xx s_xx + 2 q_xz s_xz + q_zz s_zz = 0``.  Internally arrays are ``(H, L)``: one
row of cells per depth.

With the traction ``t = (s_xz, s_zz)`` on horizontal planes, force balance is
``d_z t + d_x (A t) = 0`` with ``A = [[-2 q_xz / q_xx, -q_zz / q_xx], [1, 0]]`` (the flux
``A t = (s_xx, s_xz)`` is the traction on vertical planes); the eigenvalues of ``A``,
``s = (-q_xz +- sqrt(-det q)) / q_xx``, are the characteristic slopes ``dx/dz``, real iff
``det q < 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np

from rgflow import representation as rep
from rgflow.errors import (
    InputError,
    MixedTypeFieldError,
    NearHorizontalCharacteristicError,
)

#: A cell is parabolic when ``|det q| / (|q|_F^2 / 2)`` is below this (1 for FPA and
#: pressureless constraints); near-parabolic hyperbolic cells have nearly equal slopes, whose
#: wave split divides by their difference.
PARABOLIC_TOL: Final = 1e-6
#: Default largest number of march sub-steps per row (a row with slope ``s`` needs
#: ``ceil(|s|)``); beyond it the field is refused as having near-horizontal characteristics.
MAX_SUBSTEPS: Final = 64
#: Cells named in an error message.
NAMED_CELLS: Final = 5


@dataclass(frozen=True)
class Field2:
    """A validated d = 2 response field as per-cell arrays ``(H, L)``."""

    qxx: np.ndarray
    qxz: np.ndarray
    qzz: np.ndarray
    types: np.ndarray  #: (L, H) propagation-type codes (``rgflow.representation``)

    @property
    def shape(self) -> tuple[int, int]:
        """``(L, H)``: columns and rows."""
        return int(self.qxx.shape[1]), int(self.qxx.shape[0])


def check_shape(p_field, name: str = "p_field") -> tuple[int, ...]:
    """The shape ``(L, H, 2, 2, 2, 2)`` of a d = 2 field, ``L, H >= 1`` (checked before
    anything that depends on it, such as the load column).

    Raises
    ------
    InputError
        For anything else (the message names ``name``).
    """
    try:
        shape = np.shape(p_field)
    except ValueError:  # ragged nested sequences
        raise InputError(f"{name}: expected an array of shape (L, H, 2, 2, 2, 2)") from None
    if len(shape) != 6 or shape[2:] != (2, 2, 2, 2):
        hint = (" (a d = 3 field has shape (L_x, L_y, H, 3, 3, 3, 3))"
                if shape[-4:] == (3, 3, 3, 3) else "")  # fmt: skip
        raise InputError(
            f"{name}: expected shape (L, H, 2, 2, 2, 2) (x, depth, d = 2 tensor), got {shape}"
            f"{hint}"
        )
    if min(shape[:2]) < 1:
        raise InputError(f"{name}: needs at least one column and one row, got {shape}")
    return shape


def validate_field(p_field, name: str = "p_field") -> Field2:
    """Check shape ``(L, H, 2, 2, 2, 2)``, finiteness and symmetry; return the cells' ``q``.

    Raises
    ------
    InputError
        For a wrong shape, non-finite entries, a tensor without the symmetries of ``p`` or an
        all-zero cell (the message names ``name``).
    """
    check_shape(p_field, name)
    arr = rep.validate_p(p_field, name)
    q = rep.p_to_q(arr)[..., 0, :, :]  # (L, H, 2, 2)
    scale = np.sqrt(np.einsum("...ij,...ij->...", q, q))
    q = q / scale[..., None, None]  # gauge: unit norm (the march uses ratios only)
    qxx = np.ascontiguousarray(q[..., 0, 0].T)
    qxz = np.ascontiguousarray(q[..., 0, 1].T)
    qzz = np.ascontiguousarray(q[..., 1, 1].T)
    det = qxx * qzz - qxz * qxz
    # |q|_F^2 = 1 after scaling, so det / (1/2) is the scale-free discriminant
    ratio = 2.0 * det
    types = np.where(
        ratio < -PARABOLIC_TOL,
        rep.HYPERBOLIC,
        np.where(ratio > PARABOLIC_TOL, rep.ELLIPTIC, rep.PARABOLIC),
    ).astype(np.int8)
    return Field2(qxx, qxz, qzz, np.ascontiguousarray(types.T))


def _cells(mask_lh: np.ndarray) -> str:
    """Text naming the first cells ``(x, z)`` of a boolean ``(L, H)`` mask."""
    where = np.argwhere(mask_lh)
    named = ", ".join(f"({int(x)}, {int(z)})" for x, z in where[:NAMED_CELLS])
    more = f" and {len(where) - NAMED_CELLS} more" if len(where) > NAMED_CELLS else ""
    return f"{named}{more}"


def field_type(field: Field2, name: str = "p_field") -> int:
    """The single propagation type of the field; refuse mixed or parabolic fields.

    Raises
    ------
    MixedTypeFieldError
        If the cells are not all hyperbolic or all elliptic (parabolic cells included); the
        message names cells ``(x, z)`` of each type present.
    """
    counts = {code: int(np.sum(field.types == code)) for code in rep.PROPAGATION_NAMES}
    present = [code for code, n in counts.items() if n]
    if len(present) == 1 and present[0] != rep.PARABOLIC:
        return present[0]
    parts = [
        f"{counts[code]} {rep.PROPAGATION_NAMES[code]} (e.g. cells (x, z) "
        f"{_cells(field.types == code)})"
        for code in present
    ]
    raise MixedTypeFieldError(
        f"{name}: the point-load response needs all cells hyperbolic (depth march) or all "
        f"elliptic (boundary-value solve); this field has {'; '.join(parts)} "
        f"(parabolic: |det q| / (|q|^2 / 2) < {PARABOLIC_TOL:g})"
    )


def characteristic_slopes(field: Field2) -> np.ndarray:
    """Sorted slopes ``dx/dz`` ``(H, L, 2)`` of a hyperbolic field."""
    root = np.sqrt(np.maximum(-(field.qxx * field.qzz - field.qxz**2), 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        one = (-field.qxz + root) / field.qxx
        two = (-field.qxz - root) / field.qxx
    return np.stack([np.minimum(one, two), np.maximum(one, two)], axis=-1)


def substeps_per_row(
    slopes: np.ndarray, max_substeps: int = MAX_SUBSTEPS, name: str = "p_field"
) -> np.ndarray:
    """Sub-steps of each row (Courant number ``max |s| / n <= 1``); refuse steep rows.

    Raises
    ------
    NearHorizontalCharacteristicError
        If a cell's slope exceeds ``max_substeps`` (``|q_xx|`` too small); names the cells.
    """
    speed = np.max(np.abs(slopes), axis=-1)  # (H, L)
    bad = ~(speed <= max_substeps)  # also catches inf / NaN from q_xx = 0
    if bad.any():
        raise NearHorizontalCharacteristicError(
            f"{name}: characteristics too close to horizontal (|dx/dz| > {max_substeps}, "
            f"i.e. |q_xx| too small) at cells (x, z) {_cells(bad.T)}; the march would need "
            f"more than max_substeps = {max_substeps} sub-steps per row"
        )
    return np.maximum(1, np.ceil(np.max(speed, axis=1) - 1e-12)).astype(np.int64)


def check_load(x0, force, n_cols: int) -> tuple[int, tuple[float, float]]:
    """Validate the load column ``x0`` (integer in ``0..L-1``) and ``force = (F_x, F_z)``."""
    if isinstance(x0, bool) or not isinstance(x0, (int, np.integer)) or not 0 <= x0 < n_cols:
        raise InputError(f"x0: the load column must be an integer in 0..{n_cols - 1}, got {x0!r}")
    try:
        fx, fz = (float(v) for v in force)
    except (TypeError, ValueError):
        raise InputError(f"force: expected two numbers (F_x, F_z), got {force!r}") from None
    if not (math.isfinite(fx) and math.isfinite(fz)) or (fx == 0.0 and fz == 0.0):
        raise InputError(f"force: (F_x, F_z) must be finite and not both zero, got {force!r}")
    return int(x0), (fx, fz)


def plane_stress(field: Field2, traction: np.ndarray) -> np.ndarray:
    """Full stress ``(H + 1, L, 2, 2)`` from the traction ``(H + 1, L, 2)`` on the planes.

    ``s_xx`` on plane ``j`` follows from the constraint of the row above it (row ``j - 1``;
    row 0 for the loaded plane 0): ``s_xx`` is the tangential component, free to jump across
    a plane, so each plane reports the value at the bottom of the row it closes.
    """
    rows = np.concatenate([[0], np.arange(field.qxx.shape[0])])
    qxx, qxz, qzz = field.qxx[rows], field.qxz[rows], field.qzz[rows]
    sxz, szz = traction[..., 0], traction[..., 1]
    out = np.empty(traction.shape[:2] + (2, 2))
    out[..., 0, 0] = -(2.0 * qxz * sxz + qzz * szz) / qxx
    out[..., 0, 1] = sxz
    out[..., 1, 0] = sxz
    out[..., 1, 1] = szz
    return out
