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
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Final, Literal

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from rgflow import blockmap as bm
from rgflow import representation as rep
from rgflow.errors import InputError

#: Null directions: singular values of the border matrix ``Lambda`` below this (the operator
#: scaled to unit largest entry, the borders to unit columns).
NULL_TOL: Final = 1e-9
#: Effective constraints: singular values of the (normalised) effective matrix above this.
RANK_TOL: Final = 1e-8
#: Relative residual accepted from the nested-dissection factorisation of a bordered matrix
#: (else SuperLU's COLAMD with partial pivoting).
ND_RESIDUAL_TOL: Final = 1e-10
#: Relative residual of a bordered solve above which the bordered matrix counts as singular
#: (more null directions than borders: the borders are doubled).
BORDERED_RESIDUAL_TOL: Final = 1e-8
#: A d = 2 Airy null vector is normalised to unit mean unless its mean is below this times its
#: root-mean-square (then to unit root-mean-square).
ZERO_MEAN_TOL: Final = 1e-8
#: Floor of the dropped singular value in :attr:`Homogenized.rank_gap` (no division by zero).
RANK_GAP_FLOOR: Final = 1e-300
#: Border columns beyond the known gauge directions (doubled when the nullity needs more).
EXTRA_BORDERS: Final = 3
MAX_BORDERS: Final = 256
#: Error of a first-order scheme in units of its refinement step (``1 / (1 - 2^-1)``).
FIRST_ORDER_FACTOR: Final = 2.0
#: Largest default refinement factor of ``homogenize(tol=...)``.
MAX_REFINEMENT: Final = 16
#: The dense residual route is for small fields only (unknowns of the staggered grid).
MAX_DENSE_UNKNOWNS: Final = 6000
#: Seed of the random borders (the result does not depend on them beyond rounding).
BORDER_SEED: Final = 20021

Method = Literal["auto", "airy", "staggered", "residual"]
METHODS: Final = ("auto", "airy", "staggered", "residual")


