"""Representation of stress constraints ``p_ijkl s_kl = 0`` (pure numerics).

Conventions (shared with ``symbolic``, see :mod:`symbolic.conventions`):

* ``d`` = 2 or 3, ``m = d(d+1)/2`` stress components, ``c = d(d-1)/2`` equations.
* Full tensor ``p`` of shape ``(..., d, d, d, d)``: antisymmetric in ``ij``, symmetric in ``kl``.
* Reduced rows ``q`` of shape ``(..., c, d, d)``: ``p_ijkl = e_ij q_kl`` in d = 2 with
  ``e = [[0, 1], [-1, 0]]``; ``p_ijkl = eps_ija q_akl`` in d = 3.
* Mandel vectors: d = 2 ``(xx, yy, sqrt2 xy)``; d = 3 ``(xx, yy, zz, sqrt2 yz, sqrt2 xz,
  sqrt2 xy)``.  ``q : s`` is a dot product; a constraint is its ``c x m`` matrix of Mandel rows
  (shape ``(..., c, m)``), defined up to the gauge ``Q -> G Q``.
* Gauge-invariant representative: the orthogonal projector onto the row space.
* Canonical gauge: unit norm with the largest-magnitude Mandel component positive (d = 2);
  orthonormal rows by Gram-Schmidt of the given rows (d = 3, unique up to an orthogonal ``G``).
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from scipy.optimize import minimize

from rgflow.errors import InputError
from rgflow.kernels import convert as _convert
from rgflow.kernels import join as _join

SQRT2: Final = math.sqrt(2.0)

#: Rank tolerance: rows whose Gram-Schmidt residual is below this fraction are dependent.
RANK_TOL: Final = 1e-10
#: Relative tolerance for the (anti)symmetry of ``p`` on input.
SYMMETRY_TOL: Final = 1e-10

MANDEL_PAIRS: Final = {
    2: ((0, 0), (1, 1), (0, 1)),
    3: ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)),
}

#: Propagation-type codes returned by :func:`propagation_type` (the sign of ``det q``).
HYPERBOLIC: Final = -1
PARABOLIC: Final = 0
ELLIPTIC: Final = 1
PROPAGATION_NAMES: Final = {HYPERBOLIC: "hyperbolic", PARABOLIC: "parabolic", ELLIPTIC: "elliptic"}


def n_components(dim: int) -> int:
    """Number ``m = d(d+1)/2`` of independent stress components."""
    return dim * (dim + 1) // 2


def n_constraints(dim: int) -> int:
    """Number ``c = d(d-1)/2`` of constraint equations ("one antisymmetric tensor worth")."""
    return dim * (dim - 1) // 2


def _levi_civita(dim: int) -> np.ndarray:
    if dim == 2:
        return np.array([[0.0, 1.0], [-1.0, 0.0]])
    eps = np.zeros((3, 3, 3))
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        eps[i, j, k] = 1.0
        eps[j, i, k] = -1.0
    return eps


def _mandel_weights(dim: int) -> np.ndarray:
    return np.array([1.0 if i == j else SQRT2 for i, j in MANDEL_PAIRS[dim]])


# --------------------------------------------------------------------------------- validation
def dimension_of_p(p: np.ndarray, name: str = "p") -> int:
    """Return ``d`` from the trailing shape ``(d, d, d, d)`` of ``p``; ValueError otherwise."""
    shape = np.shape(p)
    if len(shape) < 4 or shape[-1] not in (2, 3) or len(set(shape[-4:])) != 1:
        raise InputError(
            f"{name}: expected shape (..., d, d, d, d) with d = 2 or 3, got {tuple(shape)}"
        )
    return int(shape[-1])


def validate_p(p, name: str = "p", symmetry_tol: float = SYMMETRY_TOL) -> np.ndarray:
    """Check a full constraint tensor and return it as a float array.

    Raises ``ValueError`` naming ``name`` for a wrong shape, non-finite entries, a tensor not
    antisymmetric in ``ij`` or not symmetric in ``kl`` beyond ``symmetry_tol`` (relative to its
    largest entry), or an all-zero constraint.  Nothing is symmetrised.  (Rows that are not
    ``c`` independent equations are caught by :func:`canonical_rows`.)
    """
    try:
        arr = np.asarray(p, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: expected a real numeric array ({exc})") from None
    dim = dimension_of_p(arr, name)
    flat = np.ascontiguousarray(arr.reshape((-1,) + (dim,) * 4))
    codes = np.empty(flat.shape[0], dtype=np.int8)
    _convert.check_p(flat, symmetry_tol, codes)
    bad = np.flatnonzero(codes)
    if bad.size:
        i = int(bad[0])
        where = f" (first at flat index {i}; {bad.size} member(s) affected)"
        messages = {
            _convert.CODE_NONFINITE: "contains non-finite entries (NaN or inf); all must be finite",
            _convert.CODE_ZERO: "contains an all-zero constraint; every p must be nonzero",
            _convert.CODE_NOT_ANTISYMMETRIC: "not antisymmetric in its first two indices "
            f"(p_ijkl = -p_jikl) within relative tolerance {symmetry_tol:g}",
            _convert.CODE_NOT_SYMMETRIC: "not symmetric in its last two indices "
            f"(p_ijkl = p_ijlk) within relative tolerance {symmetry_tol:g}",
        }
        raise InputError(f"{name}: {messages[int(codes[i])]}{where}")
    return arr


# --------------------------------------------------------------------------------- conversions
def p_to_q(p) -> np.ndarray:
    """Reduced rows ``q`` ``(..., c, d, d)`` of a full tensor ``p`` ``(..., d, d, d, d)``."""
    arr = np.asarray(p, dtype=np.float64)
    dim = dimension_of_p(arr)
    if dim == 2:
        return arr[..., 0, 1, :, :][..., None, :, :].copy()
    # q_a = 1/2 eps_ija p_ij
    return 0.5 * np.einsum("ija,...ijkl->...akl", _levi_civita(3), arr)


def q_to_p(q) -> np.ndarray:
    """Full tensor ``p`` ``(..., d, d, d, d)`` from reduced rows ``q`` ``(..., c, d, d)``."""
    arr = np.asarray(q, dtype=np.float64)
    shape = arr.shape
    if len(shape) < 3 or shape[-1] != shape[-2] or shape[-1] not in (2, 3):
        raise InputError(f"q: expected shape (..., c, d, d) with d = 2 or 3, got {shape}")
    dim = shape[-1]
    if shape[-3] != n_constraints(dim):
        raise InputError(f"q: d = {dim} needs c = {n_constraints(dim)} rows, got shape {shape}")
    if dim == 2:
        return np.einsum("ij,...kl->...ijkl", _levi_civita(2), arr[..., 0, :, :])
    return np.einsum("ija,...akl->...ijkl", _levi_civita(3), arr)


def to_mandel(s) -> np.ndarray:
    """Mandel vector ``(..., m)`` of symmetric tensors ``(..., d, d)`` (off-diagonals x sqrt2)."""
    arr = np.asarray(s, dtype=np.float64)
    dim = arr.shape[-1]
    pairs = MANDEL_PAIRS[dim]
    i = np.array([a for a, _ in pairs])
    j = np.array([b for _, b in pairs])
    return arr[..., i, j] * _mandel_weights(dim)


def from_mandel(v, dim: int | None = None) -> np.ndarray:
    """Symmetric tensors ``(..., d, d)`` from Mandel vectors ``(..., m)``."""
    arr = np.asarray(v, dtype=np.float64)
    m = arr.shape[-1]
    dim = {3: 2, 6: 3}[m] if dim is None else dim
    out = np.zeros(arr.shape[:-1] + (dim, dim))
    w = _mandel_weights(dim)
    for k, (i, j) in enumerate(MANDEL_PAIRS[dim]):
        out[..., i, j] = arr[..., k] / w[k]
        out[..., j, i] = arr[..., k] / w[k]
    return out


def p_to_rows(p) -> np.ndarray:
    """Mandel rows ``(..., c, m)`` of full tensors ``p`` (no gauge fixing, no checks)."""
    arr = np.asarray(p, dtype=np.float64)
    dim = dimension_of_p(arr)
    c, m = n_constraints(dim), n_components(dim)
    flat = np.ascontiguousarray(arr.reshape((-1,) + (dim,) * 4))
    rows = np.empty((flat.shape[0], c, m))
    (_convert.p_to_rows_d2 if dim == 2 else _convert.p_to_rows_d3)(flat, rows)
    return rows.reshape(arr.shape[:-4] + (c, m))


def rows_to_p(rows) -> np.ndarray:
    """Full tensors ``p`` ``(..., d, d, d, d)`` from Mandel rows ``(..., c, m)``."""
    arr = np.asarray(rows, dtype=np.float64)
    m = arr.shape[-1]
    if m not in (3, 6) or arr.ndim < 2 or arr.shape[-2] != {3: 1, 6: 3}[m]:
        raise InputError(f"rows: expected shape (..., 1, 3) or (..., 3, 6), got {arr.shape}")
    dim = {3: 2, 6: 3}[m]
    flat = np.ascontiguousarray(arr.reshape((-1,) + arr.shape[-2:]))
    p = np.empty((flat.shape[0],) + (dim,) * 4)
    (_convert.rows_to_p_d2 if dim == 2 else _convert.rows_to_p_d3)(flat, p)
    return p.reshape(arr.shape[:-2] + (dim,) * 4)


def canonical_rows(rows, name: str = "p", *, copy: bool = True) -> np.ndarray:
    """Canonical gauge of Mandel rows ``(..., c, m)`` (a new array).

    d = 2: unit norm, the largest-magnitude Mandel component positive.  d = 3: rows
    orthonormalised by Gram-Schmidt in their given order.  Raises ``ValueError`` naming
    ``name`` if a constraint is zero or its rows are dependent (relative ``RANK_TOL``).
    ``copy=False`` lets a C-contiguous float64 ``rows`` be rewritten in place (for arrays the
    caller owns, e.g. a freshly drawn ensemble: the copy of a large population costs page
    faults).
    """
    arr = np.array(rows, dtype=np.float64, copy=True if copy else None, order="C")
    c, m = arr.shape[-2:]
    flat = np.ascontiguousarray(arr.reshape(-1, c, m))
    ok = canonicalise_in_place(flat)
    if not np.all(ok):
        bad = int(np.flatnonzero(~ok)[0])
        raise InputError(
            f"{name}: constraint at flat index {bad} is zero or its rows are not "
            f"{c} independent equations (relative tolerance {RANK_TOL:g})"
        )
    return flat.reshape(arr.shape)


def canonicalise_in_place(flat: np.ndarray) -> np.ndarray:
    """Canonical gauge of C-contiguous rows ``(N, c, m)`` in place (the kernels of
    :func:`canonical_rows`); returns ``ok`` ``(N,)``, False where a constraint is zero or its
    rows are dependent (those rows are left as the kernels leave them)."""
    ok = np.empty(flat.shape[0], dtype=np.bool_)
    if flat.shape[-1] == 3:
        work = np.ascontiguousarray(flat[:, 0, :])
        _join.canonicalise_d2(work, ok)
        flat[:, 0, :] = work
    else:
        _join.canonicalise_d3(flat, ok, RANK_TOL)
    return ok


def canonical_p(p, name: str = "p") -> np.ndarray:
    """Full tensors ``p`` rewritten in the canonical gauge (validated first)."""
    arr = validate_p(p, name)
    return rows_to_p(canonical_rows(p_to_rows(arr), name))


def projector_from_rows(rows) -> np.ndarray:
    """Orthogonal projector ``(..., m, m)`` onto the row space of Mandel rows ``(..., k, m)``."""
    arr = np.asarray(rows, dtype=np.float64)
    # QR of the transposed rows: an orthonormal basis of the row space, stable for any gauge.
    basis, _ = np.linalg.qr(np.swapaxes(arr, -1, -2))
    return basis @ np.swapaxes(basis, -1, -2)


def projector(p) -> np.ndarray:
    """Gauge-invariant representative of a constraint: the projector onto its row space.

    Parameters
    ----------
    p : array_like, shape (..., d, d, d, d)
        Full constraint tensors.

    Returns
    -------
    numpy.ndarray, shape (..., m, m)
        Orthogonal projectors in Mandel coordinates.
    """
    arr = validate_p(p, "p")
    return projector_from_rows(canonical_rows(p_to_rows(arr)))


def projector_distance(p1, p2) -> np.ndarray:
    """Frobenius distance ``||P1 - P2||`` between the constraints' projectors (gauge-free)."""
    return np.linalg.norm(projector(p1) - projector(p2), axis=(-2, -1))


