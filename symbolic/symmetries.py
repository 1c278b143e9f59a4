"""Exact linear symmetries of the 2x1 block map (sympy).

A linear map ``R`` of Mandel space acts on a constraint by acting on each of its rows,
``q_a -> R q_a`` (rows matrix ``Q -> Q R^T``).  ``R`` is a *symmetry of the join with normal n*
when ``F_n(Q' R^T, Q'' R^T)`` and ``F_n(Q', Q'') R^T`` are the same constraint (same row space,
i.e. equal up to the gauge) for every pair of blocks; a symmetry of every normal of a schedule
commutes with the whole pool iteration, so an ensemble and its image under ``R`` are one
measurement.

Criterion (proved here, checked exactly per candidate)
------------------------------------------------------
Let ``J_n = {D symmetric : D n = 0}`` be the ``c``-dimensional space of admissible tangential
jumps and ``T`` an ``m x c`` Mandel basis of it (for an axis normal: the Mandel unit vectors of
the tangential components, so that ``Q T = Q_tt``).  The division-free join for any normal is
(same elimination as :mod:`symbolic.derivation`, with ``D = T delta``)::

    F_n(Q', Q'') = det(Q'' T) adj(Q' T) Q' + det(Q' T) adj(Q'' T) Q''.

If ``R^T T = T A`` for a ``c x c`` matrix ``A`` (``R^T`` maps ``J_n`` into itself), then
``(Q R^T) T = (Q T) A`` and, since ``det(XA) = det X det A`` and ``adj(XA) = adj(A) adj(X)``,

    F_n(Q' R^T, Q'' R^T) = det(A) adj(A) F_n(Q', Q'') R^T                     (*)

exactly: ``R`` is a symmetry with the explicit gauge ``G = det(A) adj(A)``.  In the chart
``X = (Q T)^{-1} Q`` of the normal the join is the arithmetic mean, and ``R`` acts there as the
linear map ``X -> A^{-1} X R^T``, which commutes with averaging.  The maps with ``R^T J_n ⊆
J_n`` for every normal form an algebra (a linear space closed under products), returned by
:func:`symmetry_algebra`; its invertible elements are a (generally continuous, non-orthogonal)
group of symmetries.

Candidates searched (finite group)
----------------------------------
The hyperoctahedral group of Mandel space: every signed permutation matrix of the ``m`` Mandel
components, ``(R q)_i = s_i q_{sigma(i)}`` (``2^m m!`` matrices; ``R`` and ``-R`` are the same
map of constraints, so ``2^(m-1) m!`` candidates: 24 in d = 2, 23040 in d = 3).  It contains
the Mandel images of every lab signed axis permutation ``s -> O s O^T`` (``O`` in the
symmetry group of the square / cube: sign flips and permutations of the lab axes) and every sign
flip of a single Mandel component such as ``q_yy -> -q_yy``, which is not a lab map.  Signed
permutations are orthogonal, so they also map projector distances exactly.

Each candidate is decided exactly:

* accepted when ``R^T T = T A`` holds exactly for every normal (then (*) holds; the lemma
  ``det(X2 A) adj(X1 A) = det(A) adj(A) det(X2) adj(X1)`` is checked symbolically once per
  ``c`` by :func:`gauge_lemma_holds`, and :func:`verify_directly` checks (*) itself on the
  project's symbolic join :func:`symbolic.derivation.block_map` for any element);
* rejected by an exact rational counterexample: integer blocks ``Q', Q''`` for which
  ``F(Q' R^T, Q'' R^T)`` does not annihilate ``R ker F(Q', Q'')``.  If no counterexample is
  found the function raises instead of guessing.

Continuous rotations
--------------------
:func:`rotation_algebra` returns the antisymmetric generators ``W`` whose Mandel action lies in
the symmetry algebra: the lab rotations that commute with every join of the list (e.g. the
rotations about ``x`` in d = 3 when ``x`` is the only normal).  A schedule that draws the normal
from a rotation-invariant law (``random_direction``) is in addition equivariant under every lab
rotation ``O`` (``F_{On}(M Q', M Q'') = M F_n(Q', Q'')``), a symmetry of the law of the flow
rather than of each join; :func:`schedule_symmetries` reports both kinds per schedule.
"""

from __future__ import annotations

import itertools
import random
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import sympy as sp

from symbolic.conventions import (
    AXIS_NAMES,
    check_dim,
    component_names,
    isotropic_mandel,
    mandel_to_tensor,
    n_components,
    n_constraints,
    tangential_indices,
    tensor_to_mandel,
)
from symbolic.derivation import block_map, same_row_space
from symbolic.stability import FPA_POINT_D3, PRESSURELESS_POINT_D3, _complement_rows

SCHEDULES = ("alternating", "fixed", "random_axis", "random_direction")

Normal = int | str | Sequence[Any]


# ----------------------------------------------------------------------------- normals
def normal_vector(dim: int, normal: Normal) -> sp.Matrix:
    """Exact column vector of a joining normal (axis index, axis name or direction).

    Parameters
    ----------
    dim : int
        Spatial dimension.
    normal : int, str or sequence
        Axis index (0 = x), axis name (``"x"``) or a direction with ``dim`` exact-convertible
        entries (need not be normalised: ``J_n`` does not depend on the length).

    Returns
    -------
    sympy.Matrix
        ``dim x 1``.
    """
    check_dim(dim)
    if isinstance(normal, str):
        if normal not in AXIS_NAMES[:dim]:
            raise ValueError(
                f"normal: axis name must be one of {AXIS_NAMES[:dim]!r}, got {normal!r}")
        normal = AXIS_NAMES.index(normal)
    if isinstance(normal, int) and not isinstance(normal, bool):
        if not 0 <= normal < dim:
            raise ValueError(f"normal: axis index must be in [0, {dim}), got {normal}")
        return sp.Matrix([1 if k == normal else 0 for k in range(dim)])
    vec = sp.Matrix([sp.nsimplify(x) for x in normal])
    if vec.shape != (dim, 1) or vec.is_zero_matrix:
        raise ValueError(f"normal: expected a nonzero direction with {dim} entries, got {normal!r}")
    return vec


