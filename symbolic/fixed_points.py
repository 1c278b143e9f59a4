"""Fixed points and invariant sets of the derived block map, analytically.

Every statement below is an exact polynomial (or rational) identity that the functions return as
a residual matrix; a zero residual is the proof.  ``F(Q', Q'')`` is the composite of
:func:`symbolic.block_map` (symmetric division-free gauge), ``T = Q_tt`` the Mandel tangential
block, ``det_i = det T_i``.

Results
-------
* Constant fixed points: ``F(Q, Q) = 2 det(T) adj(T) Q``, a gauge transform of ``Q`` (gauge
  determinant ``2^c det(T)^(c+1)``), so every constant constraint with ``det T != 0`` is fixed.
* Admissible-stress family (contains FPA): ``F u = det'' adj(T') (Q' u) + det' adj(T'') (Q'' u)``
  for every symmetric ``u``; a stress admissible in both blocks is admissible in the composite.
  ``u = I`` gives FPA (every row traceless).
* Implied-constraint family (contains pressureless): if ``v = y' Q' = y'' Q''`` lies in both
  row spaces then ``v_tt^T F = 2 det' det'' v``; ``v = I`` gives pressureless.
* Chart structure: the tangential block of ``F`` is ``2 det' det'' I`` and in the chart
  ``X = T^{-1} Q_n`` (``Q_n`` = coefficients on the normal components) the join is exactly the
  arithmetic mean ``X = (X' + X'')/2``.  Invariant sets of a single-normal step are the
  midpoint-convex sets of that chart; the only nonlinearity is the change of chart.
* d = 2 only: an invariant algebraic curve of degree <= 2 is a line (quadric search, below);
  the elliptic cone ``det q > 0`` is invariant while the hyperbolic set is not; periodic
  patterns collapse to constants; the angular-central-Gaussian laws of ``q`` (``q_M`` a centred
  Gaussian vector, any covariance) are fixed-point *distributions* of the ensemble map
  (Cauchy in every chart, and the mean of two iid Cauchy vectors is the same Cauchy vector).
"""

from __future__ import annotations

from functools import cache

import sympy as sp

from symbolic.conventions import (
    isotropic_mandel,
    n_components,
    n_constraints,
    normal_indices,
    tangential_indices,
)
from symbolic.derivation import (
    block_map,
    block_symbols,
    division_free_form,
    tangential_block,
)


def _expand(m: sp.Matrix) -> sp.Matrix:
    return m.applyfunc(sp.expand)


# ------------------------------------------------------------------------------ constant
def constant_fixed_point_residual(dim: int, normal: int) -> sp.Matrix:
    """``F(Q, Q) - 2 det(T) adj(T) Q`` for general symbolic ``Q`` (zero matrix).

    Together with ``det(2 det(T) adj(T)) = 2^c det(T)^(2c-1) != 0`` this shows that a block
    joined to an identical block returns the same constraint.
    """
    q = block_symbols(dim, 1)
    t = tangential_block(q, dim, normal)
    return _expand(division_free_form(q, q, dim, normal) - 2 * t.det() * t.adjugate() * q)


def constant_gauge_inverse_residual(dim: int, normal: int) -> sp.Matrix:
    """``G T - 2 det(T)^2 I`` with ``G = 2 det(T) adj(T)`` (zero).

    So ``G`` has the inverse ``T / (2 det(T)^2)`` whenever ``det T != 0``: ``F(Q, Q) = G Q`` is
    the same constraint as ``Q`` (a gauge transform with ``det G = 2^c det(T)^(2c-1)``).
    """
    q = block_symbols(dim, 1)
    t = tangential_block(q, dim, normal)
    c = n_constraints(dim)
    gauge = 2 * t.det() * t.adjugate()
    return _expand(gauge * t - 2 * t.det() ** 2 * sp.eye(c))


# ------------------------------------------------------------------ admissible stress (FPA)
def admissible_stress_residual(dim: int, normal: int) -> sp.Matrix:
    """``F u - [det'' adj(T') Q' u + det' adj(T'') Q'' u]`` with symbolic ``u`` (zero).

    Hence ``Q' u = Q'' u = 0`` implies ``F u = 0``: the set of constraints admitting a fixed
    stress ``u`` is invariant, for every ``u``.
    """
    bm = block_map(dim, normal)
    u = sp.Matrix([sp.Symbol(f"u_{k}", real=True) for k in range(n_components(dim))])
    t1 = tangential_block(bm.rows1, dim, normal)
    t2 = tangential_block(bm.rows2, dim, normal)
    rhs = t2.det() * t1.adjugate() * (bm.rows1 * u) + t1.det() * t2.adjugate() * (bm.rows2 * u)
    return _expand(bm.composite * u - rhs)