def mandel_rotation(rotation) -> np.ndarray:
    """Orthogonal ``m x m`` matrix acting on Mandel vectors as ``s -> R s R^T``."""
    rot = np.asarray(rotation, dtype=np.float64)
    dim = rot.shape[-1]
    m = n_components(dim)
    basis = from_mandel(np.eye(m), dim)  # (m, d, d): the Mandel basis tensors
    rotated = np.einsum("ij,bjk,lk->bil", rot, basis, rot)
    return to_mandel(rotated).T


def rotate_p(p, rotation) -> np.ndarray:
    """Rotate constraint tensors: ``p_ijkl -> R_ia R_jb R_kc R_ld p_abcd``.

    In d = 3 a proper rotation maps ``eps`` to itself; an improper one flips the sign of ``p``,
    which is a gauge change and leaves the constraint unchanged.
    """
    rot = np.asarray(rotation, dtype=np.float64)
    return np.einsum("ia,jb,kc,ld,...abcd->...ijkl", rot, rot, rot, rot, np.asarray(p))


# --------------------------------------------------------------------------------- observables
def isotropic_unit(dim: int) -> np.ndarray:
    """Mandel vector of ``I / sqrt(d)`` (unit norm)."""
    v = np.zeros(n_components(dim))
    v[:dim] = 1.0 / math.sqrt(dim)
    return v