@dataclass(frozen=True)
class Homogenized:
    """The effective constraint of a periodic field, with the diagnostics that decide it.

    Attributes
    ----------
    dim : int
        Spatial dimension d.
    shape : tuple of int
        Cells of the period ``(n_1, ..., n_d)``.
    method : str
        ``"airy"``, ``"staggered"`` or ``"residual"``.
    n_effective : int
        Number of independent effective constraint equations (a block has ``c = d(d-1)/2``).
    rows : numpy.ndarray, shape (n_effective, m)
        Orthonormal Mandel rows of the effective constraint.
    p : numpy.ndarray or None, shape (d, d, d, d)
        The effective constraint as a full tensor when ``n_effective == c``, else None (a
        constraint of another rank is not a single block constraint ``p``).
    projector : numpy.ndarray, shape (m, m)
        Orthogonal projector onto the rows (defined for every count).
    singular_values : numpy.ndarray
        Normalised singular values of the effective matrix (Airy: ``sum_x w(x) q(x)`` over an
        orthonormal null basis, divided by ``sqrt(cells)``; staggered and residual: of the
        map from ``Sigma`` to the solvability defect).  ``n_effective`` counts those above
        ``rank_tol``; the gap around that threshold says how sharp the count is.
    nullity : int
        Dimension of the null space of the discrete operator that was used.
    null_singular_values : numpy.ndarray
        Singular values of the border matrix (operator scaled to unit largest entry); the
        ``nullity`` smallest are below ``null_tol``.
    weights : numpy.ndarray or None, shape ``shape``
        Airy only, when the nullity is 1: the solvability weights ``w(x)`` (normalised to mean
        1 when their mean is not small, else to unit root-mean-square), so that the effective
        constraint is ``sum_x w(x) q(x)``.
    fluctuation : numpy.ndarray or None, shape ``(m,) + shape``
        Staggered only: a solution stress field (Mandel components; shear on the edges) whose
        mean is the first admissible macroscopic stress, or None if none is admissible.
    residual : float
        Relative residual of the null vectors (``|A v| / (|A| |v|)``), or of the least-squares
        solves (residual method).
    borders : int
        Number of border columns used.
    refinement : int
        Refinement factor ``s`` of the returned level (1: the field as given).
    order : float
        Observed convergence order used for Richardson extrapolation (NaN: none).
    converged : bool or None
        Whether ``homogenize(tol=...)`` met its ``tol`` (None: no ``tol`` given).
    refinement_steps : tuple of float
        The steps ``|P(s) - P(2s)|`` of the refinement ladder.
    error_estimate : float
        The estimated projector error (a property; see its docstring).
    """

    dim: int
    shape: tuple[int, ...]
    method: str
    n_effective: int
    rows: np.ndarray
    p: np.ndarray | None
    projector: np.ndarray
    singular_values: np.ndarray
    nullity: int
    null_singular_values: np.ndarray
    weights: np.ndarray | None = None
    fluctuation: np.ndarray | None = None
    residual: float = 0.0
    borders: int = 0
    tolerances: dict = field(default_factory=dict)
    refinement: int = 1
    order: float = math.nan
    converged: bool | None = None
    refinement_steps: tuple = ()
    _estimate: list = field(default_factory=list, repr=False, compare=False)
    # (field, keyword arguments) of the solve, for the one-step estimate (picklable: results
    # cross process boundaries in batches)
    _source: tuple | None = field(default=None, repr=False, compare=False)

    @property
    def error_estimate(self) -> float:
        """Estimated projector error ``|P - P_exact|`` of this result.

        With ``tol`` given to :func:`homogenize`: from its refinement ladder (the Richardson
        correction where the convergence order is established, else the last step).  Without
        it: one refinement step, ``FIRST_ORDER_FACTOR |P(1) - P(2)|`` (every cell split into
        ``2^d`` sub-cells; the factor 2 is the error of a first-order scheme given its step),
        computed on first use (it costs a solve of ``2^d`` times the cells) and kept.  NaN if
        the two counts of effective constraints differ.
        """
        if not self._estimate:
            if self._source is None:
                return math.nan
            source_field, options = self._source
            fine = homogenize(refine_field(source_field, 2), **options)
            # the owned stencil is first order (the refinement series: 9.6e-3 from
            # the limit at s = 1, steps 4.6e-3, 1.8e-3, ...): error ~ step / (1 - 2^-1)
            step = (float(np.linalg.norm(fine.projector - self.projector))
                    if fine.n_effective == self.n_effective else math.nan)
            self._estimate.append(FIRST_ORDER_FACTOR * step)
        return self._estimate[0]

    @property
    def n_block(self) -> int:
        """The number of constraints of one block, ``c = d(d-1)/2``."""
        return rep.n_constraints(self.dim)

    @property
    def is_block_constraint(self) -> bool:
        """True if the effective constraint has exactly ``c`` rows (a single ``p``)."""
        return self.n_effective == self.n_block

    @property
    def generic_nullity(self) -> int:
        """The nullity of a generic field's operator: 1 for Airy (the gauge ``psi + const``),
        ``m - c`` admissible stresses for the staggered grid; -1 (not measured) for residual."""
        if self.method == "airy":
            return 1
        if self.method == "staggered":
            return rep.n_components(self.dim) - self.n_block
        return -1

    @property
    def degenerate(self) -> bool:
        """True if the result is not that of a generic field: a count other than ``c``, or an
        operator with more null directions than a generic field's (an extra mode that may or
        may not add a constraint; read ``singular_values`` and ``null_singular_values``)."""
        extra = self.generic_nullity >= 0 and self.nullity != self.generic_nullity
        return self.n_effective != self.n_block or extra

    @property
    def rank_gap(self) -> float:
        """Ratio of the smallest kept to the largest dropped singular value (inf if none)."""
        s = self.singular_values
        k = self.n_effective
        if k == 0 or k >= s.size:
            return math.inf
        return float(s[k - 1] / max(s[k], RANK_GAP_FLOOR))

    def distance_to(self, p) -> float:
        """Projector distance ``|P_eff - P(p)|`` to a constraint ``p`` (any count)."""
        return float(np.linalg.norm(self.projector - rep.projector(p)))