def axis_of(vec: sp.Matrix) -> int | None:
    """Axis index if ``vec`` is along a lab axis, else ``None``."""
    nonzero = [k for k in range(vec.rows) if vec[k] != 0]
    return nonzero[0] if len(nonzero) == 1 else None


def jump_basis(dim: int, normal: Normal) -> sp.Matrix:
    """``m x c`` Mandel basis ``T`` of the tangential jumps ``J_n = {D : D n = 0}``.

    For an axis normal the columns are the Mandel unit vectors of the tangential components, so
    ``Q T`` is the ``Q_tt`` of :mod:`symbolic.derivation`.
    """
    vec = normal_vector(dim, normal)
    m = n_components(dim)
    axis = axis_of(vec)
    if axis is not None:
        return sp.Matrix.hstack(*[sp.eye(m)[:, k] for k in tangential_indices(dim, axis)])
    # D n = 0 is linear in the Mandel vector of D
    rows = []
    for i in range(dim):
        rows.append([(mandel_to_tensor(sp.eye(m)[k, :], dim) * vec)[i] for k in range(m)])
    basis = sp.Matrix(rows).nullspace()
    if len(basis) != n_constraints(dim):
        raise RuntimeError("jump space has the wrong dimension")
    return sp.Matrix.hstack(*basis)


def composite(rows1: sp.Matrix, rows2: sp.Matrix, dim: int, normal: Normal) -> sp.Matrix:
    """Division-free composite ``det(Q''T) adj(Q'T) Q' + det(Q'T) adj(Q''T) Q''``.

    For an axis normal this is exactly :attr:`symbolic.derivation.BlockMap.composite`; for an
    oblique normal ``T`` is the basis of :func:`jump_basis` (same elimination of the jump).
    """
    t = jump_basis(dim, normal)
    t1, t2 = rows1 * t, rows2 * t
    return (t2.det() * t1.adjugate() * rows1 + t1.det() * t2.adjugate() * rows2).applyfunc(
        sp.expand)


# ------------------------------------------------------------------------ exact criteria
def _complement_projector(t: sp.Matrix) -> sp.Matrix:
    return sp.eye(t.rows) - t * (t.T * t).inv() * t.T


def structural_gauge(r: sp.Matrix, dim: int, normal: Normal) -> sp.Matrix | None:
    """``A`` with ``R^T T = T A`` exactly (``R^T`` preserves ``J_n``), else ``None``.

    The gauge of (*) in the module docstring is then ``det(A) adj(A)``.
    """
    t = jump_basis(dim, normal)
    b = r.T * t
    a = ((t.T * t).inv() * t.T * b).applyfunc(sp.radsimp)
    if (b - t * a).applyfunc(sp.simplify).is_zero_matrix:
        return a
    return None


@cache
def gauge_lemma_holds(c: int) -> bool:
    """Symbolic check of ``det(X2 A) adj(X1 A) = det(A) adj(A) det(X2) adj(X1)`` (c x c)."""
    x1 = sp.Matrix(c, c, lambda i, j: sp.Symbol(f"x1_{i}{j}"))
    x2 = sp.Matrix(c, c, lambda i, j: sp.Symbol(f"x2_{i}{j}"))
    a = sp.Matrix(c, c, lambda i, j: sp.Symbol(f"a_{i}{j}"))
    lhs = (x2 * a).det() * (x1 * a).adjugate()
    rhs = a.det() * a.adjugate() * x2.det() * x1.adjugate()
    return (lhs - rhs).applyfunc(sp.expand).is_zero_matrix


def verify_directly(r: sp.Matrix, dim: int, normal: Normal) -> bool:
    """Exact check of (*) with the symbolic join: ``F(Q'R^T, Q''R^T) = G F(Q', Q'') R^T``.

    For an axis normal ``F`` is the derived :func:`symbolic.derivation.block_map` (from force
    balance); for an oblique one, :func:`composite`.  ``G = det(A) adj(A)`` with ``A`` from
    :func:`structural_gauge`; returns ``False`` if ``R`` does not preserve ``J_n``.
    """
    a = structural_gauge(r, dim, normal)
    if a is None:
        return False
    vec = normal_vector(dim, normal)
    axis = axis_of(vec)
    if axis is not None:
        bm = block_map(dim, axis)
        rows1, rows2, f = bm.rows1, bm.rows2, bm.composite
    else:
        bm = block_map(dim, 0)
        rows1, rows2 = bm.rows1, bm.rows2
        f = composite(rows1, rows2, dim, vec)
    sub = dict(zip(tuple(rows1), tuple(rows1 * r.T), strict=True))
    sub.update(zip(tuple(rows2), tuple(rows2 * r.T), strict=True))
    lhs = f.xreplace(sub)
    rhs = a.det() * a.adjugate() * f * r.T
    return (lhs - rhs).applyfunc(sp.expand).is_zero_matrix


# ---------------------------------------------------------------- exact counterexamples
def _int_det(x: list[list[int]]) -> int:
    if len(x) == 1:
        return x[0][0]
    (a, b, c), (d, e, f), (g, h, i) = x
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def _int_adj(x: list[list[int]]) -> list[list[int]]:
    if len(x) == 1:
        return [[1]]
    n = 3
    out = [[0] * n for _ in range(n)]
    for i in range(n):
        for j in range(n):
            minor = [[x[r][k] for k in range(n) if k != j] for r in range(n) if r != i]
            out[j][i] = (-1) ** (i + j) * (minor[0][0] * minor[1][1] - minor[0][1] * minor[1][0])
    return out