def traceless_rows(dim: int, block: int) -> sp.Matrix:
    """Block symbols restricted to FPA: the ``xx`` coefficient is minus the other diagonals."""
    q = block_symbols(dim, block)
    out = q.copy()
    for r in range(q.rows):
        out[r, 0] = -sum(q[r, k] for k in range(1, dim))
    return out


def fpa_invariance_residual(dim: int, normal: int) -> sp.Matrix:
    """``F(Q', Q'') I`` on general traceless blocks (zero: the composite is traceless)."""
    q1, q2 = traceless_rows(dim, 1), traceless_rows(dim, 2)
    return _expand(division_free_form(q1, q2, dim, normal) * isotropic_mandel(dim).T)


# ------------------------------------------------------------ implied constraint (pressureless)
def rows_containing(v: sp.Matrix, dim: int, block: int) -> sp.Matrix:
    """Rows ``[v; A]`` with ``A`` the block's symbols (generic point whose row space holds v)."""
    q = block_symbols(dim, block)
    return v.col_join(q[1:, :]) if q.rows > 1 else v


def implied_constraint_residual(dim: int, normal: int, v: sp.Matrix | None = None) -> sp.Matrix:
    """``v_tt^T F - 2 det' det'' v`` for blocks ``[v; A']`` and ``[v; A'']`` (zero).

    Parameters
    ----------
    dim, normal : int
        Dimension and axis index of the normal.
    v : sympy.Matrix, optional
        ``1 x m`` row; symbolic by default.  ``v = I`` proves pressureless invariance.
    """
    m = n_components(dim)
    if v is None:
        v = sp.Matrix([[sp.Symbol(f"v_{k}", real=True) for k in range(m)]])
    q1, q2 = rows_containing(v, dim, 1), rows_containing(v, dim, 2)
    f = division_free_form(q1, q2, dim, normal)
    t1 = tangential_block(q1, dim, normal)
    t2 = tangential_block(q2, dim, normal)
    v_tt = v.extract([0], list(tangential_indices(dim, normal)))
    return _expand(v_tt * f - 2 * t1.det() * t2.det() * v)


def pressureless_invariance_residual(dim: int, normal: int) -> sp.Matrix:
    """:func:`implied_constraint_residual` with ``v = I`` (the pressureless set)."""
    return implied_constraint_residual(dim, normal, isotropic_mandel(dim))


# ------------------------------------------------------------------------------- charts
def chart(rows: sp.Matrix, dim: int, normal: int) -> sp.Matrix:
    """Chart coordinates ``X = Q_tt^{-1} Q_n`` (gauge invariant; needs ``det Q_tt != 0``)."""
    t = tangential_block(rows, dim, normal)
    qn = rows.extract(list(range(rows.rows)), list(normal_indices(dim, normal)))
    return t.inv(method="ADJ") * qn


def tangential_block_residual(dim: int, normal: int) -> sp.Matrix:
    """``F_tt - 2 det' det'' I`` (zero): the composite is already in the chart gauge."""
    bm = block_map(dim, normal)
    t1 = tangential_block(bm.rows1, dim, normal)
    t2 = tangential_block(bm.rows2, dim, normal)
    c = n_constraints(dim)
    return _expand(tangential_block(bm.composite, dim, normal) - 2 * t1.det() * t2.det()
                   * sp.eye(c))


def chart_mean_residual(dim: int, normal: int) -> sp.Matrix:
    """``2 det' det'' [X(F) - (X(Q') + X(Q''))/2]`` in the chart of ``normal`` (zero).

    Uses ``F_tt = 2 det' det'' I`` (:func:`tangential_block_residual`), so that
    ``X(F) = F_n / (2 det' det'')`` and ``X(Q) = adj(T) Q_n / det T``; the bracket times the
    common denominator is a polynomial matrix.
    """
    bm = block_map(dim, normal)
    t1 = tangential_block(bm.rows1, dim, normal)
    t2 = tangential_block(bm.rows2, dim, normal)
    cols = list(normal_indices(dim, normal))
    rows = list(range(n_constraints(dim)))
    fn = bm.composite.extract(rows, cols)
    x1_num = t1.adjugate() * bm.rows1.extract(rows, cols)  # det' X(Q')
    x2_num = t2.adjugate() * bm.rows2.extract(rows, cols)  # det'' X(Q'')
    return _expand(fn - t2.det() * x1_num - t1.det() * x2_num)