# ------------------------------------------------------------------------------ input
def field_rows(p_field, name: str = "p_field") -> tuple[int, tuple[int, ...], np.ndarray]:
    """Validate a field of full constraints ``shape + (d, d, d, d)``; return canonical rows.

    The leading ``d`` axes are the cells of one period (axis k along direction k).
    """
    arr = rep.validate_p(p_field, name)
    dim = rep.dimension_of_p(arr, name)
    shape = tuple(int(s) for s in arr.shape[:-4])
    if len(shape) != dim:
        raise InputError(
            f"{name}: a d = {dim} field needs {dim} grid axes before the (d, d, d, d) axes "
            f"(shape (n_1, ..., n_d, d, d, d, d)), got shape {arr.shape}"
        )
    if min(shape) < 1:
        raise InputError(f"{name}: every grid axis needs at least one cell, got {shape}")
    rows = rep.canonical_rows(rep.p_to_rows(arr), name)
    return dim, shape, rows.reshape((-1,) + rows.shape[-2:])


def refine_field(p_field, factor: int) -> np.ndarray:
    """Each cell split into ``factor^d`` sub-cells carrying the same constraint."""
    if not isinstance(factor, (int, np.integer)) or factor < 1:
        raise InputError(f"factor: must be an integer >= 1, got {factor!r}")
    arr = np.asarray(p_field, dtype=np.float64)
    dim = rep.dimension_of_p(arr, "p_field")
    for axis in range(dim):
        arr = np.repeat(arr, int(factor), axis=axis)
    return arr


# ------------------------------------------------------------------------------ operators
def _cell_index(shape: tuple[int, ...]) -> np.ndarray:
    return np.arange(math.prod(shape)).reshape(shape)


def _shifted(index: np.ndarray, offsets: dict[int, int]) -> np.ndarray:
    """Flat index of cell ``x + offset`` for every cell ``x`` (periodic)."""
    out = index
    for axis, k in offsets.items():
        out = np.roll(out, -k, axis=axis)
    return out.ravel()


#: Where a shear stress enters the constraint of a cell (both methods, every d).
#: ``"owned"``: the shear on the edge ``x + (e_a + e_b)/2`` that the cell owns.  ``"centred"``:
#: the mean of the four edges around the centre (the Airy nine-point stencil in d = 2).  The
#: centred stencil leaves div-free stress modes that no constraint sees: in d = 2 the
#: checkerboard ``psi = (-1)^(i+j)`` (zero shear at the centres, equal normal stresses) for
#: every traceless (FPA) field, in d = 3 three shear modes at wavevectors ``(0, pi, pi)`` and
#: permutations for every field.  Such a mode takes the place of an admissible macroscopic
#: stress, which adds a spurious effective constraint (measured: every d = 2 FPA field with
#: random axes got two, every generic d = 3 field six).  The owned stencil has no such mode;
#: its price is first order in the cell size (the shear sits half a cell off the centre).
STENCILS: Final = {"owned": ({},), "centred": ({}, "a", "b", "ab")}
DEFAULT_STENCIL: Final = "owned"


def _average_offsets(stencil: str, a: int, b: int) -> list[dict[int, int]]:
    table = {"a": {a: -1}, "b": {b: -1}, "ab": {a: -1, b: -1}}
    return [off if isinstance(off, dict) else table[off] for off in STENCILS[stencil]]