def isotropic_fraction_rows(rows: np.ndarray) -> np.ndarray:
    """``chi`` from canonical (orthonormal) Mandel rows ``(..., c, m)``."""
    dim = {3: 2, 6: 3}[rows.shape[-1]]
    overlaps = rows @ isotropic_unit(dim)
    return np.sum(overlaps * overlaps, axis=-1)


def isotropic_fraction(p) -> np.ndarray:
    """Isotropic fraction ``chi = |P_q (I / sqrt d)|^2`` of constraints, in ``[0, 1]``.

    ``chi = 0`` exactly on the Fixed-Principal-Axes set (every row traceless) and ``chi = 1``
    on the pressureless set (the identity lies in the row space, so ``tr s = 0`` follows).

    Parameters
    ----------
    p : array_like, shape (..., d, d, d, d)

    Returns
    -------
    numpy.ndarray, shape (...)
    """
    arr = validate_p(p, "p")
    return isotropic_fraction_rows(canonical_rows(p_to_rows(arr)))


def _q2_of(p, name: str = "p") -> np.ndarray:
    arr = validate_p(p, name)
    if dimension_of_p(arr, name) != 2:
        raise InputError(f"{name}: this function is defined for d = 2 constraints only")
    q = p_to_q(arr)[..., 0, :, :]
    return q / np.linalg.norm(q, axis=(-2, -1))[..., None, None]