# ------------------------------------------------------------------------- d = 2 searches
def quadric_midpoint_identity() -> sp.Expr:
    """``f((p+r)/2) - (f(p)+f(r))/2 + (p-r)^T A (p-r)/4`` for a general quadric (zero).

    ``f(X) = X^T A X + b.X + c`` in the two chart coordinates.  If ``f(p) = f(r) = 0`` the
    midpoint lies on ``f = 0`` iff ``(p-r)^T A (p-r) = 0``.  A curve of degree 2 (``A != 0``)
    that is not a double line has chords in an open set of directions, which would force
    ``A = 0``; so the only invariant curves of degree <= 2 under the (midpoint) join are lines.
    """
    a11, a12, a22, b1, b2, c0 = sp.symbols("a11 a12 a22 b1 b2 c0", real=True)
    p = sp.Matrix(sp.symbols("p1 p2", real=True))
    r = sp.Matrix(sp.symbols("r1 r2", real=True))
    a = sp.Matrix([[a11, a12], [a12, a22]])
    b = sp.Matrix([b1, b2])

    def f(x: sp.Matrix) -> sp.Expr:
        return (x.T * a * x)[0, 0] + (b.T * x)[0, 0] + c0

    d = p - r
    return sp.expand(f((p + r) / 2) - (f(p) + f(r)) / 2 + (d.T * a * d)[0, 0] / 4)


def line_pair_counterexample() -> dict[str, object]:
    """A degenerate conic (two lines) that is not invariant: the chord midpoint leaves it."""
    x, y = sp.symbols("x y", real=True)
    f = x * y  # the two coordinate lines of the chart
    p, r = (sp.Integer(1), sp.Integer(0)), (sp.Integer(0), sp.Integer(1))
    mid = ((p[0] + r[0]) / 2, (p[1] + r[1]) / 2)
    return {"curve": f, "p": p, "r": r, "f_at_midpoint": f.subs({x: mid[0], y: mid[1]})}


def elliptic_cone_residual(normal: int) -> sp.Expr:
    """d = 2: ``F - (q''_tt q' + q'_tt q'')`` with ``q', q''`` positive definite (zero).

    For positive-definite ``q'``, ``q''`` (gauge fixed) the weights ``q_tt`` are positive, so
    ``F`` is a positive combination of positive-definite tensors: the elliptic cone
    ``det q > 0`` is invariant.  Returned: the residual of the weight identity (zero).
    """
    bm = block_map(2, normal)
    t = tangential_indices(2, normal)[0]
    return sp.expand(
        (bm.composite - bm.rows2[0, t] * bm.rows1 - bm.rows1[0, t] * bm.rows2).norm() ** 2)


def hyperbolic_counterexample(normal: int = 0) -> dict[str, object]:
    """Two hyperbolic (``det q < 0``) blocks whose composite is elliptic (``det q > 0``).

    Mandel rows ``(xx, yy, sqrt2 xy)``: ``q' = (1/4, 1, 1)`` and ``q'' = (1/4, 1, -1)``, both
    with ``det q = 1/4 - 1/2 = -1/4``; the composite has ``xy = 0`` and is definite.
    """
    bm = block_map(2, normal)
    q1 = sp.Matrix([[sp.Rational(1, 4), 1, 1]])
    q2 = sp.Matrix([[sp.Rational(1, 4), 1, -1]])
    comp = bm.evaluate(q1, q2)

    def det2(q: sp.Matrix) -> sp.Expr:
        return q[0, 0] * q[0, 1] - q[0, 2] ** 2 / 2

    return {"q1": q1, "q2": q2, "composite": comp, "det_q1": det2(q1), "det_q2": det2(q2),
            "det_composite": det2(comp)}


def sign_gauge_residual(dim: int, normal: int) -> sp.Matrix:
    """``F(Q, -Q) - 2 (-1)^c det(T) adj(T) Q`` (zero): opposite signs are the same constraint.

    The 'even/odd grain' sign ambiguity of the paper is pure gauge for the block map.
    """
    q = block_symbols(dim, 1)
    t = tangential_block(q, dim, normal)
    sign = (-1) ** n_constraints(dim)
    return _expand(division_free_form(q, -q, dim, normal) - sign * 2 * t.det() * t.adjugate() * q)


