"""The 2x1 block map: join two blocks across a plane and return the composite constraint.

Two equal blocks with uniform stresses ``s' = s + D`` and ``s'' = s - D`` are joined across a
plane with unit normal ``n``.  Force balance ``s' . n = s'' . n`` leaves only the tangential
components of ``D`` free; the composite constraint is the one obeyed by the average ``s``.

* :func:`combine`: compiled division-free closed form (``rgflow.kernels.join``), with the
  first-principles route for pairs in which both blocks are degenerate.
* :func:`combine_reference`: the first-principles linear algebra alone (null space of the
  joint system of both blocks' constraints and force balance), for tests and edge cases.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final, Literal

import numpy as np

from rgflow import representation as rep
from rgflow.errors import DegenerateJoinError, InputError
from rgflow.kernels import combine_p as _combine_p
from rgflow.kernels import degenerate as _degenerate
from rgflow.kernels import join as _join
from rgflow.kernels import tiles as _tiles

#: A block whose canonical tangential matrix has ``|det Q_tt|`` below this is "degenerate"; the
#: closed form then inverts the other block.  Pairs with both blocks below it go to the
#: first-principles route.  The closed form's subspace error is about ``1e-16 / max |det|``.
DEGENERATE_TOL: Final = 1e-6
#: Relative singular-value tolerance for ranks in the first-principles route.
REFERENCE_RANK_TOL: Final = 1e-10


@dataclass
class JoinReport:
    """What :func:`combine` did beyond the closed form.

    Attributes
    ----------
    n_pairs : int
        Number of joined pairs.
    n_reference : int
        Pairs in which both blocks were degenerate (``|det Q_tt| < DEGENERATE_TOL``) and the
        first-principles route was used.
    rank_changed : numpy.ndarray of int
        Flat indices of pairs whose composite has a number of constraints other than ``c``.
    ranks : numpy.ndarray of int
        Number of independent composite constraints of those pairs.
    projectors : numpy.ndarray, shape (len(rank_changed), m, m)
        Their exact composite constraint projectors.
    """

    n_pairs: int
    n_reference: int = 0
    rank_changed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    ranks: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    projectors: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))


# ------------------------------------------------------------------------------ the normal
def normal_vector(normal, dim: int) -> np.ndarray:
    """The unit normal as a vector; ``normal`` is an axis index or a unit vector."""
    if isinstance(normal, (int, np.integer)) and not isinstance(normal, bool):
        if not 0 <= int(normal) < dim:
            raise InputError(
                f"normal: axis index must be in 0..{dim - 1} for d = {dim}, got {normal}"
            )
        vec = np.zeros(dim)
        vec[int(normal)] = 1.0
        return vec
    try:
        vec = np.asarray(normal, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(
            f"normal: expected an axis index 0..{dim - 1} or a unit vector of length {dim}"
        ) from None
    if vec.shape != (dim,) or not np.all(np.isfinite(vec)):
        raise InputError(
            f"normal: expected an axis index 0..{dim - 1} or a finite unit vector of shape "
            f"({dim},), got {normal!r}"
        )
    if abs(np.linalg.norm(vec) - 1.0) > 1e-10:
        raise InputError(
            f"normal: vector must have unit norm (|n| = 1 within 1e-10), got |n| = "
            f"{np.linalg.norm(vec):.6g}"
        )
    return vec


def tangent_vectors(normal, dim: int) -> np.ndarray:
    """Orthonormal tangent vectors ``(d - 1, d)`` of the joining plane.

    For axis normals they are the remaining axes in increasing order (d = 2, normal x: ``e_y``;
    normal y: ``-e_x``), so that the tangential Mandel components are plain coordinates.
    """
    n = normal_vector(normal, dim)
    if dim == 2:
        return np.array([[-n[1], n[0]]])
    if isinstance(normal, (int, np.integer)) and not isinstance(normal, bool):
        return np.eye(3)[[a for a in range(3) if a != int(normal)]]
    # Gram-Schmidt of the axis least aligned with n
    seed = np.eye(3)[int(np.argmin(np.abs(n)))]
    t1 = seed - (seed @ n) * n
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    return np.stack([t1, t2])


def tangential_basis(normal, dim: int) -> np.ndarray:
    """Orthonormal basis ``(m, c)`` (Mandel) of the stress components free to jump.

    Columns: ``t t`` (d = 2); ``t1 t1, t2 t2, (t1 t2 + t2 t1)/sqrt2`` (d = 3).
    """
    t = tangent_vectors(normal, dim)
    if dim == 2:
        tensors = [np.outer(t[0], t[0])]
    else:
        t1, t2 = t
        tensors = [
            np.outer(t1, t1),
            np.outer(t2, t2),
            (np.outer(t1, t2) + np.outer(t2, t1)) / rep.SQRT2,
        ]
    return np.ascontiguousarray(rep.to_mandel(np.stack(tensors)).T)


# ------------------------------------------------------------------------ first principles
def _force_balance_rows(n: np.ndarray, dim: int) -> np.ndarray:
    """Matrix ``F`` (d x m) with ``(s n)_j = F s_mandel``."""
    m = rep.n_components(dim)
    basis = rep.from_mandel(np.eye(m), dim)  # (m, d, d)
    return np.einsum("bij,i->jb", basis, n)


def reference_projectors(
    rows1: np.ndarray, rows2: np.ndarray, n: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """First-principles composite projectors and ranks for batches of Mandel rows.

    Unknowns ``x = (s', s'')``; equations ``Q' s' = 0``, ``Q'' s'' = 0``, ``(s' - s'') n = 0``.
    The allowed average stresses are ``V = {(s' + s'')/2 : x in null space}``; the composite
    constraint space is the orthogonal complement of ``V``.
    """
    dim = n.shape[0]
    m = rep.n_components(dim)
    force = _force_balance_rows(n, dim)
    k = rows1.shape[0]
    c1 = rows1.shape[1]
    c2 = rows2.shape[1]
    system = np.zeros((k, c1 + c2 + dim, 2 * m))
    system[:, :c1, :m] = rows1
    system[:, c1 : c1 + c2, m:] = rows2
    system[:, c1 + c2 :, :m] = force
    system[:, c1 + c2 :, m:] = -force
    _, sv, vt = np.linalg.svd(system)
    scale = sv[:, :1]
    rank = np.sum(sv > REFERENCE_RANK_TOL * scale, axis=1)
    projectors = np.empty((k, m, m))
    ranks = np.empty(k, dtype=np.int64)
    # batched by the rank of the system, then by the dimension of the allowed averages (a
    # population near a degenerate point sends most of its pairs here: no Python loop per pair)
    for r in np.unique(rank):
        members = np.flatnonzero(rank == r)
        null = np.swapaxes(vt[members, r:], 1, 2)  # (k', 2m, nullity)
        averages = 0.5 * (null[:, :m] + null[:, m:])  # (k', m, nullity)
        if averages.shape[2] == 0:
            projectors[members] = np.eye(m)
            ranks[members] = m
            continue
        u, s_av, _ = np.linalg.svd(averages, full_matrices=False)
        keep = s_av > REFERENCE_RANK_TOL * np.maximum(s_av[:, :1], 1e-300)
        allowed = u * keep[:, None, :]  # columns beyond the allowed ones zeroed
        projectors[members] = np.eye(m) - allowed @ np.swapaxes(allowed, 1, 2)
        ranks[members] = m - np.sum(keep, axis=1)
    return projectors, ranks


def first_principles_rows(
    rows1: np.ndarray,
    rows2: np.ndarray,
    normal,
    dim: int,
    idx1: np.ndarray | None = None,
    idx2: np.ndarray | None = None,
    out: np.ndarray | None = None,
    dest: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Compiled first-principles join of ``rows1[idx1]`` with ``rows2[idx2]`` (canonical Mandel
    rows ``(N, c, m)``; default: pair ``i`` with ``i``), for any pair, degenerate or not.

    The same composite as :func:`reference_projectors` (the linear algebra reduced to small
    Gram-Schmidt steps, ``rgflow.kernels.degenerate``; projectors within ``1e-12 /
    sigma_min(Q'_tt; Q''_tt)`` of the numpy SVD and closer to a 40-digit answer, tested), in
    parallel, each pair independent of the thread count.

    Returns canonical composite rows (``out``, or a new ``(k, c, m)`` array zero where the rank
    is not ``c``; pair ``p`` goes to row ``dest[p]``, default ``p``), the ranks ``(k,)`` and the
    composite projectors ``(k, m, m)``.  Rows of pairs whose rank is not ``c`` are left as
    they were in a given ``out``.
    """
    c = rep.n_constraints(dim)
    m = rep.n_components(dim)
    k = rows1.shape[0] if idx1 is None else idx1.shape[0]
    idx1 = np.arange(k, dtype=np.int64) if idx1 is None else idx1
    idx2 = np.arange(k, dtype=np.int64) if idx2 is None else idx2
    if out is None:
        out = np.zeros((k, c, m))
        dest = np.arange(k, dtype=np.int64)
    ranks = np.empty(k, dtype=np.int64)
    proj = np.empty((k, m, m))
    _degenerate.first_principles_join(
        np.ascontiguousarray(rows1, dtype=np.float64).reshape(-1, c, m),
        np.ascontiguousarray(idx1, dtype=np.int64),
        np.ascontiguousarray(rows2, dtype=np.float64).reshape(-1, c, m),
        np.ascontiguousarray(idx2, dtype=np.int64),
        np.ascontiguousarray(tangential_basis(normal, dim)), REFERENCE_RANK_TOL, out,
        np.ascontiguousarray(dest, dtype=np.int64), ranks, proj,
    )  # fmt: skip
    return out, ranks, proj


def rows_from_projector(proj: np.ndarray, c: int) -> np.ndarray:
    """Canonical Mandel rows spanning the range of rank-``c`` projectors ``(..., m, m)``."""
    _, vecs = np.linalg.eigh(proj)
    rows = np.swapaxes(vecs[..., :, -c:], -1, -2)
    return rep.canonical_rows(rows)


def _prepare(p1, p2, normal) -> tuple[int, tuple[int, ...], np.ndarray, np.ndarray, np.ndarray]:
    a = rep.validate_p(p1, "p1")
    b = rep.validate_p(p2, "p2")
    d1 = rep.dimension_of_p(a, "p1")
    d2 = rep.dimension_of_p(b, "p2")
    if d1 != d2:
        raise InputError(f"p2: dimension d = {d2} differs from p1's d = {d1}")
    try:
        batch = np.broadcast_shapes(a.shape[:-4], b.shape[:-4])
    except ValueError:
        raise InputError(
            f"p2: batch shape {b.shape[:-4]} does not broadcast with p1's {a.shape[:-4]}"
        ) from None
    n = normal_vector(normal, d1)
    c = rep.n_constraints(d1)
    m = rep.n_components(d1)
    rows1 = rep.canonical_rows(rep.p_to_rows(a), "p1")
    rows2 = rep.canonical_rows(rep.p_to_rows(b), "p2")
    rows1 = np.ascontiguousarray(np.broadcast_to(rows1, batch + (c, m)).reshape(-1, c, m))
    rows2 = np.ascontiguousarray(np.broadcast_to(rows2, batch + (c, m)).reshape(-1, c, m))
    return d1, batch, n, rows1, rows2


def combine_rows(
    rows1: np.ndarray, rows2: np.ndarray, normal, dim: int
) -> tuple[np.ndarray, JoinReport]:
    """Join canonical Mandel rows ``(N, c, m)`` pairwise: the rows-level entry point of the
    block map (``rgflow.combine_rows``), for users who hold Mandel rows rather than full ``p``.

    ``rows1``, ``rows2`` must be in the canonical gauge (``rgflow.canonical_rows``: d = 2 unit
    rows ``(N, 1, 3)``, d = 3 orthonormal rows ``(N, 3, 6)``); they are not checked, which is
    what makes this route cheaper than :func:`combine` (no full tensors are read or written).
    ``normal`` is an axis index or a unit vector, ``dim`` 2 or 3.

    Returns canonical composite rows ``(N, c, m)`` and a :class:`JoinReport`.  Rows of pairs whose
    composite has a rank other than ``c`` are NaN and listed in the report.
    """
    normal_vector(normal, dim)  # validates the normal
    tangential = tangential_basis(normal, dim)
    npairs = rows1.shape[0]
    status = np.empty(npairs, dtype=np.int8)
    if dim == 2:
        out = np.empty((npairs, 3))
        _join.join_batch_d2(
            np.ascontiguousarray(rows1[:, 0, :]),
            np.ascontiguousarray(rows2[:, 0, :]),
            np.ascontiguousarray(tangential[:, 0]),
            out,
            status,
            DEGENERATE_TOL,
        )
        out = out[:, None, :]
    else:
        out = np.empty((npairs, 3, 6))
        _tiles.join_pairs_d3(rows1, rows2, tangential, out, status, DEGENERATE_TOL, rep.RANK_TOL)
    report = JoinReport(n_pairs=npairs)
    special = np.flatnonzero(status != _join.STATUS_OK)
    if special.size:
        c = rep.n_constraints(dim)
        _, ranks, proj = first_principles_rows(
            rows1, rows2, normal, dim, special, special, out, special
        )
        report.n_reference = int(special.size)
        bad = ranks != c
        report.rank_changed = special[bad]
        report.ranks = ranks[bad]
        report.projectors = proj[bad]
        out[special[bad]] = np.nan
    return out, report


def _combine_full(p1, p2, normal):
    """``combine`` in one compiled pass over full ``p`` arrays of one shape (float64,
    C-contiguous): ``(dim, batch, p, report)``, or None for inputs it does not take (other
    dtypes or layouts, broadcasting) or that fail a check (the separate route then raises
    the error that names them).  Bit-identical to the separate route."""
    a, b = np.asarray(p1), np.asarray(p2)
    if not (
        a.dtype == np.float64 and b.dtype == np.float64 and a.shape == b.shape
        and a.ndim >= 4 and a.flags.c_contiguous and b.flags.c_contiguous
    ):  # fmt: skip
        return None
    dim = rep.dimension_of_p(a, "p1")
    tangential = tangential_basis(normal, dim)
    batch = a.shape[:-4]
    # flat (N, d**4) views: the kernel works on the entries of each member in order
    fa = a.reshape(-1, dim**4)
    fb = b.reshape(-1, dim**4)
    out = np.empty_like(fa)
    codes = np.empty(fa.shape[0], dtype=np.int8)
    if dim == 2:
        _combine_p.combine_p_d2(
            fa, fb, np.ascontiguousarray(tangential[:, 0]), DEGENERATE_TOL, rep.SYMMETRY_TOL,
            out, codes,
        )  # fmt: skip
    else:
        _combine_p.combine_p_d3(
            fa, fb, tangential, DEGENERATE_TOL, rep.RANK_TOL, rep.SYMMETRY_TOL, out, codes
        )
    if np.any((codes != 0) & (codes != _combine_p.CODE_SPECIAL)):
        return None
    fa = fa.reshape((-1,) + (dim,) * 4)
    fb = fb.reshape((-1,) + (dim,) * 4)
    out = out.reshape(fa.shape)
    report = JoinReport(n_pairs=fa.shape[0])
    special = np.flatnonzero(codes == _combine_p.CODE_SPECIAL)
    if special.size:
        rows1 = rep.canonical_rows(rep.p_to_rows(fa[special]), "p1")
        rows2 = rep.canonical_rows(rep.p_to_rows(fb[special]), "p2")
        joined, sub = combine_rows(rows1, rows2, normal, dim)
        out[special] = rep.rows_to_p(joined)
        report.n_reference = sub.n_reference
        report.rank_changed = special[sub.rank_changed]
        report.ranks = sub.ranks
        report.projectors = sub.projectors
    return dim, batch, out, report


def combine(
    p1,
    p2,
    normal,
    *,
    degenerate: Literal["raise", "report"] = "raise",
):
    """Composite constraint of two blocks joined across a plane (the 2x1 block map).

    ``p = B (Q'_tt^{-1} p' + Q''_tt^{-1} p'')`` evaluated by its division-free closed form in
    compiled kernels.  A block with a singular tangential matrix gives the physical limit (the
    other block's tangential matrix is inverted instead; in d = 2 the composite is the degenerate
    block's own constraint).  Pairs with both blocks degenerate (``|det Q_tt| < DEGENERATE_TOL`` in
    the canonical gauge) are solved by the first-principles route; if their composite has a
    number of independent constraints other than ``c`` (d = 2: two; d = 3: four) it cannot be
    written as a single ``p``.

    Parameters
    ----------
    p1, p2 : array_like, shape (..., d, d, d, d)
        Constraints of the two blocks; leading axes broadcast.
    normal : int or array_like of shape (d,)
        Joining normal: an axis index ``0..d-1`` or a unit vector (oblique join).
    degenerate : {"raise", "report"}
        What to do with pairs whose composite changes rank: raise
        :class:`DegenerateJoinError` (default) or return ``(p, JoinReport)`` with NaN at those
        pairs and their exact projectors in the report.

    Returns
    -------
    numpy.ndarray, shape (..., d, d, d, d)
        Composite constraints in the canonical gauge (and a :class:`JoinReport` if
        ``degenerate="report"``).
    """
    if degenerate not in ("raise", "report"):
        raise InputError(f"degenerate: expected 'raise' or 'report', got {degenerate!r}")
    fast = _combine_full(p1, p2, normal)
    if fast is not None:
        dim, batch, p, report = fast
    else:
        dim, batch, _n, rows1, rows2 = _prepare(p1, p2, normal)
        out, report = combine_rows(rows1, rows2, normal, dim)
        p = rep.rows_to_p(out)
    if report.rank_changed.size and degenerate == "raise":
        i = int(report.rank_changed[0])
        raise DegenerateJoinError(
            f"p1, p2: {report.rank_changed.size} pair(s) with both blocks degenerate have a "
            f"composite of {int(report.ranks[0])} constraints instead of "
            f"{rep.n_constraints(dim)} (first at flat index {i}); use degenerate='report'"
        )
    p[report.rank_changed] = np.nan  # explicit: these composites are not a single p
    p = p.reshape(batch + p.shape[1:])
    if degenerate == "report":
        return p, report
    return p


def combine_reference(p1, p2, normal, *, output: Literal["p", "projector"] = "p"):
    """Composite constraint by first-principles linear algebra (no closed form).

    The two blocks' constraints and force balance across the interface form one linear system
    in ``(s', s'')``; the allowed average stresses are the image of its null space, and the
    composite constraint space is their orthogonal complement.

    Parameters
    ----------
    p1, p2 : array_like, shape (..., d, d, d, d)
    normal : int or array_like of shape (d,)
    output : {"p", "projector"}
        ``"p"``: canonical composite tensors (raises :class:`DegenerateJoinError` if a
        composite has a rank other than ``c``); ``"projector"``: the composite projectors
        ``(..., m, m)`` of whatever rank.

    Returns
    -------
    numpy.ndarray
    """
    if output not in ("p", "projector"):
        raise InputError(f"output: expected 'p' or 'projector', got {output!r}")
    dim, batch, n, rows1, rows2 = _prepare(p1, p2, normal)
    proj, ranks = reference_projectors(rows1, rows2, n)
    m = rep.n_components(dim)
    if output == "projector":
        return proj.reshape(batch + (m, m))
    c = rep.n_constraints(dim)
    if np.any(ranks != c):
        i = int(np.flatnonzero(ranks != c)[0])
        raise DegenerateJoinError(
            f"p1, p2: composite at flat index {i} has {int(ranks[i])} constraints instead of {c};"
            " use output='projector'"
        )
    rows = rows_from_projector(proj, c)
    return rep.rows_to_p(rows.reshape(batch + (c, m)))