def propagation_type(p, tol: float = 1e-12) -> np.ndarray:
    """Type of the stress PDE ``q : s = 0`` under the Airy substitution (d = 2).

    The symbol of the PDE is ``adj q``: ``det q < 0`` hyperbolic (two real characteristics),
    ``det q > 0`` elliptic, ``det q = 0`` parabolic.

    Parameters
    ----------
    p : array_like, shape (..., 2, 2, 2, 2)
    tol : float
        ``|det q| <= tol`` for the unit-norm ``q`` counts as parabolic.

    Returns
    -------
    numpy.ndarray of int8, shape (...)
        :data:`HYPERBOLIC` (-1), :data:`PARABOLIC` (0) or :data:`ELLIPTIC` (+1);
        :data:`PROPAGATION_NAMES` maps codes to names.
    """
    det = np.linalg.det(_q2_of(p))
    out = np.where(np.abs(det) <= tol, PARABOLIC, np.sign(det)).astype(np.int8)
    return out


def characteristic_directions(p, tol: float = 1e-12) -> np.ndarray:
    """Unit characteristic directions ``v`` of hyperbolic d = 2 constraints (``v^T q v = 0``).

    With the Airy potential the characteristics of ``q : s = 0`` run along the null directions
    of the quadratic form ``q`` (for ``q = diag(1, -1)``, the wave equation, along ``x = +-y``).

    Returns
    -------
    numpy.ndarray, shape (..., 2, 2)
        ``[..., k, :]`` is the k-th direction (angles in ``[0, pi)``, increasing).  Entries are
        NaN where the constraint is not hyperbolic (see :func:`propagation_type`).
    """
    q = _q2_of(p)
    evals, evecs = np.linalg.eigh(q)  # evals[..., 0] < 0 < evals[..., 1] when hyperbolic
    lam_neg = evals[..., 0]
    lam_pos = evals[..., 1]
    hyperbolic = (lam_neg * lam_pos) < -tol
    # v = cos(a) e_pos + sin(a) e_neg with tan^2(a) = lam_pos / -lam_neg
    with np.errstate(invalid="ignore", divide="ignore"):
        alpha = np.arctan(np.sqrt(np.where(hyperbolic, lam_pos / -lam_neg, np.nan)))
    e_neg = evecs[..., :, 0]
    e_pos = evecs[..., :, 1]
    dirs = []
    for sign in (1.0, -1.0):
        v = np.cos(alpha)[..., None] * e_pos + sign * np.sin(alpha)[..., None] * e_neg
        dirs.append(v)
    stacked = np.stack(dirs, axis=-2)
    angle = np.mod(np.arctan2(stacked[..., 1], stacked[..., 0]), np.pi)
    order = np.argsort(angle, axis=-1)
    angle_sorted = np.take_along_axis(angle, order, axis=-1)
    return np.stack([np.cos(angle_sorted), np.sin(angle_sorted)], axis=-1)