def _int_composite(q1: list[list[int]], q2: list[list[int]], tang: tuple[int, ...]
                   ) -> list[list[int]]:
    t1 = [[row[k] for k in tang] for row in q1]
    t2 = [[row[k] for k in tang] for row in q2]
    d1, d2 = _int_det(t1), _int_det(t2)
    a1, a2 = _int_adj(t1), _int_adj(t2)
    c, m = len(q1), len(q1[0])
    return [[d2 * sum(a1[r][j] * q1[j][k] for j in range(c))
             + d1 * sum(a2[r][j] * q2[j][k] for j in range(c)) for k in range(m)]
            for r in range(c)]


@dataclass(frozen=True)
class _Probe:
    """Integer blocks and an integer kernel basis of their composite, for one axis normal."""

    q1: tuple[tuple[int, ...], ...]
    q2: tuple[tuple[int, ...], ...]
    kernel: tuple[tuple[int, ...], ...]


@cache
def _probes(dim: int, axis: int, count: int = 4, seed: int = 0) -> tuple[_Probe, ...]:
    rng = random.Random(1000 * seed + 10 * dim + axis)
    c, m = n_constraints(dim), n_components(dim)
    tang = tangential_indices(dim, axis)
    out = []
    while len(out) < count:
        q1 = [[rng.randint(-4, 4) for _ in range(m)] for _ in range(c)]
        q2 = [[rng.randint(-4, 4) for _ in range(m)] for _ in range(c)]
        f = sp.Matrix(_int_composite(q1, q2, tang))
        if f.rank() != c:
            continue
        kern = []
        for v in f.nullspace():
            den = sp.ilcm(*[sp.fraction(x)[1] for x in v])
            kern.append(tuple(int(x * den) for x in v))
        out.append(_Probe(tuple(map(tuple, q1)), tuple(map(tuple, q2)), tuple(kern)))
    return tuple(out)


def _signed_perm_counterexample(sigma: tuple[int, ...], signs: tuple[int, ...], dim: int,
                                axis: int) -> bool:
    """True iff an integer pair shows exactly that the signed permutation is no symmetry."""
    tang = tangential_indices(dim, axis)
    m = len(sigma)

    def act(q: tuple[tuple[int, ...], ...]) -> list[list[int]]:
        return [[signs[i] * row[sigma[i]] for i in range(m)] for row in q]

    for probe in _probes(dim, axis):
        f1 = _int_composite(act(probe.q1), act(probe.q2), tang)
        for k in probe.kernel:
            rk = [signs[i] * k[sigma[i]] for i in range(m)]
            if any(sum(row[i] * rk[i] for i in range(m)) for row in f1):
                return True
    return False


def _exact_counterexample(r: sp.Matrix, dim: int, normal: Normal, tries: int = 6) -> bool:
    """General (sympy) exact counterexample search at random rational pairs."""
    rng = random.Random(7)
    c, m = n_constraints(dim), n_components(dim)
    for _ in range(tries):
        q1 = sp.Matrix(c, m, lambda i, j: rng.randint(-4, 4))
        q2 = sp.Matrix(c, m, lambda i, j: rng.randint(-4, 4))
        f = composite(q1, q2, dim, normal)
        if f.rank() != c:
            continue
        if not same_row_space(composite(q1 * r.T, q2 * r.T, dim, normal), f * r.T):
            return True
    return False


# ------------------------------------------------------------------------ the finite group
def signed_permutation(sigma: Sequence[int], signs: Sequence[int]) -> sp.ImmutableMatrix:
    """Matrix with ``(R q)_i = signs[i] q_{sigma[i]}``."""
    m = len(sigma)
    out = sp.zeros(m, m)
    for i in range(m):
        out[i, sigma[i]] = signs[i]
    return sp.ImmutableMatrix(out)


def describe_signed_permutation(sigma: Sequence[int], signs: Sequence[int], dim: int) -> str:
    """Readable name such as ``"q_yy -> -q_yy"`` (image component ``i`` = ``s_i q_sigma(i)``)."""
    names = component_names(dim)
    parts = [f"q_{names[i]} -> {'-' if signs[i] < 0 else ''}q_{names[sigma[i]]}"
             for i in range(len(sigma)) if sigma[i] != i or signs[i] < 0]
    return " and ".join(parts) if parts else "identity"


def _as_signed_permutation(r: sp.Matrix) -> tuple[tuple[int, ...], tuple[int, ...]]:
    sigma, signs = [], []
    for i in range(r.rows):
        cols = [j for j in range(r.cols) if r[i, j] != 0]
        if len(cols) != 1 or abs(r[i, cols[0]]) != 1:
            raise ValueError("not a signed permutation matrix")
        sigma.append(cols[0])
        signs.append(int(r[i, cols[0]]))
    return tuple(sigma), tuple(signs)


def _canonical(sigma: tuple[int, ...], signs: tuple[int, ...]) -> tuple[tuple[int, ...], ...]:
    """Representative of ``{R, -R}``: the sign of image component 0 made positive."""
    if signs[0] < 0:
        signs = tuple(-s for s in signs)
    return sigma, signs


def lab_mandel_map(o: sp.Matrix) -> sp.ImmutableMatrix:
    """Mandel matrix of ``s -> O s O^T`` (orthogonal if ``O`` is)."""
    dim = o.rows
    m = n_components(dim)
    cols = [tensor_to_mandel(o * mandel_to_tensor(sp.eye(m)[k, :], dim) * o.T, dim).T
            for k in range(m)]
    return sp.ImmutableMatrix(sp.Matrix.hstack(*cols))


@cache
def lab_signed_permutations(dim: int) -> frozenset[tuple[tuple[int, ...], ...]]:
    """Canonical signed permutations of Mandel space induced by lab signed axis permutations."""
    out = set()
    for perm in itertools.permutations(range(dim)):
        for signs in itertools.product((1, -1), repeat=dim):
            o = sp.zeros(dim, dim)
            for i in range(dim):
                o[i, perm[i]] = signs[i]
            out.add(_canonical(*_as_signed_permutation(lab_mandel_map(o))))
    return frozenset(out)


