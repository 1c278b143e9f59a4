"""``point_load``: the response of a slab of local constraints to a point load on its surface."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final, Literal

import numpy as np

from rgflow import representation as rep
from rgflow.errors import InputError, MixedTypeFieldError
from rgflow.response import elliptic, functionals, march
from rgflow.response.fields import (
    MAX_SUBSTEPS,
    check_load,
    check_shape,
    field_type,
    plane_stress,
    validate_field,
)
from rgflow.response.march3 import march_d3

Method = Literal["auto", "march", "elliptic"]
METHODS: Final = ("auto", "march", "elliptic")


@dataclass(frozen=True)
class Response:
    """Stress of a slab under a point load, with its functionals.

    Attributes
    ----------
    stress : numpy.ndarray, shape (H + 1, L, 2, 2)
        Stress tensor (indices x, z) on each horizontal plane ``z = 0..H`` in each column;
        plane 0 carries the load.
    method : {"march", "elliptic"}
        Which problem was solved.
    types : numpy.ndarray, shape (L, H)
        Propagation type of every cell (``rgflow.representation`` codes: -1 hyperbolic,
        0 parabolic, 1 elliptic).
    x0 : int
        Load column.
    force : tuple of float
        ``(F_x, F_z)``.
    slopes : numpy.ndarray or None, shape (H, L, 2)
        Sorted characteristic slopes ``dx/dz`` of each cell (hyperbolic fields).
    substeps : numpy.ndarray or None, shape (H,)
        March sub-steps per row (hyperbolic fields).
    details : dict
        Scheme parameters (limiter, boundary conditions).
    """

    stress: np.ndarray
    method: str
    types: np.ndarray
    x0: int
    force: tuple[float, float]
    slopes: np.ndarray | None = None
    substeps: np.ndarray | None = None
    details: dict = field(default_factory=dict)

    @property
    def depth(self) -> int:
        """Number of rows ``H``."""
        return int(self.stress.shape[0] - 1)

    @property
    def width(self) -> int:
        """Number of columns ``L`` (the period)."""
        return int(self.stress.shape[1])

    @property
    def row_sums(self) -> np.ndarray:
        """``(sum s_xx, sum s_xz, sum s_zz)`` per plane, ``(H + 1, 3)``."""
        return functionals.row_sums(self.stress)

    @property
    def m2(self) -> np.ndarray:
        """Second moment ``M2(z) = sum (x - x0)^2 s_zz`` per plane (before wrap-around)."""
        return functionals.second_moment(self.stress, self.x0)

    @property
    def centre(self) -> np.ndarray:
        """Centre ``x0 + M1 / M0`` of ``s_zz`` on every plane."""
        m0, m1, _ = functionals.moments(self.stress, self.x0)
        return self.x0 + m1 / m0

    @property
    def negative_mass(self) -> np.ndarray:
        """``sum max(-s_zz, 0)`` per plane."""
        return functionals.negative_mass(self.stress)

    def profiles(self, width: float = 0.0) -> np.ndarray:
        """``s_zz`` of every plane smoothed by a Gaussian of ``width`` cells, ``(H + 1, L)``."""
        return functionals.smoothed_profiles(self.stress, width)

    @property
    def rays(self) -> dict[str, np.ndarray]:
        """Ray weights, centres and widths ``(H + 1, 2)`` (march only; see
        :func:`rgflow.response.functionals.rays`)."""
        if self.slopes is None:
            raise InputError("rays: defined for hyperbolic fields (method 'march') only")
        return functionals.rays(self.stress, self.slopes, self.x0)


def point_load(
    p_field,
    x0,
    force=(0.0, 1.0),
    method: Method = "auto",
    *,
    limiter: str = march.DEFAULT_LIMITER,
    max_substeps: int = MAX_SUBSTEPS,
):
    """Response of a slab of local constraints to a point load on its surface.

    d = 2 is documented here; a d = 3 field ``(L_x, L_y, H, 3, 3, 3, 3)`` is marched by
    :func:`rgflow.response.march3.march_d3` (``x0 = (x0, y0)``, ``force = (F_x, F_y, F_z)``;
    the default ``(0, 1)`` means the unit normal load in either dimension) and returns a
    :class:`rgflow.response.march3.Response3`.

    Parameters
    ----------
    p_field : array_like, shape (L, H, 2, 2, 2, 2)
        Full constraint tensor of each cell; axis 0 = x (periodic, ``L`` unit cells), axis 1 =
        depth (``H`` rows, row 0 at the loaded surface).
    x0 : int
        Column of the load, ``0 <= x0 < L``.
    force : (float, float)
        ``(F_x, F_z)``, the traction ``(s_xz, s_zz)`` of column ``x0`` on the surface plane.
    method : {"auto", "march", "elliptic"}
        ``"march"``: hyperbolic fields, a Cauchy problem in depth (both traction components on
        the surface, nothing at the bottom).  ``"elliptic"``: elliptic fields, the sum of two
        boundary-value problems, one traction component prescribed on each boundary
        (:data:`rgflow.response.elliptic.PROBLEMS`): ``F_z`` as the surface normal traction
        over a frictionless base, ``F_x`` as the surface shear over a base free of normal
        traction; the other surface component is the solution's zero-net reaction (the
        conjugate tail of the half-space point force).  ``"auto"`` picks by the field's type.
    limiter : {"vanleer", "mc", "unlimited", "none"}
        Wave limiter of the march (``"none"``: first-order upwind).  The limited march is not
        additive in the load (measured defect 1 % at near-FPA eps 0.01, 3-4 % at eps 0.1:
        :data:`rgflow.response.march.SUPERPOSITION_DEFECT`); ``"unlimited"`` (Lax-Wendroff)
        and ``"none"`` are linear to rounding (``"unlimited"``: stable, but oscillatory).  The
        limiters also break the first-moment rule ``M1 = F_x z`` by a fraction of a cell
        (:data:`rgflow.response.march.FIRST_MOMENT_OFFSET`).
    max_substeps : int
        Largest number of march sub-steps per row (``ceil(max |dx/dz|)``).

    Returns
    -------
    Response (d = 2) or Response3 (d = 3)

    Raises
    ------
    MixedTypeFieldError
        Cells of more than one type, or parabolic cells (neither problem is well posed).
    NearHorizontalCharacteristicError
        A hyperbolic cell with ``|dx/dz| > max_substeps``.
    InputError
        Bad shapes, non-finite input, a method that does not fit the field's type.

    Examples
    --------
    >>> import numpy as np, rgflow
    >>> from rgflow.response import point_load
    >>> q = np.array([[[1.0, 0.0], [0.0, -1.0]]])          # FPA: slopes +-1
    >>> field = np.broadcast_to(rgflow.q_to_p(q), (64, 16, 2, 2, 2, 2))
    >>> r = point_load(field, 32)
    >>> r.method, float(r.stress[16, 16, 1, 1]), float(r.stress[16, 48, 1, 1])
    ('march', 0.5, 0.5)
    """
    try:
        ndim = np.ndim(p_field)
    except ValueError:  # ragged nested sequences
        ndim = -1  # refused by check_shape below
    if ndim == 7:  # d = 3: (L_x, L_y, H, 3, 3, 3, 3)
        if method not in ("auto", "march"):
            raise InputError(f"method: d = 3 has the depth march only, got {method!r}")
        try:
            components = tuple(force)
        except TypeError:
            raise InputError(
                f"force: expected three numbers (F_x, F_y, F_z) for a d = 3 field, got {force!r}"
            ) from None
        load = (0.0, 0.0, float(components[1])) if components == (0.0, 1.0) else components
        return march_d3(p_field, x0, load, limiter=limiter, max_substeps=max_substeps)
    n_cols = check_shape(p_field)[0]  # the field before the load column it bounds
    x0, force = check_load(x0, force, n_cols)
    surface = np.zeros((n_cols, 2))
    surface[x0] = force
    return surface_load(p_field, surface, method, x0=x0, limiter=limiter,
                        max_substeps=max_substeps)  # fmt: skip


def surface_load(
    p_field,
    traction,
    method: Method = "auto",
    *,
    x0: int | None = None,
    limiter: str = march.DEFAULT_LIMITER,
    max_substeps: int = MAX_SUBSTEPS,
) -> Response:
    """Response of a slab (d = 2) to a distributed load on its surface (linear in the load).

    Parameters
    ----------
    p_field : array_like, shape (L, H, 2, 2, 2, 2)
        As in :func:`point_load`.
    traction : array_like, shape (L, 2)
        ``(s_xz, s_zz)`` of every column on the surface plane (for ``"elliptic"``: the point
        parts of the surface traction, each component the load of its own boundary-value
        problem).
    method, limiter, max_substeps
        As in :func:`point_load`.
    x0 : int, optional
        Origin of the moments (default: the column of the largest ``|s_zz|``).

    Returns
    -------
    Response
        ``force`` is the total ``(sum s_xz, sum s_zz)`` of the load.
    """
    if method not in METHODS:
        raise InputError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    if isinstance(max_substeps, bool) or not isinstance(max_substeps, (int, np.integer)) or (
        max_substeps < 1
    ):
        raise InputError(f"max_substeps: must be an integer >= 1, got {max_substeps!r}")
    cells = validate_field(p_field)
    n_cols = cells.shape[0]
    try:
        surface = np.array(traction, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"traction: expected a real array of shape ({n_cols}, 2)") from None
    if surface.shape != (n_cols, 2) or not np.all(np.isfinite(surface)):
        raise InputError(
            f"traction: expected finite values of shape ({n_cols}, 2), got {surface.shape}"
        )
    if not np.any(surface):
        raise InputError("traction: the load is zero everywhere")
    if x0 is None:
        x0 = int(np.argmax(np.abs(surface[:, 1])))
    x0, _ = check_load(x0, (0.0, 1.0), n_cols)
    force = (float(surface[:, 0].sum()), float(surface[:, 1].sum()))
    kind = field_type(cells)
    wanted = {rep.HYPERBOLIC: "march", rep.ELLIPTIC: "elliptic"}[kind]
    if method == "auto":
        method = wanted
    if method != wanted:
        raise MixedTypeFieldError(
            f"method: {method!r} is not well posed for this {rep.PROPAGATION_NAMES[kind]} "
            f"field; use {wanted!r} (or 'auto')"
        )
    if method == "march":
        planes, slopes, substeps = march.march_traction(
            cells, surface, limiter=limiter, max_substeps=int(max_substeps)
        )
        details = {"limiter": limiter, "surface": "both traction components given",
                   "bottom": "none (Cauchy problem in depth)"}  # fmt: skip
        return Response(plane_stress(cells, planes), "march", cells.types, x0, force,
                        slopes, substeps, details)  # fmt: skip
    planes = elliptic.solve_traction(cells, surface[:, 1], surface[:, 0])
    used = [name for name, col in (("normal", 1), ("tangential", 0)) if np.any(surface[:, col])]
    details = {"problems": used,
               **{side: "; ".join(f"{name} load: {elliptic.PROBLEMS[name][side]}" for name in used)
                  for side in ("surface", "bottom")}}  # fmt: skip
    return Response(plane_stress(cells, planes), "elliptic", cells.types, x0, force,
                    None, None, details)  # fmt: skip