def airy_operator(
    rows: np.ndarray, shape: tuple[int, int], stencil: str = DEFAULT_STENCIL
) -> sp.csr_matrix:
    """Operator of ``q : s(psi)`` at every cell, d = 2 (rows ``(cells, 1, 3)``).

    ``s_xx = D_yy psi``, ``s_yy = D_xx psi``; ``s_xy = -delta_x delta_y psi`` on the owned edge
    (``stencil="owned"``) or its four-edge mean, the centred cross difference (``"centred"``).
    """
    idx = _cell_index(shape)
    here = idx.ravel()
    q_xx = rows[:, 0, 0]
    q_yy = rows[:, 0, 1]
    q_xy = rows[:, 0, 2] / rep.SQRT2
    entries = [
        # q_xx D_yy psi
        (q_xx, {1: 1}),
        (q_xx, {1: -1}),
        (-2.0 * q_xx, {}),
        # q_yy D_xx psi
        (q_yy, {0: 1}),
        (q_yy, {0: -1}),
        (-2.0 * q_yy, {}),
    ]
    if stencil == "centred":  # -2 q_xy D_xy psi, D_xy the centred cross difference
        entries += [
            (-0.5 * q_xy, {0: 1, 1: 1}), (0.5 * q_xy, {0: 1, 1: -1}),
            (0.5 * q_xy, {0: -1, 1: 1}), (-0.5 * q_xy, {0: -1, 1: -1}),
        ]  # fmt: skip
    else:  # -2 q_xy (delta+_x delta+_y psi): the shear on the owned edge
        entries += [
            (-2.0 * q_xy, {0: 1, 1: 1}), (2.0 * q_xy, {0: 1}),
            (2.0 * q_xy, {1: 1}), (-2.0 * q_xy, {}),
        ]  # fmt: skip
    values = np.concatenate([v for v, _ in entries])
    cols = np.concatenate([_shifted(idx, off) for _, off in entries])
    rowsi = np.tile(here, len(entries))
    n = here.size
    return sp.csr_matrix((values, (rowsi, cols)), shape=(n, n))


def _components(dim: int) -> list[tuple[int, int]]:
    return list(rep.MANDEL_PAIRS[dim])


def staggered_operator(
    rows: np.ndarray, shape: tuple[int, ...], stencil: str = DEFAULT_STENCIL
) -> sp.csr_matrix:
    """Square operator ``[force balance; constraints]`` on the staggered stress grid.

    Unknowns: component ``k`` (Mandel order) of cell ``x`` at ``k * cells + x`` (plain tensor
    components; shear ``s_ab`` on the edge at ``x + (e_a + e_b)/2``).  Rows: force balance
    ``a`` on the face ``x + e_a / 2`` at ``a * cells + x``, then constraint ``r`` at the
    centre of ``x`` at ``(d + r) * cells + x``.  ``stencil``: see :data:`STENCILS`.
    """
    dim = len(shape)
    comps = _components(dim)
    idx = _cell_index(shape)
    here = idx.ravel()
    ncell = here.size
    comp_of = {pair: k for k, pair in enumerate(comps)}
    r_i, c_i, v_i = [], [], []

    def add(row_block: int, comp: int, offsets: dict[int, int], values) -> None:
        r_i.append(row_block * ncell + here)
        c_i.append(comp * ncell + _shifted(idx, offsets))
        v_i.append(np.broadcast_to(np.asarray(values, dtype=float), (ncell,)))

    for a in range(dim):
        add(a, comp_of[(a, a)], {a: 1}, 1.0)
        add(a, comp_of[(a, a)], {}, -1.0)
        for b in range(dim):
            if b == a:
                continue
            k = comp_of[(min(a, b), max(a, b))]
            add(a, k, {}, 1.0)
            add(a, k, {b: -1}, -1.0)
    c = rep.n_constraints(dim)
    for r in range(c):
        for k, (a, b) in enumerate(comps):
            coef = rows[:, r, k]
            if a == b:
                add(dim + r, k, {}, coef)
            else:
                # Mandel row component sqrt2 q_ab times the plain shear 2 q_ab s_ab; s_ab at
                # the centre is the mean of edges around it
                offsets = _average_offsets(stencil, a, b)
                share = rep.SQRT2 * coef / len(offsets)
                for off in offsets:
                    add(dim + r, k, off, share)
    size = len(comps) * ncell
    return sp.csr_matrix(
        (np.concatenate(v_i), (np.concatenate(r_i), np.concatenate(c_i))), shape=(size, size)
    )