def _mandel_generator(w: sp.Matrix) -> sp.Matrix:
    """Mandel matrix of the infinitesimal rotation ``s -> W s - s W``."""
    dim = w.rows
    m = n_components(dim)
    cols = [tensor_to_mandel(w * mandel_to_tensor(sp.eye(m)[k, :], dim)
                             - mandel_to_tensor(sp.eye(m)[k, :], dim) * w, dim).T
            for k in range(m)]
    return sp.Matrix.hstack(*cols)


def _rotation_generators(dim: int) -> list[sp.Matrix]:
    gens = []
    for i, j in ((0, 1),) if dim == 2 else ((1, 2), (0, 2), (0, 1)):
        w = sp.zeros(dim, dim)
        w[i, j], w[j, i] = -1, 1
        gens.append(w)
    return gens


def _linear_conditions(matrix_of: Any, n_unknowns: int, dim: int,
                       normals: Sequence[sp.Matrix]) -> sp.Matrix:
    """Coefficient matrix of ``P_perp X^T T = 0`` for ``X = matrix_of(coefficients)``."""
    unknowns = sp.symbols(f"u0:{n_unknowns}")
    x = matrix_of(unknowns)
    eqs = []
    for vec in normals:
        t = jump_basis(dim, vec)
        eqs.extend(list((_complement_projector(t) * x.T * t).applyfunc(sp.expand)))
    coeffs, _ = sp.linear_eq_to_matrix(eqs, list(unknowns))
    return coeffs


@cache
def _algebra(dim: int, normals: tuple[sp.ImmutableMatrix, ...]) -> tuple[sp.ImmutableMatrix, ...]:
    m = n_components(dim)
    coeffs = _linear_conditions(lambda u: sp.Matrix(m, m, list(u)), m * m, dim, normals)
    basis = coeffs.nullspace() if coeffs.rows else [sp.eye(m * m)[:, k] for k in range(m * m)]
    return tuple(sp.ImmutableMatrix(sp.Matrix(m, m, list(v)).applyfunc(sp.radsimp))
                 for v in basis)


@cache
def _rotations(dim: int, normals: tuple[sp.ImmutableMatrix, ...]) -> tuple[sp.ImmutableMatrix, ...]:
    gens = _rotation_generators(dim)

    def matrix_of(u: Sequence[sp.Symbol]) -> sp.Matrix:
        return _mandel_generator(sum((ui * g for ui, g in zip(u, gens, strict=True)),
                                     sp.zeros(dim, dim)))

    coeffs = _linear_conditions(matrix_of, len(gens), dim, normals)
    basis = coeffs.nullspace() if coeffs.rows else [sp.eye(len(gens))[:, k]
                                                    for k in range(len(gens))]
    return tuple(sp.ImmutableMatrix(sum((v[k] * gens[k] for k in range(len(gens))),
                                        sp.zeros(dim, dim))) for v in basis)


def _normalised(dim: int, normals: Sequence[Normal]) -> tuple[sp.ImmutableMatrix, ...]:
    if len(normals) == 0:
        raise ValueError("normals: give at least one joining normal")
    return tuple(sp.ImmutableMatrix(normal_vector(dim, n)) for n in normals)


def symmetry_algebra(dim: int, normals: Sequence[Normal]) -> tuple[sp.ImmutableMatrix, ...]:
    """Basis of ``{R : R^T J_n ⊆ J_n for every normal}`` (exact ``m x m`` matrices).

    Its invertible elements are symmetries of every join of the list, by (*) of the module
    docstring.  Examples: d = 2, normals x and y: ``R`` with rows ``xx`` and ``yy`` multiples of
    the unit rows (dimension 5: the diagonal scalings and ``q_xy -> q_xy + u q_xx + v q_yy``).
    """
    return _algebra(dim, _normalised(dim, normals))


def rotation_algebra(dim: int, normals: Sequence[Normal]) -> tuple[sp.ImmutableMatrix, ...]:
    """Antisymmetric ``d x d`` generators of the lab rotations that commute with every join."""
    return _rotations(dim, _normalised(dim, normals))


def in_symmetry_algebra(r: sp.Matrix, dim: int, normals: Sequence[Normal]) -> bool:
    """Exact: ``R^T`` preserves every ``J_n`` (so an invertible ``R`` is a symmetry)."""
    return all(structural_gauge(sp.Matrix(r), dim, n) is not None for n in normals)