def exchange_symmetry_residual(dim: int, normal: int) -> sp.Matrix:
    """``F(Q', Q'') - F(Q'', Q')`` (zero).

    With the constant fixed point this settles period-2 patterns: a checkerboard ``A B / B A``
    becomes the constant ``F_x(A, B)`` after one step, and stripes ``A / B`` stay stripes under
    ``x`` (``F_x(A, A) ~ A``) and become the constant ``F_y(A, B)`` under ``y``.
    """
    bm = block_map(dim, normal)
    swapped = division_free_form(bm.rows2, bm.rows1, dim, normal)
    return _expand(bm.composite - swapped)


@cache
def invariance_table() -> dict[str, dict[str, bool]]:
    """All invariance identities, for every dimension and normal (True = residual is zero)."""
    table: dict[str, dict[str, bool]] = {}
    for dim in (2, 3):
        for normal in range(dim):
            key = f"d{dim}_n{'xyz'[normal]}"
            table[key] = {
                "constant": constant_fixed_point_residual(dim, normal).is_zero_matrix,
                "fpa": fpa_invariance_residual(dim, normal).is_zero_matrix,
                "admissible_stress_family": admissible_stress_residual(dim, normal)
                .is_zero_matrix,
                "pressureless": pressureless_invariance_residual(dim, normal).is_zero_matrix,
                "implied_constraint_family": implied_constraint_residual(dim, normal)
                .is_zero_matrix,
                "exchange_symmetry": exchange_symmetry_residual(dim, normal).is_zero_matrix,
                "sign_gauge": sign_gauge_residual(dim, normal).is_zero_matrix,
                "chart_mean": tangential_block_residual(dim, normal).is_zero_matrix
                and chart_mean_residual(dim, normal).is_zero_matrix,
            }
    return table


FINDINGS: dict[str, str] = {
    "constant": "Every constant constraint with det Q_tt != 0 is fixed: "
    "F(Q,Q) = 2 det(T) adj(T) Q.",
    "pressureless": "Invariant (d=2: the single point q ~ I; d=3: codim-3 set). Special case v=I "
    "of the implied-constraint family.",
    "fpa": "Invariant (every row traceless). Special case u=I of the admissible-stress family.",
    "admissible_stress_family": "NEW: for every symmetric u, {Q : Q u = 0} is invariant "
    "(d=2: every projective line of RP^2; FPA is the line tr q = 0).",
    "implied_constraint_family": "NEW: for every symmetric v, {Q : v in rowspace Q} is invariant "
    "(d=2: single points, i.e. constant fixed points; d=3: codim-3 sets, pressureless is v=I).",
    "chart_structure": "In the chart X = Q_tt^{-1} Q_n of the joining normal the join is exactly "
    "the arithmetic mean; invariant sets of one step = midpoint-convex sets of that chart.",
    "d2_quadric_search": "Method: quadric midpoint identity in a chart. Result: no invariant "
    "algebraic curve of degree <= 2 other than lines (none found beyond the two families).",
    "d2_elliptic_cone": "NEW: the elliptic cone det q > 0 is invariant (positive weights q_tt); "
    "the hyperbolic set det q < 0 is NOT invariant (explicit counterexample).",
    "periodic_patterns": "Method: deterministic joins of period-2 stripes/checkerboards. Result: "
    "they become constant after at most two steps; no non-constant periodic fixed point.",
    "sign_gauge": "F(Q,-Q) is a gauge transform of Q: the paper's even/odd sign ambiguity is "
    "invisible to the block map.",
    "d2_cauchy_fixed_laws": "NEW (ensemble): every angular central Gaussian law on RP^2 (q_M a "
    "centred Gaussian vector, any covariance) is a fixed-point distribution of both steps: it is "
    "multivariate Cauchy in every chart and Cauchy laws are stable under the mean of two iid "
    "copies. Fluctuations with Cauchy tails therefore do not contract (checked by Monte Carlo).",
    "open": "d=3: classification of invariant algebraic subvarieties beyond the two linear "
    "families, an analogue of the elliptic cone, and fixed-point laws on Gr(3,6) were not found "
    "(not searched exhaustively).",
}