def admits_compressive_stress(p, tol: float = 1e-9) -> np.ndarray:
    """Whether some positive-definite (compressive) stress obeys the constraint.

    d = 2 (closed form): ``q : s = 0`` with ``s > 0`` is possible iff ``q`` is indefinite,
    i.e. ``det q < 0`` (a semidefinite nonzero ``q`` gives ``q : s > 0`` for every ``s > 0``).

    d = 3 (convex feasibility): by the theorem of alternatives the solution space ``V`` of the
    three equations meets the open PD cone iff the row space contains no nonzero PSD matrix.
    We solve the concave maximisation ``t* = max { lambda_min(s) : s in V, tr s = 1 }`` in the
    two free coordinates of the plane ``tr s = 1`` (Nelder-Mead from several starts; the
    objective is concave so every local maximum is global); the answer is ``t* > tol``.  If
    every ``s`` in ``V`` is traceless (pressureless constraints) the answer is False.

    Parameters
    ----------
    p : array_like, shape (..., d, d, d, d)
    tol : float
        Margin on ``t*`` in d = 3 (``lambda_min`` of a trace-one stress); ``|det q|`` margin
        on the unit-norm ``q`` in d = 2.

    Returns
    -------
    numpy.ndarray of bool, shape (...)
    """
    arr = validate_p(p, "p")
    dim = dimension_of_p(arr)
    if dim == 2:
        return np.linalg.det(_q2_of(arr)) < -tol
    rows = canonical_rows(p_to_rows(arr))
    flat = rows.reshape(-1, 3, 6)
    out = np.array([_admits_compressive_d3(r, tol) for r in flat], dtype=bool)
    return out.reshape(rows.shape[:-2])


def _admits_compressive_d3(rows: np.ndarray, tol: float) -> bool:
    # orthonormal basis W (6 x 3) of the solution space V = null(rows)
    _, _, vt = np.linalg.svd(rows)
    basis = vt[3:].T
    trace_row = isotropic_unit(3) * math.sqrt(3.0)  # tr s = trace_row . s_mandel
    t = trace_row @ basis  # tr of each basis stress
    if np.linalg.norm(t) < 1e-12:
        return False
    # particular point with tr = 1 and two directions spanning tr = 0 inside V
    x0 = t / (t @ t)
    _, _, vt_t = np.linalg.svd(t[None, :])
    plane = vt_t[1:].T  # (3, 2)

    def neg_lambda_min(y: np.ndarray) -> float:
        s = from_mandel(basis @ (x0 + plane @ y), 3)
        return -float(np.linalg.eigvalsh(s)[0])

    best = math.inf
    for start in ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (-1.0, -1.0)):
        res = minimize(
            neg_lambda_min,
            np.array(start),
            method="Nelder-Mead",
            options={"xatol": 1e-12, "fatol": 1e-14, "maxiter": 4000},
        )
        best = min(best, float(res.fun))
    return -best > tol