@dataclass(frozen=True)
class SymmetryGroup:
    """The exact symmetries of the joins with the given normals.

    Iterating gives the finite group (signed permutations of Mandel space, one of each pair
    ``{R, -R}``).

    Attributes
    ----------
    dim : int
    normals : tuple of sympy.ImmutableMatrix
        Exact normal directions.
    elements : tuple of sympy.ImmutableMatrix
        Signed permutations ``R`` that are symmetries of every join (each decided exactly).
    names : tuple of str
        Readable name of each element (``"q_yy -> -q_yy"``).
    lab : tuple of bool
        Whether each element is induced by a lab signed axis permutation ``s -> O s O^T``.
    gauges : tuple of tuple of sympy.ImmutableMatrix
        Per element and normal, the exact gauge ``G`` of ``F(Q'R^T, Q''R^T) = G F(Q', Q'') R^T``.
    algebra : tuple of sympy.ImmutableMatrix
        Basis of the full (continuous) symmetry algebra, :func:`symmetry_algebra`.
    rotations : tuple of sympy.ImmutableMatrix
        Generators of the lab rotations that commute with every join (:func:`rotation_algebra`).
    rejected : int
        Number of candidates rejected by an exact counterexample.
    """

    dim: int
    normals: tuple[sp.ImmutableMatrix, ...]
    elements: tuple[sp.ImmutableMatrix, ...]
    names: tuple[str, ...]
    lab: tuple[bool, ...]
    gauges: tuple[tuple[sp.ImmutableMatrix, ...], ...]
    algebra: tuple[sp.ImmutableMatrix, ...]
    rotations: tuple[sp.ImmutableMatrix, ...]
    rejected: int

    def __iter__(self) -> Iterator[sp.ImmutableMatrix]:
        return iter(self.elements)

    def __len__(self) -> int:
        return len(self.elements)

    def __contains__(self, r: object) -> bool:
        mat = sp.Matrix(r)
        return any(mat == e or mat == -e for e in self.elements)

    def name_of(self, r: sp.Matrix) -> str:
        """Name of element ``r`` (or ``-r``)."""
        mat = sp.Matrix(r)
        for e, name in zip(self.elements, self.names, strict=True):
            if mat == e or mat == -e:
                return name
        raise KeyError("not an element of the finite group")

    def non_lab(self) -> tuple[sp.ImmutableMatrix, ...]:
        """Elements that are not lab maps (e.g. ``q_yy -> -q_yy``)."""
        return tuple(e for e, lab in zip(self.elements, self.lab, strict=True) if not lab)

    def summary(self) -> dict[str, object]:
        """JSON-serialisable description."""
        return {
            "dim": self.dim,
            "normals": [[str(x) for x in n] for n in self.normals],
            "candidates": "signed permutations of Mandel space modulo -1 "
                          f"({len(self.elements) + self.rejected} searched)",
            "order": len(self.elements),
            "elements": [{"name": n, "lab_map": lab, "matrix": [[str(x) for x in row]
                                                                for row in e.tolist()]}
                         for e, n, lab in zip(self.elements, self.names, self.lab, strict=True)],
            "algebra_dimension": len(self.algebra),
            "rotation_generators": [[[str(x) for x in row] for row in w.tolist()]
                                    for w in self.rotations],
        }


@cache
def _symmetries(dim: int, normals: tuple[sp.ImmutableMatrix, ...]) -> SymmetryGroup:
    m = n_components(dim)
    axes = [axis_of(sp.Matrix(n)) for n in normals]
    tang = {a: set(tangential_indices(dim, a)) for a in axes if a is not None}
    lab = lab_signed_permutations(dim)
    kept, rejected = [], 0
    for sigma in itertools.permutations(range(m)):
        for tail in itertools.product((1, -1), repeat=m - 1):
            signs = (1, *tail)
            # axis normals: R^T preserves J_a iff sigma maps the tangential set onto itself
            ok = all(set(sigma[k] for k in tang[a]) == tang[a] for a in tang)
            if not ok:
                bad = next(a for a in tang if set(sigma[k] for k in tang[a]) != tang[a])
                if not _signed_perm_counterexample(sigma, signs, dim, bad):
                    raise RuntimeError(
                        f"undecided candidate {describe_signed_permutation(sigma, signs, dim)}")
                rejected += 1
                continue
            r = signed_permutation(sigma, signs)
            obl = [n for n, a in zip(normals, axes, strict=True) if a is None]
            fails = [n for n in obl if structural_gauge(r, dim, n) is None]
            if fails:
                if not _exact_counterexample(r, dim, fails[0]):
                    raise RuntimeError(
                        f"undecided candidate {describe_signed_permutation(sigma, signs, dim)}")
                rejected += 1
                continue
            kept.append((sigma, signs, r))
    if not gauge_lemma_holds(n_constraints(dim)):
        raise RuntimeError("gauge lemma failed")  # pragma: no cover - an identity of sympy
    elements = tuple(r for _, _, r in kept)
    gauges = tuple(
        tuple(sp.ImmutableMatrix((lambda a: a.det() * a.adjugate())(structural_gauge(r, dim, n)))
              for n in normals) for r in elements)
    return SymmetryGroup(
        dim=dim,
        normals=normals,
        elements=elements,
        names=tuple(describe_signed_permutation(s, g, dim) for s, g, _ in kept),
        lab=tuple((s, g) in lab for s, g, _ in kept),
        gauges=gauges,
        algebra=_algebra(dim, normals),
        rotations=_rotations(dim, normals),
        rejected=rejected,
    )


def symmetries(dim: int, normals: Sequence[Normal]) -> SymmetryGroup:
    """The exact linear symmetries of the joins with every normal of ``normals``.

    Parameters
    ----------
    dim : int
        Spatial dimension, 2 or 3.
    normals : sequence
        Joining normals: axis indices (0 = x), axis names (``"x"``) or exact directions such as
        ``(1, 1)`` (oblique).

    Returns
    -------
    SymmetryGroup
        The finite group of signed permutations of Mandel space that commute with every join up
        to the gauge (each candidate decided exactly; see the module docstring), iterable, with
        names, the lab-map flag, the exact gauges, and the continuous symmetry algebra and
        rotation generators the normals allow.

    Examples
    --------
    >>> g = symmetries(2, ["x", "y"])
    >>> sp.diag(1, -1, 1) in g
    True
    >>> sp.diag(1, -1, 1) in symmetries(2, ["x", "y", (1, 1)])
    False
    """
    return _symmetries(dim, _normalised(dim, normals))


# --------------------------------------------------------------------- schedules, landmarks
def schedule_normals(dim: int, schedule: str, normal: int = 0) -> tuple[Normal, ...]:
    """Normals a schedule joins with (``random_direction``: a generic set standing for all).

    For ``random_direction`` the pointwise symmetries of *every* direction are those of the axes
    plus generic oblique directions (the jump spaces of all directions span every constraint of
    the algebra's conditions); the returned set is axes + ``(1, 1[, 0])``, ``(1, 2[, 3])``, ...
    """
    check_dim(dim)
    if schedule not in SCHEDULES:
        raise ValueError(f"schedule: unknown {schedule!r}; allowed: {', '.join(SCHEDULES)}")
    if schedule == "fixed":
        return (normal,)
    axes = tuple(range(dim))
    if schedule in ("alternating", "random_axis"):
        return axes
    if dim == 2:
        return axes + ((1, 1), (1, 2))
    return axes + ((1, 1, 0), (1, 0, 1), (0, 1, 1), (1, 2, 3))


