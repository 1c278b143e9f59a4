"""Direct solve: the exact effective constraint of a periodic field of local constraints.

A field of local constraints ``p(x)`` on a periodic grid of cells and a stress field with

* force balance ``div s = 0`` everywhere (traction continuity across every cell face),
* the local constraint ``p(x) : s(x) = 0`` in every cell,
* ``s = Sigma + (a periodic fluctuation)``,

admits a periodic solution only for mean stresses ``Sigma`` in a subspace.  Its orthogonal
complement (in Mandel coordinates) is the **effective constraint** of the field, a block
constraint like any other.  Its number of rows is an output: a periodic field of hyperbolic
cells may admit more or fewer macroscopic stresses than one block.

Discretisation (one period of ``n_1 x ... x n_d`` unit cells):

* **staggered stress grid** (any d): normal stresses ``s_aa`` at cell centres, shear stresses
  ``s_ab`` on the cell edges at ``x + (e_a + e_b)/2`` (the staggered grid of elastodynamics).
  Force balance is imposed exactly on every face, ``sum_b delta_b s_ab = 0`` with one-sided
  differences, and the constraint at each cell centre with the shear stresses averaged over
  the 2 x 2 edges around the centre.  ``d m n`` unknowns, as many equations.
* **Airy** (d = 2 only): the stress function ``psi`` at cell centres,
  ``s_xx = D_yy psi``, ``s_yy = D_xx psi`` (three-point second differences) and
  ``s_xy = -delta_x delta_y psi`` on the edges, which is exactly the general force-balanced
  field of the staggered grid; the constraint at a centre is then the nine-point equation
  ``q_xx D_yy psi + q_yy D_xx psi - 2 q_xy D_xy psi = -q : Sigma`` (``D_xy`` the centred cross
  difference).  The solvability conditions are the left null vectors ``w`` of this operator,
  and the effective constraint is the weighted sum ``sum_x w(x) q(x)`` of the local ones
  (the weights are returned).

Both are the same discrete problem, solved by different linear algebra.  A **laminate** (the
field varies along one axis) is solved exactly: the weights are ``1 / q_tt`` layer by layer,
which is the 2x1 rule ``q = sum_i q_i / q_tt,i``; constant fields return themselves; fields of
FPA (pressureless) constraints give an FPA (pressureless) effective constraint, because every
solvability condition is a combination of local constraint equations.

Linear algebra: the null space of a square sparse operator ``A`` (left null space for Airy,
right null space for the staggered grid) from one sparse LU factorisation of the bordered
matrix ``[[A, C], [B^T, 0]]`` with ``r`` border columns (the known gauge directions plus random
ones): its solutions ``[V; Lambda]`` for the right-hand sides ``[0; I]`` contain the null space
as ``V y`` with ``Lambda y = 0``.  The singular values of ``Lambda`` decide the nullity; those of
the effective matrix decide the number of effective constraints (both are returned, so that
the gaps that decide the counts can be read).  The borders are doubled if the factorisation
finds more null directions than borders.

The ``"residual"`` method is the independent check on small fields: for each basis stress
``Sigma_k`` the fluctuation is found by dense least squares on the staggered grid, and the
residuals ``r(Sigma) = R Sigma`` decide solvability (``R`` has the effective constraint as its
row space).

Layout: this module holds :func:`homogenize` (options, the choice of solver, the refinement
ladder); the result is :mod:`rgflow.homogenize.result`, the input :mod:`~rgflow.homogenize.fields`,
the operators :mod:`~rgflow.homogenize.operators`, the null spaces
:mod:`~rgflow.homogenize.nullspace`, the methods as solver classes
:mod:`~rgflow.homogenize.solvers`, the refinement ladder :mod:`~rgflow.homogenize.refine` and
the 2x1 rule :mod:`~rgflow.homogenize.rule`; their names are re-exported here.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Final, Literal

import numpy as np

from rgflow.errors import InputError
from rgflow.homogenize.fields import field_rows, refine_field
from rgflow.homogenize.nullspace import (
    BORDER_SEED,
    BORDERED_RESIDUAL_TOL,
    EXTRA_BORDERS,
    MAX_BORDERS,
    ND_PIVOT_THRESHOLD,
    ND_RESIDUAL_TOL,
)
from rgflow.homogenize.operators import (
    DEFAULT_STENCIL,
    STENCILS,
    admissible_bases,
    airy_operator,
    reduced_operator,
    staggered_operator,
)
from rgflow.homogenize.refine import (
    ORDER_AGREEMENT,
    ORDER_RANGE,
    REFINEMENT_RULE,
    refined_solve,
)
from rgflow.homogenize.result import FIRST_ORDER_FACTOR, RANK_GAP_FLOOR, Homogenized
from rgflow.homogenize.rule import hierarchical_rule
from rgflow.homogenize.solvers import (
    MAX_DENSE_UNKNOWNS,
    SOLVERS,
    ZERO_MEAN_TOL,
    AirySolver,
    ResidualSolver,
    Solver,
    StaggeredSolver,
)

__all__ = [
    "BORDER_SEED",
    "BORDERED_RESIDUAL_TOL",
    "DEFAULT_STENCIL",
    "EXTRA_BORDERS",
    "FIRST_ORDER_FACTOR",
    "MAX_BORDERS",
    "MAX_DENSE_UNKNOWNS",
    "MAX_REFINEMENT",
    "METHODS",
    "ND_PIVOT_THRESHOLD",
    "ND_RESIDUAL_TOL",
    "NULL_TOL",
    "ORDER_AGREEMENT",
    "ORDER_RANGE",
    "RANK_GAP_FLOOR",
    "RANK_TOL",
    "REFINEMENT_RULE",
    "SOLVERS",
    "STENCILS",
    "ZERO_MEAN_TOL",
    "AirySolver",
    "Homogenized",
    "ResidualSolver",
    "Solver",
    "StaggeredSolver",
    "admissible_bases",
    "airy_operator",
    "field_rows",
    "hierarchical_rule",
    "homogenize",
    "reduced_operator",
    "refine_field",
    "staggered_operator",
]

#: Null directions: singular values of the border matrix ``Lambda`` below this (the operator
#: scaled to unit largest entry, the borders to unit columns).
NULL_TOL: Final = 1e-9
#: Effective constraints: singular values of the (normalised) effective matrix above this.
RANK_TOL: Final = 1e-8
#: Largest default refinement factor of ``homogenize(tol=...)``.
MAX_REFINEMENT: Final = 16

Method = Literal["auto", "airy", "staggered", "residual"]
#: The methods of :func:`homogenize`: ``"auto"`` and the solvers' (:data:`SOLVERS`).
METHODS: Final = ("auto", *SOLVERS)


def homogenize(
    p_field,
    *,
    method: Method = "auto",
    stencil: str = DEFAULT_STENCIL,
    rank_tol: float = RANK_TOL,
    null_tol: float = NULL_TOL,
    borders: int = EXTRA_BORDERS,
    tol: float | None = None,
    max_factor: int = MAX_REFINEMENT,
) -> Homogenized:
    """Exact effective constraint of a periodic field of local constraints (the direct solve).

    Parameters
    ----------
    p_field : array_like, shape (n_1, ..., n_d, d, d, d, d)
        One period of the field: a full constraint tensor per cell, grid axis k along
        direction k (the lattice mode's layout).
    method : {"auto", "airy", "staggered", "residual"}
        ``"auto"``: Airy in d = 2, staggered grid in d = 3.  ``"residual"``: the dense
        least-squares check (small fields only).  All solve the same discrete problem.
    stencil : {"owned", "centred"}
        Where the shear stress enters a cell's constraint (see :data:`STENCILS`; the
        centred stencil has spurious modes that add effective constraints).
    rank_tol : float
        Normalised singular values of the effective matrix above this count as constraints.
    null_tol : float
        Singular values of the border matrix below this count as null directions.
    borders : int
        Random border columns beyond the known gauge directions (the first try; doubled when
        the nullity needs more).
    tol : float, optional
        Wanted projector accuracy.  The field is refined (each cell split into ``s^d``
        sub-cells, ``s = 1, 2, 4, ...`` up to ``max_factor``) until the error estimate is
        below ``tol`` (:data:`REFINEMENT_RULE`); the result is the finest level, Richardson-
        extrapolated where the convergence order is established, with ``converged`` saying
        whether ``tol`` was met.  Without ``tol``: the field as given, whose
        ``error_estimate`` is one refinement step (computed when first read).
    max_factor : int
        Largest refinement factor ``s`` (a power of 2).

    Returns
    -------
    Homogenized
        The effective constraint (``p`` when it has ``c`` rows), its count, diagnostics and
        ``error_estimate``.

    Examples
    --------
    >>> import numpy as np, rgflow
    >>> from rgflow import ensembles
    >>> rows = ensembles.draw_ensemble(2, "gaussian", 16, seed=1)
    >>> field = rgflow.rows_to_p(rows).reshape(4, 4, 2, 2, 2, 2)
    >>> result = rgflow.homogenize(field)
    >>> result.n_effective
    1
    """
    if method not in METHODS:
        raise InputError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    for name, value in (("rank_tol", rank_tol), ("null_tol", null_tol)):
        if not (isinstance(value, (int, float)) and 0.0 < float(value) < 1.0):
            raise InputError(f"{name}: must be a number in (0, 1), got {value!r}")
    if not isinstance(borders, (int, np.integer)) or not 1 <= borders <= MAX_BORDERS:
        raise InputError(f"borders: must be an integer in 1..{MAX_BORDERS}, got {borders!r}")
    if stencil not in STENCILS:
        raise InputError(f"stencil: expected one of {', '.join(STENCILS)}, got {stencil!r}")
    dim, shape, rows = field_rows(p_field)
    if method == "auto":
        method = "airy" if dim == 2 else "staggered"
    solver = SOLVERS[method]
    solver.check(dim)
    if tol is not None and not (isinstance(tol, (int, float)) and 0.0 < float(tol) < 2.0):
        raise InputError(f"tol: must be a number in (0, 2) (a projector distance), got {tol!r}")
    if (isinstance(max_factor, bool) or not isinstance(max_factor, (int, np.integer))
            or max_factor < 2 or max_factor & (max_factor - 1)):
        raise InputError(f"max_factor: must be a power of 2 >= 2, got {max_factor!r}")

    def solve(factor: int) -> Homogenized:
        field_s = p_field if factor == 1 else refine_field(p_field, factor)
        _dim, shape_s, rows_s = field_rows(field_s)
        return solver.solve(rows_s, shape_s, stencil, rank_tol, null_tol, int(borders))

    if tol is None:
        options = {"method": method, "stencil": stencil, "rank_tol": rank_tol,
                   "null_tol": null_tol, "borders": int(borders)}
        return replace(solve(1), _source=(p_field, options, homogenize))
    return refined_solve(solve, float(tol), int(max_factor))