def _mean_map(dim: int, ncell: int) -> np.ndarray:
    """Dense ``(m, m cells)`` map from the staggered unknowns to the Mandel mean stress."""
    comps = _components(dim)
    out = np.zeros((len(comps), len(comps) * ncell))
    for k, (a, b) in enumerate(comps):
        out[k, k * ncell : (k + 1) * ncell] = (1.0 if a == b else rep.SQRT2) / ncell
    return out


def _constraint_rhs(rows: np.ndarray, dim: int, ncell: int) -> np.ndarray:
    """``(c cells, m)``: the constraint equations' dependence on the Mandel mean stress."""
    c, m = rows.shape[-2:]
    return np.concatenate([rows[:, r, :] for r in range(c)], axis=0).reshape(c * ncell, m)


# ------------------------------------------------------------------------------ null spaces
@dataclass
class _Null:
    vectors: np.ndarray  # (size, k) orthonormal
    singular_values: np.ndarray
    residual: float
    borders: int


#: Pivot threshold of the factorisation under a nested-dissection ordering: small, so that the
#: pivots stay on the diagonal and the ordering keeps its fill (the solve is checked by its
#: residual, and repeated with the default ordering and threshold if that check fails).
ND_PIVOT_THRESHOLD: Final = 0.01


def _nested_dissection(matrix: sp.csc_matrix) -> np.ndarray:
    """A fill-reducing symmetric ordering of the matrix graph (METIS nested dissection)."""
    import pymetis  # only the d = 3 solves need it

    graph = (abs(matrix) + abs(matrix).T).tocsr()
    graph.setdiag(0)
    graph.eliminate_zeros()
    perm, _ = pymetis.nested_dissection(pymetis.CSRAdjacency(graph.indptr, graph.indices))
    return np.asarray(perm, dtype=np.int64)


def _solve_bordered(bordered: sp.csc_matrix, rhs: np.ndarray, ordering: str) -> np.ndarray:
    """Solve with SuperLU; nested dissection (d = 3 grids) or COLAMD (d = 2 grids).

    Measured on Gaussian fields: the periodic 3-D operators at L = 16 factorise 4x faster
    under nested dissection than under COLAMD; the 2-D ones 2x slower.
    """
    if ordering == "nested_dissection":
        perm = _nested_dissection(bordered)
        permuted = bordered[perm][:, perm].tocsc()
        try:
            lu = spla.splu(permuted, permc_spec="NATURAL", diag_pivot_thresh=ND_PIVOT_THRESHOLD)
            solution = np.empty_like(rhs)
            solution[perm] = lu.solve(rhs[perm])
            defect = np.linalg.norm(bordered @ solution - rhs)
            if np.all(np.isfinite(solution)) and defect <= ND_RESIDUAL_TOL * max(
                1.0, float(np.linalg.norm(solution))
            ):
                return solution
        except RuntimeError:
            pass
    return spla.splu(bordered).solve(rhs)