def _lab_maps_of_schedule(dim: int, schedule: str, normal: int) -> list[tuple[str, sp.Matrix]]:
    """Lab orthogonal maps under which the schedule's law of normals is invariant.

    alternating: lab maps that keep every axis (sign flips) and cyclic axis permutations (the
    cycle shifted by a phase); fixed: maps keeping the normal's axis; random_axis: every lab
    signed axis permutation; random_direction: every rotation (represented here by the signed
    axis permutations and the exact rational rotations that build the landmarks).
    """
    out = []
    for perm in itertools.permutations(range(dim)):
        for signs in itertools.product((1, -1), repeat=dim):
            o = sp.zeros(dim, dim)
            for i in range(dim):
                o[i, perm[i]] = signs[i]
            cyclic = all(perm[(i + 1) % dim] == (perm[i] + 1) % dim for i in range(dim))
            keep = {
                "alternating": cyclic,
                "fixed": perm[normal] == normal,
                "random_axis": True,
                "random_direction": True,
            }[schedule]
            if keep:
                out.append((f"lab O = {o.tolist()}", o))
    if schedule == "random_direction":
        out.append((f"lab rotation {_ROTATION[dim].tolist()}", _ROTATION[dim]))
    return out


_C, _S = sp.Rational(3, 5), sp.Rational(4, 5)
#: Exact rational rotations used to build rotated landmarks (d = 2 by atan(4/3); d = 3 the
#: rotation of the unit quaternion (1, 1, 2, 3) / sqrt 15, generic).
_ROTATION = {
    2: sp.Matrix([[_C, -_S], [_S, _C]]),
    3: (lambda w, x, y, z: sp.Matrix([
        [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
    ]) / 15)(1, 1, 2, 3),
}


def _rotate_rows(rows: sp.Matrix, o: sp.Matrix) -> sp.Matrix:
    return rows * lab_mandel_map(o).T


@cache
def landmarks(dim: int) -> dict[str, sp.ImmutableMatrix]:
    """Exact Mandel rows of the named fixed points compared by :func:`trivial_comparisons`.

    d = 2: ``pressureless`` ``(1, 1, 0)``; ``fpa_lab`` ``(1, -1, 0)`` (principal axes of q
    along the lab axes); ``fpa_rotated`` (rotated by atan(4/3)); ``fpa_diagonal`` ``(0, 0, 1)``
    (45 degrees: ``q_tt = 0`` for both axis normals).  d = 3: ``pressureless_lab`` (rows
    ``I``, ``diag(1, -1, 0)``, ``e_xy``), ``fpa_lab`` (``diag(1, -1, 0)``, ``diag(1, 1, -2)``,
    ``e_xy``: the unrotated FPA base of :mod:`rgflow.ensembles`), their rotations by a generic
    exact rotation (``*_rotated``) and the generic exact points of :mod:`symbolic.stability`.
    """
    if check_dim(dim) == 2:
        out = {
            "pressureless": sp.Matrix([[1, 1, 0]]),
            "fpa_lab": sp.Matrix([[1, -1, 0]]),
            "fpa_diagonal": sp.Matrix([[0, 0, 1]]),
        }
        out["fpa_rotated"] = _rotate_rows(out["fpa_lab"], _ROTATION[2])
    else:
        exy = [0, 0, 0, 0, 0, 1]
        out = {
            "pressureless_lab": sp.Matrix([[1, 1, 1, 0, 0, 0], [1, -1, 0, 0, 0, 0], exy]),
            "fpa_lab": sp.Matrix([[1, -1, 0, 0, 0, 0], [1, 1, -2, 0, 0, 0], exy]),
            "pressureless_generic": PRESSURELESS_POINT_D3,
            "fpa_generic": FPA_POINT_D3,
        }
        out["pressureless_rotated"] = _rotate_rows(out["pressureless_lab"], _ROTATION[3])
        out["fpa_rotated"] = _rotate_rows(out["fpa_lab"], _ROTATION[3])
    return {k: sp.ImmutableMatrix(v) for k, v in out.items()}


def _algebra_witness(src: sp.Matrix, dst: sp.Matrix, basis: Sequence[sp.Matrix]
                     ) -> sp.Matrix | None:
    """An invertible element of the algebra mapping the row space of ``src`` onto ``dst``'s."""
    if not basis:
        return None
    m = src.cols
    coeffs = sp.symbols(f"w0:{len(basis)}")
    r = sum((c * b for c, b in zip(coeffs, basis, strict=True)), sp.zeros(m, m))
    perp = sp.eye(m) - dst.T * (dst * dst.T).inv() * dst
    eqs = list((perp * r * src.T).applyfunc(sp.expand))
    mat, _ = sp.linear_eq_to_matrix(eqs, list(coeffs))
    sols = mat.nullspace()
    if not sols:
        return None
    rng = random.Random(3)
    for _ in range(8):
        weights = [rng.randint(-5, 5) for _ in sols]
        vec = sum((w * s for w, s in zip(weights, sols, strict=True)), sp.zeros(len(basis), 1))
        cand = sum((vec[k] * basis[k] for k in range(len(basis))), sp.zeros(m, m))
        if cand.det() != 0:
            return cand.applyfunc(sp.radsimp)
    # no random invertible element: decide exactly whether det vanishes identically
    free = sp.symbols(f"z0:{len(sols)}")
    vec = sum((z * s for z, s in zip(free, sols, strict=True)), sp.zeros(len(basis), 1))
    gen = sum((vec[k] * basis[k] for k in range(len(basis))), sp.zeros(m, m))
    if sp.expand(gen.det()) == 0:
        return None
    raise RuntimeError("undecided: invertible element exists but was not found")


def _perp(dst: sp.Matrix) -> sp.Matrix:
    return (sp.eye(dst.cols) - dst.T * (dst * dst.T).inv() * dst).applyfunc(sp.radsimp)


def _maps_onto(r: sp.Matrix, src: sp.Matrix, perp_dst: sp.Matrix,
               floats: tuple[list[list[float]], list[list[float]]] | None = None) -> bool:
    """Exact: the rows of ``src R^T`` lie in the row space of ``dst`` (``R`` invertible).

    ``floats`` (float copies of ``perp_dst`` and ``src``) lets a clear float miss (residual
    above 1e-6, far beyond rounding) skip the exact product; every "yes" is exact.
    """
    if floats is not None:
        pf, sf = floats
        rf = [[float(x) for x in row] for row in r.tolist()]
        m = len(pf)
        img = [[sum(rf[i][k] * row[k] for k in range(m)) for i in range(m)] for row in sf]
        for v in img:
            for i in range(m):
                if abs(sum(pf[i][k] * v[k] for k in range(m))) > 1e-6:
                    return False
    return (perp_dst * r * src.T).applyfunc(sp.radsimp).is_zero_matrix


def _rotation_d2(src: sp.Matrix, dst: sp.Matrix) -> list[sp.Matrix]:
    """Mandel matrices of the lab rotations that may map d = 2 ``src`` onto ``dst``.

    A rotation by ``theta`` keeps the isotropic part and turns the deviator ``((q_xx - q_yy)
    / sqrt 2, sqrt 2 q_xy)`` by ``2 theta``; constraints with equal ``chi`` are one orbit.
    """
    e1 = sp.Matrix([1, 1, 0]) / sp.sqrt(2)
    e2 = sp.Matrix([1, -1, 0]) / sp.sqrt(2)
    e3 = sp.Matrix([0, 0, 1])
    out = []
    for sign in (1, -1):
        a, b = src.row(0).T, sign * dst.row(0).T
        ua, va, ub, vb = e2.dot(a), e3.dot(a), e2.dot(b), e3.dot(b)
        norm = sp.sqrt((ua * ua + va * va) * (ub * ub + vb * vb))
        if norm == 0:
            continue
        c = sp.radsimp((ua * ub + va * vb) / norm)
        s = sp.radsimp((ua * vb - va * ub) / norm)
        out.append((e1 * e1.T + c * (e2 * e2.T + e3 * e3.T) + s * (e3 * e2.T - e2 * e3.T)
                    ).applyfunc(sp.radsimp))
    return out


def chart_directions(rows: sp.Matrix) -> tuple[sp.Matrix, tuple[str, ...]]:
    """Labelled basis of perturbation directions (complement of the row space) at ``rows``.

    d = 2 FPA ``(a, -a, b)``: ``iso = (1, 1, 0)`` and the axis rotation ``rot = (-b, b, 2a)``;
    d = 2 pressureless: ``dev_n = (1, -1, 0)``, ``dev_s = (0, 0, 1)`` (as
    :mod:`symbolic.stability`); d = 3 FPA: ``iso`` then two ``dev``; otherwise an exact basis
    of the orthogonal complement (``n0``, ``n1``, ...).
    """
    iso = isotropic_mandel(3 if rows.cols == 6 else 2)
    traceless = (rows * iso.T).is_zero_matrix
    if rows.cols == 3 and traceless:
        a, b = rows[0, 0], rows[0, 2]
        return sp.Matrix([[1, 1, 0], [-b, b, 2 * a]]), ("iso", "rot")
    if rows.cols == 3 and same_row_space(rows, iso):
        return sp.Matrix([[1, -1, 0], [0, 0, 1]]), ("dev_n", "dev_s")
    if rows.cols == 6 and traceless:
        return _complement_rows(rows, [iso]), ("iso", "dev_a", "dev_b")
    comp = sp.Matrix.vstack(*[v.T for v in rows.nullspace()])
    return comp, tuple(f"n{k}" for k in range(comp.rows))


def perturbation_map(r: sp.Matrix, src: sp.Matrix, dst: sp.Matrix
                     ) -> tuple[sp.Matrix, tuple[str, ...], tuple[str, ...]]:
    """Linear map of chart perturbations induced by ``R`` from ``src`` to ``dst``.

    A perturbation is a row variation ``dQ`` modulo the row space, with coordinates
    ``dQ N^+`` on the labelled directions ``N`` of :func:`chart_directions` (row ``r`` of ``Q``
    moved along direction ``k`` is coordinate ``r:k``).  ``R`` sends ``Q + eps dQ`` to
    ``G (Q_dst + eps G^{-1} dQ R^T)`` with ``G = (Q R^T) Q_dst^+``.

    Returns
    -------
    matrix : sympy.Matrix
        ``(c k) x (c k)``; column ``j`` is the image of source coordinate ``j``.
    labels_src, labels_dst : tuple of str
        Direction labels of the two charts.
    """
    n_src, lab_src = chart_directions(src)
    n_dst, lab_dst = chart_directions(dst)
    npl = n_dst.T * (n_dst * n_dst.T).inv()
    gauge = (src * r.T) * dst.T * (dst * dst.T).inv()
    ginv = gauge.inv()
    c, k = src.rows, n_src.rows
    cols = []
    for i in range(c * k):
        dq = sp.zeros(c, src.cols)
        dq[i // k, :] = n_src.row(i % k)
        cols.append((ginv * dq * r.T * npl).reshape(c * k, 1))
    mat = sp.Matrix.hstack(*cols).applyfunc(lambda x: sp.expand(sp.radsimp(x)))
    return mat, lab_src, lab_dst


def _matrix_str(x: sp.Matrix) -> list[list[str]]:
    return [[str(v) for v in row] for row in x.tolist()]


@cache
def _trivial(dim: int, schedule: str, normal: int) -> tuple[dict[str, object], ...]:
    group = symmetries(dim, schedule_normals(dim, schedule, normal))
    points = landmarks(dim)
    names = list(points)
    out = []
    lab_maps = [(name, lab_mandel_map(o)) for name, o in _lab_maps_of_schedule(dim, schedule,
                                                                             normal)]
    for a, b in itertools.combinations(names, 2):
        src, dst = sp.Matrix(points[a]), sp.Matrix(points[b])
        perp = _perp(dst)
        floats = ([[float(x) for x in row] for row in perp.tolist()],
                  [[float(x) for x in row] for row in src.tolist()])
        found: dict[str, object] | None = None
        for e, name in zip(group.elements, group.names, strict=True):
            if _maps_onto(e, src, perp, floats):
                found = {"kind": "finite symmetry of every join (orthogonal, signed "
                                 "permutation of Mandel components)", "map": name, "matrix": e}
                break
        extra = _rotation_d2(src, dst) if dim == 2 and schedule == "random_direction" else []
        if found is None:
            for name, mm in lab_maps + [("lab rotation", r) for r in extra]:
                if _maps_onto(mm, src, perp, floats):
                    found = {"kind": "lab orthogonal map leaving the schedule's law of normals "
                                     "invariant (equivariance)", "map": name, "matrix": mm}
                    break
        if found is None:
            wit = _algebra_witness(src, dst, group.algebra)
            if wit is not None:
                found = {"kind": "continuous (non-orthogonal) linear symmetry of every join",
                         "map": "element of the symmetry algebra", "matrix": wit}
        if found is None:
            continue
        r = sp.Matrix(found["matrix"])
        pmap, lab_src, lab_dst = perturbation_map(r, src, dst)
        out.append({
            "schedule": schedule,
            "a": a,
            "b": b,
            "kind": found["kind"],
            "map": found["map"],
            "matrix": _matrix_str(r),
            "orthogonal": bool((r * r.T - sp.eye(r.rows)).applyfunc(sp.simplify).is_zero_matrix),
            "perturbation_map": _matrix_str(pmap),
            "perturbation_labels": (lab_src, lab_dst),
        })
    return tuple(out)


def trivial_comparisons(dim: int, schedule: str, normal: int = 0) -> list[dict[str, object]]:
    """Pairs of named fixed points that a symmetry of ``schedule`` makes one measurement.

    Parameters
    ----------
    dim : int
        2 or 3.
    schedule : {"alternating", "fixed", "random_axis", "random_direction"}
        The joining schedule (``fixed`` uses ``normal``).
    normal : int
        Axis of the ``fixed`` schedule.

    Returns
    -------
    list of dict
        One entry per related pair of :func:`landmarks` (``a``, ``b``) with the ``kind`` of
        symmetry (a finite signed permutation commuting with every join, a lab map leaving the
        law of normals invariant, or a continuous non-orthogonal element of the symmetry
        algebra), the exact ``matrix`` ``R`` (``Q_b ~ Q_a R^T``), whether it is orthogonal (then
        projector distances, hence distances to the image set, are preserved), and the
        ``perturbation_map`` it induces between the two charts, with the direction labels of
        each (``perturbation_labels``; how e.g. an isotropic kick of FPA corresponds to a
        deviatoric kick of pressureless).  Pairs not listed are not related
        by any map searched (signed permutations, the schedule's lab maps, the algebra).

    Notes
    -----
    What "one measurement" means depends on the kind.  An orthogonal map (finite group, lab
    map) sends a population and its statistics (projector distances, distances to the image
    set, chart spreads) over exactly, so the two studies are the same numbers.  A
    non-orthogonal element of the algebra conjugates the flows, so the linearised growth rates
    (eigenvalues) at the two points are equal, but it distorts the shape of the kicks (an
    isotropic GOE cloud is not mapped to one) and the projector metric, so observables of
    clouds built the same way at both points are related only through ``perturbation_map``.
    The lab maps of ``random_axis`` / ``random_direction`` are symmetries of the law of the
    schedule, not of each join: they relate the flows in distribution.
    """
    return [dict(e) for e in _trivial(check_dim(dim), schedule, normal)]


def schedule_symmetries(dim: int, schedule: str, normal: int = 0) -> dict[str, object]:
    """Summary per schedule: pointwise group, algebra dimension, rotations, equivariance."""
    group = symmetries(dim, schedule_normals(dim, schedule, normal))
    equiv = {
        "alternating": "lab sign flips of axes; cyclic axis permutations (cycle phase shift)",
        "fixed": f"lab maps keeping axis {AXIS_NAMES[normal]}",
        "random_axis": "every lab signed axis permutation",
        "random_direction": "every lab rotation and reflection (O(d))",
    }[schedule]
    return {
        "dim": dim,
        "schedule": schedule,
        "pointwise": group.summary(),
        "law_equivariance": equiv,
        "trivial_comparisons": [
            {k: v for k, v in e.items()
             if k not in ("matrix", "perturbation_map", "perturbation_labels")}
            for e in trivial_comparisons(dim, schedule, normal)],
    }


__all__ = [
    "SCHEDULES",
    "SymmetryGroup",
    "composite",
    "describe_signed_permutation",
    "gauge_lemma_holds",
    "in_symmetry_algebra",
    "jump_basis",
    "lab_mandel_map",
    "lab_signed_permutations",
    "landmarks",
    "normal_vector",
    "perturbation_map",
    "chart_directions",
    "rotation_algebra",
    "schedule_normals",
    "schedule_symmetries",
    "signed_permutation",
    "structural_gauge",
    "symmetries",
    "symmetry_algebra",
    "trivial_comparisons",
    "verify_directly",
]
