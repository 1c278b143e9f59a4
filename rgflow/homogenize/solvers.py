"""The methods of the direct solve as solver classes on one base (:class:`Solver`):
:class:`AirySolver`, :class:`StaggeredSolver`, :class:`ResidualSolver`.
"""

from __future__ import annotations

import math
from typing import ClassVar, Final

import numpy as np

from rgflow import representation as rep
from rgflow.errors import InputError
from rgflow.homogenize.nullspace import _Null, _null_space, _ordering
from rgflow.homogenize.operators import (
    _components,
    _constraint_rhs,
    _mean_map,
    airy_operator,
    reduced_operator,
    staggered_operator,
)
from rgflow.homogenize.result import Homogenized

#: A d = 2 Airy null vector is normalised to unit mean unless its mean is below this times its
#: root-mean-square (then to unit root-mean-square).
ZERO_MEAN_TOL: Final = 1e-8
#: The dense residual route is for small fields only (unknowns of the staggered grid).
MAX_DENSE_UNKNOWNS: Final = 6000


def _rows_from_matrix(effective: np.ndarray, rank_tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows spanning the row space of ``effective`` (k x m) and its singular values."""
    m = effective.shape[1]
    if effective.shape[0] == 0:
        return np.zeros((0, m)), np.zeros(0)
    _, s, vt = np.linalg.svd(effective)
    count = int(np.sum(s > rank_tol))
    return vt[:count], s


def _finish(
    dim,
    shape,
    method,
    rows_eff,
    svals,
    rank_tol,
    null_tol,
    *,
    nullity,
    null_singular_values,
    residual,
    borders,
    admissible: np.ndarray | None = None,
    **extra,
) -> Homogenized:
    m = rep.n_components(dim)
    c = rep.n_constraints(dim)
    count = rows_eff.shape[0]
    p = None
    if count == c:
        rows_c = rep.canonical_rows(rows_eff[None])
        p = rep.rows_to_p(rows_c)[0]
        rows_eff = rows_c[0]
    proj = rows_eff.T @ rows_eff if count else np.zeros((m, m))
    return Homogenized(
        dim=dim,
        shape=shape,
        method=method,
        n_effective=count,
        rows=rows_eff,
        p=p,
        projector=proj,
        singular_values=svals,
        nullity=nullity,
        null_singular_values=null_singular_values,
        residual=residual,
        borders=borders,
        tolerances={"rank_tol": rank_tol, "null_tol": null_tol}
        | ({} if admissible is None else {"admissible_singular_values": admissible.tolist()}),
        **extra,
    )


def _null_info(null: _Null) -> dict:
    return {
        "nullity": null.vectors.shape[1],
        "null_singular_values": null.singular_values,
        "residual": null.residual,
        "borders": null.borders,
    }


class Solver:
    """A method of the direct solve (the solvers share this base, as kwant's do).

    ``solve(rows, shape, stencil, rank_tol, null_tol, borders)`` takes the canonical rows
    ``(cells, c, m)`` of one period of ``shape`` and returns its :class:`Homogenized`;
    :func:`rgflow.homogenize.solve.homogenize` validates the options, picks the solver
    (:data:`SOLVERS`) and runs the refinement ladder around it.
    """

    name: ClassVar[str] = ""
    #: What the method solves for, in a few words.
    label: ClassVar[str] = ""
    #: Dimensions the method exists in.
    dims: ClassVar[tuple[int, ...]] = (2, 3)

    def check(self, dim: int) -> None:
        """Refuse a dimension the method does not exist in (InputError naming ``method``)."""
        if dim not in self.dims:
            where = " and ".join(str(d) for d in self.dims)
            raise InputError(f"method: {self.name!r} ({self.label}) exists in d = {where} only")

    def solve(self, rows, shape, stencil, rank_tol, null_tol, borders) -> Homogenized:
        raise NotImplementedError


class AirySolver(Solver):
    """d = 2: the Airy stress function on the cells (force balance exact); the effective
    constraint is ``sum_x w(x) q(x)`` over the left null space ``w`` of the operator."""

    name: ClassVar[str] = "airy"
    label: ClassVar[str] = "the Airy stress function"
    dims: ClassVar[tuple[int, ...]] = (2,)

    def solve(self, rows, shape, stencil, rank_tol, null_tol, borders) -> Homogenized:
        ncell = math.prod(shape)
        op = airy_operator(rows, shape, stencil)
        # left null space of op = right null space of op^T; op's right null space holds the
        # constants (the gauge psi -> psi + const), which complement the range of op^T
        null = _null_space(op.T, [(0, ncell)], null_tol, borders)
        q_rows = rows[:, 0, :]
        effective = null.vectors.T @ q_rows / math.sqrt(ncell)
        rows_eff, svals = _rows_from_matrix(effective, rank_tol)
        weights = None
        if null.vectors.shape[1] == 1:
            w = null.vectors[:, 0]
            mean = float(w.mean())
            if abs(mean) > ZERO_MEAN_TOL * float(np.sqrt(np.mean(w * w))):
                w = w / mean
            else:
                w = w / float(np.sqrt(np.mean(w * w)))
            weights = w.reshape(shape)
        return _finish(2, shape, "airy", rows_eff, svals, rank_tol, null_tol, weights=weights,
                       **_null_info(null))  # fmt: skip


class StaggeredSolver(Solver):
    """Any d: normal stresses at the cell centres, shears on the edges; the effective
    constraint is the complement of the admissible mean stresses of the operator's null space."""

    name: ClassVar[str] = "staggered"
    label: ClassVar[str] = "the staggered grid"
    dims: ClassVar[tuple[int, ...]] = (2, 3)

    def solve(self, rows, shape, stencil, rank_tol, null_tol, borders) -> Homogenized:
        dim = len(shape)
        m = rep.n_components(dim)
        ncell = math.prod(shape)
        # the summed force balance of each component vanishes identically: d left null vectors
        blocks = [(a * ncell, (a + 1) * ncell) for a in range(dim)]
        if stencil == "owned":
            op, basis = reduced_operator(rows, shape)
            null = _null_space(op, blocks, null_tol, borders, _ordering(dim))
            null = _Null(basis @ null.vectors, null.singular_values, null.residual, null.borders)
        else:
            op = staggered_operator(rows, shape, stencil)
            null = _null_space(op, blocks, null_tol, borders, _ordering(dim))
        means = _mean_map(dim, ncell) @ null.vectors * math.sqrt(ncell)  # (m, k), O(1) scale
        if means.shape[1]:
            u, s_adm, vt = np.linalg.svd(means)
        else:
            u, s_adm, vt = np.eye(m), np.zeros(0), np.zeros((0, 0))
        n_admissible = int(np.sum(s_adm > rank_tol))
        rows_eff = u[:, n_admissible:].T  # the complement of the admissible mean stresses
        # singular values of the defect map: 1 on the effective rows, the admissible directions'
        # values reported beside them (small ones are the ones that decided admissibility)
        svals = np.concatenate([np.ones(m - n_admissible), np.sort(s_adm)[::-1][n_admissible:]])
        fluct = None
        if n_admissible:
            first = null.vectors @ vt[0]
            fluct = first.reshape((m,) + shape).copy()
            for k, (a, b) in enumerate(_components(dim)):
                if a != b:
                    fluct[k] *= rep.SQRT2
        return _finish(dim, shape, "staggered", rows_eff, svals, rank_tol, null_tol,
                       fluctuation=fluct, admissible=s_adm, **_null_info(null))  # fmt: skip


class ResidualSolver(Solver):
    """The independent dense check (small fields): least squares on the staggered grid,
    the residual of each basis stress decides solvability."""

    name: ClassVar[str] = "residual"
    label: ClassVar[str] = "the dense least-squares check"
    dims: ClassVar[tuple[int, ...]] = (2, 3)

    def solve(self, rows, shape, stencil, rank_tol, null_tol, borders) -> Homogenized:
        del borders  # a dense solve has no borders
        dim = len(shape)
        m = rep.n_components(dim)
        ncell = math.prod(shape)
        if m * ncell > MAX_DENSE_UNKNOWNS:
            raise InputError(
                f"method: 'residual' is a dense check for small fields (at most "
                f"{MAX_DENSE_UNKNOWNS} unknowns, i.e. {MAX_DENSE_UNKNOWNS // m} cells in "
                f"d = {dim}); "
                f"this field has {ncell} cells: use 'auto'"
            )
        op = staggered_operator(rows, shape, stencil).toarray()
        mean = _mean_map(dim, ncell)
        system = np.concatenate([op, mean * math.sqrt(ncell)], axis=0)  # fluctuation: mean zero
        c = rep.n_constraints(dim)
        rhs = np.zeros((system.shape[0], m))
        rhs[dim * ncell : (dim + c) * ncell] = -_constraint_rhs(rows, dim, ncell)
        # the stresses are Sigma (constant) + fluctuation, so the constraint rows carry q : Sigma
        solution, *_ = np.linalg.lstsq(system, rhs, rcond=None)
        defect = (system @ solution - rhs) / math.sqrt(ncell)  # residual of each basis stress
        _, s, vt = np.linalg.svd(defect)
        count = int(np.sum(s > rank_tol))
        # the defect left on the stresses judged admissible: what decided that they are
        left = float(np.linalg.norm(defect @ vt[count:].T)) if count < m else 0.0
        return _finish(dim, shape, "residual", vt[:count], s, rank_tol, null_tol, nullity=-1,
                       null_singular_values=np.zeros(0), residual=left, borders=0)  # fmt: skip


#: The solvers by method name (the order of :data:`rgflow.homogenize.solve.METHODS`).
SOLVERS: Final = {solver.name: solver for solver in (AirySolver(), StaggeredSolver(),
                                                     ResidualSolver())}  # fmt: skip