def _null_space(
    matrix: sp.spmatrix,
    gauge_blocks: list[tuple[int, int]],
    null_tol: float,
    borders: int,
    ordering: str = "colamd",
) -> _Null:
    """Right null space of a square sparse ``matrix`` by a bordered sparse LU.

    The borders are unit vectors at random positions (sparse, so that the factorisation's
    fill is that of the operator).  ``gauge_blocks``: index ranges that each hold a known
    left null vector's support (one border column is placed in each, so that the borders
    complement the range); the rest are anywhere.
    """
    size = matrix.shape[0]
    rng = np.random.default_rng(BORDER_SEED)
    scale = float(abs(matrix).max()) or 1.0
    a = (matrix / scale).tocsc()
    r = len(gauge_blocks) + borders
    while True:
        col_at = [int(rng.integers(lo, hi)) for lo, hi in gauge_blocks]
        while len(col_at) < r:  # distinct positions: equal columns would make it singular
            k = int(rng.integers(size))
            if k not in col_at:
                col_at.append(k)
        col_at = np.array(col_at)
        row_at = rng.choice(size, size=r, replace=False)
        cols = sp.csc_matrix((np.ones(r), (col_at, np.arange(r))), shape=(size, r))
        rows_b = sp.csc_matrix((np.ones(r), (row_at, np.arange(r))), shape=(size, r))
        bordered = sp.bmat([[a, cols], [rows_b.T, None]], format="csc")
        rhs = np.zeros((size + r, r))
        rhs[size:] = np.eye(r)
        try:
            solution = _solve_bordered(bordered, rhs, ordering)
            ok = bool(np.all(np.isfinite(solution)))
            if ok:
                # a bordered matrix that is singular in all but rounding (more null
                # directions than borders) shows as a large solve residual
                defect = np.linalg.norm(bordered @ solution - rhs)
                ok = defect <= BORDERED_RESIDUAL_TOL * max(1.0, float(np.linalg.norm(solution)))
        except RuntimeError:  # exactly singular: more null directions than borders
            ok = False
        if ok:
            v, lam = solution[:size], solution[size:]
            s_lam = np.linalg.svd(lam, compute_uv=False)
            # the operator is scaled to unit largest entry and the borders are unit vectors,
            # so that the border matrix's singular values are on an absolute scale
            nullity = int(np.sum(s_lam < null_tol))
            if nullity < r:  # at least one non-null direction: the borders sufficed
                break
        if r >= MAX_BORDERS:
            raise InputError(
                "p_field: the discrete operator has more than "
                f"{MAX_BORDERS} null directions; the field is degenerate beyond what the "
                "solver resolves (rank-lost or exactly resonant cells)"
            )
        r = min(2 * r, MAX_BORDERS)
    _, _, vt = np.linalg.svd(lam)
    null_y = vt[r - nullity :].T  # right singular vectors of the smallest singular values
    vectors = v @ null_y
    if nullity:
        vectors, _ = np.linalg.qr(vectors)
    residual = float(np.linalg.norm(a @ vectors)) if nullity else 0.0
    return _Null(vectors, s_lam, residual, r)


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


def _homogenize_airy(rows, shape, stencil, rank_tol, null_tol, borders) -> Homogenized:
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


def admissible_bases(rows: np.ndarray) -> np.ndarray:
    """Orthonormal bases ``(cells, m, m - c)`` of the stresses each cell's constraint admits.

    In plain tensor components (shear ``s_ab`` once), the unknowns of the staggered grid.
    """
    c, m = rows.shape[-2:]
    dim = {3: 2, 6: 3}[m]
    plain = rows * np.where([a == b for a, b in _components(dim)], 1.0, rep.SQRT2)
    _, _, vt = np.linalg.svd(plain)  # (cells, m, m): the last m - c rows span the kernel
    return np.swapaxes(vt[:, c:, :], 1, 2)


def reduced_operator(
    rows: np.ndarray, shape: tuple[int, ...]
) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Force balance on the admissible stresses of every cell (the owned stencil only).

    With the owned stencil a cell's constraints involve its own unknowns only, so the
    stresses are ``s(x) = K(x) t(x)`` with ``K(x)`` a basis of what the cell admits
    (:func:`admissible_bases`), and the problem is force balance on ``t``: ``(m - c)`` unknowns
    per cell instead of ``m`` (d = 3: a square operator of 3 cells instead of 6 cells).
    Returns the operator ``D`` (``d cells x (m - c) cells``) and ``K`` (``m cells x (m - c)
    cells``, unknowns of :func:`staggered_operator` from ``t``).
    """
    dim = len(shape)
    ncell = math.prod(shape)
    m = rep.n_components(dim)
    bases = admissible_bases(rows)  # (cells, m, f)
    free = bases.shape[2]
    cell = np.arange(ncell)
    r_i = (np.arange(m)[:, None, None] * ncell + cell[None, None, :]).repeat(free, axis=1)
    c_i = (np.arange(free)[None, :, None] * ncell + cell[None, None, :]).repeat(m, axis=0)
    values = np.transpose(bases, (1, 2, 0))
    basis = sp.csr_matrix(
        (values.ravel(), (r_i.ravel(), c_i.ravel())), shape=(m * ncell, free * ncell)
    )
    balance = staggered_operator(rows, shape, "owned")[: dim * ncell]
    return (balance @ basis).tocsr(), basis


def _ordering(dim: int) -> str:
    return "nested_dissection" if dim == 3 else "colamd"


def _homogenize_staggered(rows, shape, stencil, rank_tol, null_tol, borders) -> Homogenized:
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


def _homogenize_residual(rows, shape, stencil, rank_tol, null_tol) -> Homogenized:
    dim = len(shape)
    m = rep.n_components(dim)
    ncell = math.prod(shape)
    if m * ncell > MAX_DENSE_UNKNOWNS:
        raise InputError(
            f"method: 'residual' is a dense check for small fields (at most "
            f"{MAX_DENSE_UNKNOWNS} unknowns, i.e. {MAX_DENSE_UNKNOWNS // m} cells in d = {dim}); "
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
    if method == "airy" and dim != 2:
        raise InputError("method: 'airy' (the Airy stress function) exists in d = 2 only")
    if method == "auto":
        method = "airy" if dim == 2 else "staggered"
    if tol is not None and not (isinstance(tol, (int, float)) and 0.0 < float(tol) < 2.0):
        raise InputError(f"tol: must be a number in (0, 2) (a projector distance), got {tol!r}")
    if (isinstance(max_factor, bool) or not isinstance(max_factor, (int, np.integer))
            or max_factor < 2 or max_factor & (max_factor - 1)):
        raise InputError(f"max_factor: must be a power of 2 >= 2, got {max_factor!r}")

    def solve(factor: int) -> Homogenized:
        field_s = p_field if factor == 1 else refine_field(p_field, factor)
        _dim, shape_s, rows_s = field_rows(field_s)
        if method == "airy":
            return _homogenize_airy(rows_s, shape_s, stencil, rank_tol, null_tol, int(borders))
        if method == "staggered":
            return _homogenize_staggered(rows_s, shape_s, stencil, rank_tol, null_tol,
                                         int(borders))
        return _homogenize_residual(rows_s, shape_s, stencil, rank_tol, null_tol)

    if tol is None:
        options = {"method": method, "stencil": stencil, "rank_tol": rank_tol,
                   "null_tol": null_tol, "borders": int(borders)}
        return replace(solve(1), _source=(p_field, options))
    return _refined_solve(solve, float(tol), int(max_factor))


#: Observed orders accepted for Richardson extrapolation (the owned stencil is first order
#: near a smooth limit; outside this range the convergence is not of a known order).
ORDER_RANGE: Final = (0.5, 4.0)
#: Two successive observed orders agree (the order is established) within this.
ORDER_AGREEMENT: Final = 0.5
REFINEMENT_RULE: Final = (
    "levels s = 1, 2, 4, ...: steps d_s = |P(s) - P(2s)| (projector distance); observed order "
    "p_s = log2(d_s / d_2s); the order is established when two successive p agree within "
    f"{ORDER_AGREEMENT:g} and lie in [{ORDER_RANGE[0]:g}, {ORDER_RANGE[1]:g}]; then the "
    "estimate is the Richardson correction d_last / (2^p - 1) and the result the extrapolated "
    "projector P(S) + (P(S) - P(S/2)) / (2^p - 1), projected onto its top eigenvectors (the "
    "effective constraint's count); else the estimate is the last step d_last and the result "
    "P(S) unextrapolated; stop when the estimate < tol (converged) or at max_factor (not "
    "converged); a change of the effective count between levels is not converging"
)


def _refined_solve(solve: Callable[[int], Homogenized], tol: float,
                   max_factor: int) -> Homogenized:
    """The refinement ladder of ``homogenize(tol=...)`` (:data:`REFINEMENT_RULE`)."""
    levels = [solve(1)]
    steps: list[float] = []
    orders: list[float] = []
    factor = 1
    estimate, order = math.inf, math.nan
    result = levels[0]
    while factor < max_factor:
        factor *= 2
        levels.append(solve(factor))
        coarse, fine = levels[-2], levels[-1]
        if fine.n_effective != coarse.n_effective:
            steps.append(math.inf)
            estimate, result = math.inf, fine
            continue
        steps.append(float(np.linalg.norm(fine.projector - coarse.projector)))
        result, estimate, order = fine, steps[-1], math.nan
        if len(steps) >= 2 and steps[-1] > 0 and math.isfinite(steps[-2]):
            orders.append(math.log2(steps[-2] / steps[-1]) if steps[-1] > 0 else math.inf)
        if len(orders) >= 2:
            p1, p2 = orders[-2], orders[-1]
            if (ORDER_RANGE[0] <= p2 <= ORDER_RANGE[1] and abs(p1 - p2) <= ORDER_AGREEMENT):
                order = p2
                correction = (fine.projector - coarse.projector) / (2.0**order - 1.0)
                estimate = steps[-1] / (2.0**order - 1.0)
                result = _extrapolated(fine, fine.projector + correction)
        if estimate < tol:
            break
    return replace(result, refinement=factor, order=order, converged=bool(estimate < tol),
                   refinement_steps=tuple(steps), _estimate=[float(estimate)],
                   tolerances={**result.tolerances, "tol": tol, "max_factor": max_factor})


def _extrapolated(fine: Homogenized, projector: np.ndarray) -> Homogenized:
    """``fine`` with the constraint of the extrapolated (symmetric) ``projector``: its top
    ``n_effective`` eigenvectors, in the canonical gauge."""
    k = fine.n_effective
    if k == 0:
        return fine
    sym = 0.5 * (projector + projector.T)
    _vals, vecs = np.linalg.eigh(sym)
    rows = vecs[:, ::-1][:, :k].T
    p = None
    if k == fine.n_block:
        rows_c = rep.canonical_rows(rows[None])
        p = rep.rows_to_p(rows_c)[0]
        rows = rows_c[0]
    return replace(fine, rows=rows, p=p, projector=rows.T @ rows)


# ------------------------------------------------------------------------------ the 2x1 rule
def hierarchical_rule(p_field, normals=None) -> np.ndarray:
    """The 2x1 rule on the same grid: cells ``2i, 2i+1`` joined along x, then y (then z), ...

    Parameters
    ----------
    p_field : array_like, shape (L, ..., L, d, d, d, d)
        ``L`` a power of 2 (the lattice mode's field).
    normals : sequence of unit vectors, optional
        The joining normal of each generation (``d log2 L`` of them).  Default: the grid axis
        being joined (the lattice mode).  Other normals keep the pairing of the grid but join
        across oblique planes, which separates artefacts of axis-aligned joining.

    Returns
    -------
    numpy.ndarray, shape (d, d, d, d)
        The rule's constraint for the whole period (canonical gauge).
    """
    dim, shape, rows = field_rows(p_field)
    side = shape[0]
    if len(set(shape)) != 1 or side & (side - 1):
        raise InputError(
            f"p_field: the rule needs an L x ... x L grid, L a power of 2; got {shape}"
        )
    generations = dim * int(round(math.log2(side)))
    if normals is not None and len(normals) != generations:
        raise InputError(
            f"normals: need one per generation ({generations} for L = {side}), got {len(normals)}"
        )
    c, m = rows.shape[-2:]
    grid = rows.reshape(shape + (c, m))
    for g in range(generations):
        axis = g % dim
        normal = axis if normals is None else normals[g]
        moved = np.moveaxis(grid, axis, 0)
        first = np.ascontiguousarray(moved[0::2]).reshape(-1, c, m)
        second = np.ascontiguousarray(moved[1::2]).reshape(-1, c, m)
        joined, report = bm.combine_rows(first, second, normal, dim)
        if report.rank_changed.size:
            raise bm.DegenerateJoinError(
                f"generation {g + 1}: {report.rank_changed.size} join(s) of the rule have "
                "composites of more than c constraints"
            )
        new_shape = (moved.shape[0] // 2,) + moved.shape[1:]
        grid = np.ascontiguousarray(np.moveaxis(joined.reshape(new_shape), 0, axis))
    return rep.rows_to_p(grid.reshape(c, m)[None])[0]
