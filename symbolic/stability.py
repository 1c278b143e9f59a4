"""Second-order stability of a disordered ensemble of blocks near each fixed-point class.

Setting
-------
Blocks are independent, identically distributed perturbations of a base constraint ``Q*``.  We
describe a block by gauge-invariant coordinates of the chart *centred at* ``Q*``::

    Q(xi) = Q* + xi N,        xi(Q) = (Q Q*^+)^{-1} (Q N^+),

with ``N`` a basis of the orthogonal complement of the row space of ``Q*`` (``X^+`` is the right
pseudo-inverse).  ``xi`` is a ``c x (m - c)`` matrix, flattened row-major.  The columns of ``N``
are labelled (``iso``, ``dev``, ...) so that perturbation types are coordinate subsets.

Expansion
---------
For a join with normal ``a`` let ``Phi_a(xi', xi'')`` be the composite's coordinates.  The
derivation expands ``Phi_a(eps delta, 0)`` to second order in ``eps`` and finds (exactly)
``Phi_a = eps delta / 2 + eps^2 delta^T H_a delta / 2 + O(eps^3)``; exchange symmetry gives the
same Hessian in ``xi''`` and the constant fixed point kills ``H11 + 2 H12 + H22``.  For iid
perturbations with mean ``mu`` and covariance ``C`` this gives the one-step recursion::

    mean:        m' = m + K_a : C,     (K_a : C)_k = sum_ij (H_a)_k,ij C_ij
    covariance:  C' = C / 2            (linear order; spread contracts by 1/sqrt 2)

Cross-check (independent route): the join is the arithmetic mean in the chart
``X_a = Q_tt^{-1} Q_n`` of the normal; with ``X_a = h_a(xi)``, ``J = h_a'``,
``K_a : C = J^{-1} h_a'' : C / 4`` (:func:`drift_tensor_from_chart`).

Composition: a cycle of normals ``a_0, a_1, ...`` with ``C_n = C_0 / 2^n`` gives
``m_n = m_0 + sum_k K_{a_k} : C_0 / 2^k``; the two-step (d = 2: x, y) and three-step
(d = 3: x, y, z) cycles contract ``C`` by 1/4 and 1/8, and the accumulated drift over infinitely
many steps is ``(2^p / (2^p - 1)) sum_{k<p} K_{a_k} : C_0 / 2^k`` for a cycle of length ``p``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import sympy as sp

from symbolic.conventions import (
    check_dim,
    isotropic_mandel,
    mandel_to_tensor,
    normal_indices,
    tangential_indices,
    tensor_to_mandel,
)
from symbolic.derivation import division_free_form

EPS = sp.Symbol("epsilon")


@dataclass(frozen=True)
class CentredChart:
    """Chart of constraint space centred at a base constraint ``Q*``.

    Attributes
    ----------
    dim : int
        Spatial dimension.
    base : sympy.Matrix
        ``c x m`` Mandel rows of ``Q*``.
    complement : sympy.Matrix
        ``(m - c) x m`` rows spanning the orthogonal complement of the row space of ``Q*``.
    labels : tuple of str
        One label per complement row (``"iso"``, ``"dev"``, ``"rot"``, ...).
    name : str
        Name of the class (``"pressureless"``, ``"fpa"``).
    transverse : tuple of int
        Flat coordinate indices that vanish exactly on the invariant set of this class.
    """

    dim: int
    base: sp.Matrix
    complement: sp.Matrix
    labels: tuple[str, ...]
    name: str
    transverse: tuple[int, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "base", sp.ImmutableMatrix(self.base))
        object.__setattr__(self, "complement", sp.ImmutableMatrix(self.complement))

    @property
    def n_coords(self) -> int:
        """Number ``c (m - c)`` of chart coordinates."""
        return self.base.rows * self.complement.rows

    def coordinate_names(self) -> tuple[str, ...]:
        """Names ``"r{row}:{label}"`` of the flat coordinates."""
        return tuple(f"r{r}:{lab}" for r in range(self.base.rows) for lab in self.labels)

    def rows(self, xi: Sequence[sp.Expr] | sp.Matrix) -> sp.Matrix:
        """Constraint rows ``Q* + xi N`` of flat coordinates ``xi``."""
        x = sp.Matrix(list(xi)).reshape(self.base.rows, self.complement.rows)
        return self.base + x * self.complement

    def coords(self, rows: sp.Matrix) -> sp.Matrix:
        """Flat coordinates (column) of a constraint given by Mandel rows (gauge invariant)."""
        qp = self.base.T * (self.base * self.base.T).inv()
        npl = self.complement.T * (self.complement * self.complement.T).inv()
        x = (rows * qp).inv() * (rows * npl)
        return x.reshape(self.n_coords, 1)

    def indices(self, label: str) -> tuple[int, ...]:
        """Flat coordinates whose complement label starts with ``label``."""
        n = self.complement.rows
        return tuple(r * n + j for r in range(self.base.rows) for j in range(n)
                     if self.labels[j].startswith(label))


# ----------------------------------------------------------------------------- base points
def _complement_rows(rows: sp.Matrix, first: Sequence[sp.Matrix] = ()) -> sp.Matrix:
    """Rational basis of the orthogonal complement of ``rows``, starting with ``first``."""
    out = list(first)
    ext = rows
    for v in out:
        ext = ext.col_join(v)
    for v in ext.nullspace():
        out.append(v.T)
        ext = ext.col_join(v.T)
    return sp.Matrix.vstack(*out)


def fpa_chart_d2(a: sp.Expr | None = None, b: sp.Expr | None = None) -> CentredChart:
    """d = 2 FPA point ``q* = (a, -a, b)`` (Mandel), symbolic by default.

    Complement: ``iso = (1, 1, 0)`` (isotropic part, transverse to FPA) and the principal-axis
    rotation ``rot = (-b, b, 2a)`` (``[W, q*]`` for the rotation generator ``W``), along FPA.
    """
    a = sp.Symbol("a", real=True) if a is None else sp.sympify(a)
    b = sp.Symbol("b", real=True) if b is None else sp.sympify(b)
    base = sp.Matrix([[a, -a, b]])
    comp = sp.Matrix([[1, 1, 0], [-b, b, 2 * a]])
    return CentredChart(2, base, comp, ("iso", "rot"), "fpa", (0,))


def pressureless_chart_d2() -> CentredChart:
    """d = 2 pressureless point ``q* = I``; both coordinates are deviatoric and transverse.

    ``dev_n = (1, -1, 0)`` (normal-stress difference) and ``dev_s = (0, 0, 1)`` (shear).  An
    isotropic perturbation of ``I`` is pure gauge; a rotation leaves ``I`` unchanged.
    """
    base = isotropic_mandel(2)
    comp = sp.Matrix([[1, -1, 0], [0, 0, 1]])
    return CentredChart(2, base, comp, ("dev_n", "dev_s"), "pressureless", (0, 1))


#: Representative rational points in d = 3 (generic: no symmetry, all Q_tt invertible).
FPA_POINT_D3 = sp.Matrix([
    [1, -1, 0, 1, 0, 0],
    [0, 2, -2, 0, 1, 1],
    [-1, 0, 1, 1, 1, 0],
])
PRESSURELESS_POINT_D3 = sp.Matrix([
    [1, 1, 1, 0, 0, 0],
    [1, -1, 0, 1, 0, 1],
    [0, 1, -1, 0, 1, 1],
])


def fpa_chart_d3(base: sp.Matrix = FPA_POINT_D3) -> CentredChart:
    """d = 3 FPA chart at traceless rational rows; complement ``iso`` then two ``dev``."""
    if not (base * isotropic_mandel(3).T).is_zero_matrix:
        raise ValueError("FPA base rows must be traceless")
    comp = _complement_rows(base, [isotropic_mandel(3)])
    chart_ = CentredChart(3, base, comp, ("iso", "dev_a", "dev_b"), "fpa", ())
    return CentredChart(3, base, comp, chart_.labels, "fpa", chart_.indices("iso"))


def pressureless_chart_d3(base: sp.Matrix = PRESSURELESS_POINT_D3) -> CentredChart:
    """d = 3 pressureless chart: row 0 is ``I``; complement of traceless ``dev`` directions.

    The set is ``xi[0, :] = 0`` exactly (the isotropic row stays in the row space).
    """
    if base.row(0) != isotropic_mandel(3):
        raise ValueError("pressureless base must have the identity as its first row")
    comp = _complement_rows(base)
    return CentredChart(3, base, comp, ("dev_a", "dev_b", "dev_c"), "pressureless", (0, 1, 2))


@cache
def standard_charts() -> dict[str, CentredChart]:
    """The charts analysed by default: d2 FPA (symbolic), d2 pressureless, d3 FPA and d3 P."""
    return {
        "d2_fpa": fpa_chart_d2(),
        "d2_pressureless": pressureless_chart_d2(),
        "d3_fpa": fpa_chart_d3(),
        "d3_pressureless": pressureless_chart_d3(),
    }


# ------------------------------------------------------------------------------ expansion
def _truncate(expr: sp.Expr, order: int = 2) -> list[sp.Expr]:
    poly = sp.Poly(sp.expand(expr), EPS)
    return [sp.expand(poly.coeff_monomial(EPS**k)) for k in range(order + 1)]


def _split(matrix: sp.Matrix, order: int = 2) -> list[sp.Matrix]:
    parts = [sp.zeros(*matrix.shape) for _ in range(order + 1)]
    for i in range(matrix.rows):
        for j in range(matrix.cols):
            for k, v in enumerate(_truncate(matrix[i, j], order)):
                parts[k][i, j] = v
    return parts


@dataclass(frozen=True)
class Expansion:
    """Second-order expansion of one join at a base point.

    Attributes
    ----------
    chart : CentredChart
    normal : int
    delta : tuple of sympy.Symbol
        Perturbation symbols of block 1 (block 2 unperturbed).
    linear : sympy.Matrix
        ``n x n`` Jacobian of ``Phi`` w.r.t. block 1 (expected ``I / 2``).
    hessians : tuple of sympy.Matrix
        ``H_k`` (``n x n``) for every coordinate ``k``.
    """

    chart: CentredChart
    normal: int
    delta: tuple[sp.Symbol, ...]
    linear: sp.Matrix
    hessians: tuple[sp.Matrix, ...]

    def drift(self, cov: sp.Matrix) -> sp.Matrix:
        """``K_a : C`` (column): second-order drift of the mean in one step."""
        return sp.Matrix([
            sp.factor(sp.expand(sum(h[i, j] * cov[i, j] for i in range(h.rows)
                                    for j in range(h.cols))))
            for h in self.hessians])


@cache
def expand_join(chart_: CentredChart, normal: int) -> Expansion:
    """Expand ``Phi_normal(eps delta, 0)`` to second order (exact, symbolic ``delta``)."""
    n = chart_.n_coords
    delta = tuple(sp.Symbol(f"delta_{k}", real=True) for k in range(n))
    q1 = chart_.rows([EPS * d for d in delta])
    f = division_free_form(q1, chart_.base, chart_.dim, normal)
    f0, f1, f2 = _split(f)
    qp = chart_.base.T * (chart_.base * chart_.base.T).inv()
    npl = chart_.complement.T * (chart_.complement * chart_.complement.T).inv()
    m0, m1 = f0 * qp, f1 * qp
    y0, y1, y2 = f0 * npl, f1 * npl, f2 * npl
    if not y0.applyfunc(sp.simplify).is_zero_matrix:
        raise RuntimeError("base point is not a fixed point of the join")
    m0inv = m0.inv()
    x1 = (m0inv * y1).applyfunc(sp.simplify)
    x2 = (m0inv * (y2 - m1 * x1)).applyfunc(lambda e: sp.expand(sp.simplify(e)))
    x1f = x1.reshape(n, 1)
    x2f = x2.reshape(n, 1)
    linear = x1f.jacobian(delta).applyfunc(sp.simplify)
    hessians = tuple(sp.hessian(x2f[k], delta).applyfunc(sp.simplify) for k in range(n))
    return Expansion(chart_, normal, delta, linear, hessians)


def drift_tensor_from_chart(chart_: CentredChart, normal: int, cov: sp.Matrix) -> sp.Matrix:
    """Independent route: ``J^{-1} h'' : C / 4`` with ``h`` = centred -> normal-chart map.

    ``h(xi) = T(xi)^{-1} Q_n(xi)`` is expanded along ``xi = eps delta`` with the Neumann series
    of ``T^{-1}``: ``X1 = T0^{-1} (Qn1 - T1 X0)``, ``X2 = -T0^{-1} T1 X1``, so that
    ``J delta = X1`` and ``h''[delta, delta] = 2 X2`` (so ``h''`` is the Hessian of ``X2``).
    """
    n = chart_.n_coords
    delta = sp.symbols(f"delta_0:{n}", real=True)
    dim = chart_.dim
    cols_t = list(tangential_indices(dim, normal))
    cols_n = list(normal_indices(dim, normal))
    rows = list(range(chart_.base.rows))
    step = sp.Matrix(delta).reshape(chart_.base.rows, chart_.complement.rows) * chart_.complement
    t0, t1 = chart_.base.extract(rows, cols_t), step.extract(rows, cols_t)
    n0, n1 = chart_.base.extract(rows, cols_n), step.extract(rows, cols_n)
    t0inv = t0.inv()
    x0 = t0inv * n0
    x1 = (t0inv * (n1 - t1 * x0)).applyfunc(sp.expand)
    x2 = (-t0inv * t1 * x1).applyfunc(sp.expand)
    x1f, x2f = x1.reshape(n, 1), x2.reshape(n, 1)
    j0 = x1f.jacobian(delta)
    curv = sp.Matrix([
        sum(sp.diff(x2f[k], delta[i], delta[j]) * cov[i, j] for i in range(n)
            for j in range(n))
        for k in range(n)])
    return (j0.inv() * curv / 4).applyfunc(sp.factor)


def symbolic_covariance(n: int, prefix: str = "C") -> sp.Matrix:
    """Symmetric ``n x n`` matrix of covariance symbols ``C_ij`` (``i <= j``)."""
    return sp.Matrix(n, n, lambda i, j: sp.Symbol(f"{prefix}_{min(i, j)}{max(i, j)}", real=True))


def cycle_for(dim: int) -> tuple[int, ...]:
    """The alternating cycle of normals: (x, y) in d = 2, (x, y, z) in d = 3."""
    return tuple(range(check_dim(dim)))


def cycle_drift(chart_: CentredChart, cov: sp.Matrix, cycle: Sequence[int] | None = None
                ) -> sp.Matrix:
    """Mean change over one cycle started with covariance ``cov``: ``sum_k K_k : C / 2^k``."""
    cycle = cycle_for(chart_.dim) if cycle is None else tuple(cycle)
    total = sp.zeros(chart_.n_coords, 1)
    for k, normal in enumerate(cycle):
        total += expand_join(chart_, normal).drift(cov) / 2**k
    return total.applyfunc(sp.factor)


def accumulated_drift(chart_: CentredChart, cov: sp.Matrix, cycle: Sequence[int] | None = None
                      ) -> sp.Matrix:
    """Total mean displacement over infinitely many steps of the repeated cycle.

    ``m_inf - m_0 = 2^p / (2^p - 1) * cycle_drift`` (second order in the initial spread).
    """
    cycle = cycle_for(chart_.dim) if cycle is None else tuple(cycle)
    p = len(cycle)
    return (sp.Rational(2**p, 2**p - 1) * cycle_drift(chart_, cov, cycle)).applyfunc(sp.factor)


# --------------------------------------------------------------------------- perturbations
def rotation_directions(chart_: CentredChart) -> list[sp.Matrix]:
    """Chart tangent vectors (columns) of infinitesimal rotations of every constraint row.

    ``delta q_a = W q_a - q_a W`` for each antisymmetric generator ``W``; the component inside
    the row space of ``Q*`` is gauge and drops out of ``delta xi = delta Q N^+``.
    """
    dim = chart_.dim
    gens = []
    for i, j in ((0, 1),) if dim == 2 else ((1, 2), (0, 2), (0, 1)):
        w = sp.zeros(dim, dim)
        w[i, j], w[j, i] = -1, 1
        gens.append(w)
    npl = chart_.complement.T * (chart_.complement * chart_.complement.T).inv()
    out = []
    for w in gens:
        rows = [tensor_to_mandel(w * mandel_to_tensor(chart_.base.row(r), dim)
                                 - mandel_to_tensor(chart_.base.row(r), dim) * w, dim)
                for r in range(chart_.base.rows)]
        dq = sp.Matrix.vstack(*rows)
        out.append((dq * npl).reshape(chart_.n_coords, 1).applyfunc(sp.simplify))
    return [v for v in out if not v.is_zero_matrix]


def type_covariance(chart_: CentredChart, kind: str) -> sp.Matrix | None:
    """Unit-variance covariance of one perturbation type, or ``None`` if it is pure gauge.

    ``kind``: ``"isotropic"`` (coordinates on ``I``), ``"deviatoric"`` (all other
    coordinates), ``"rotation"`` (sum of ``v v^T`` over rotation tangent vectors),
    ``"transverse"`` / ``"along_set"`` (coordinates that leave / keep the invariant set),
    ``"all"`` (identity).
    """
    n = chart_.n_coords
    if kind == "all":
        return sp.eye(n)
    if kind in ("transverse", "along_set"):
        idx = chart_.transverse if kind == "transverse" else tuple(
            k for k in range(n) if k not in chart_.transverse)
        return sp.diag(*[1 if k in idx else 0 for k in range(n)]) if idx else None
    if kind == "rotation":
        vecs = rotation_directions(chart_)
        if not vecs:
            return None
        return sum((v * v.T for v in vecs), sp.zeros(n, n))
    idx = chart_.indices("iso") if kind == "isotropic" else chart_.indices("dev") + (
        chart_.indices("rot"))
    if not idx:
        return None
    return sp.diag(*[1 if k in idx else 0 for k in range(n)])


PERTURBATION_TYPES = ("isotropic", "deviatoric", "rotation", "transverse", "along_set", "all")


def absent_reason(chart_: CentredChart, kind: str) -> str:
    """Why a perturbation type has no coordinates at this base point."""
    if kind == "isotropic":
        return "not applicable: an isotropic part is pure gauge (I is in the row space)"
    if kind == "rotation":
        return "not applicable: rotations leave the base constraint unchanged"
    if kind == "along_set":
        return "not applicable: the invariant set is a single point here"
    return "not applicable: no coordinates of this type"


def verdict(transverse_accumulated: sp.Matrix | None) -> str:
    """Classify from the accumulated transverse drift (linear order is always neutral)."""
    if transverse_accumulated is None:
        return "not applicable"
    if transverse_accumulated.is_zero_matrix:
        return "neutral; fluctuations contract and the ensemble stays on the set to 2nd order"
    return ("neutral; fluctuations contract but the 2nd-order drift leaves the ensemble a finite "
            "O(variance) distance off the set")


def _jsonable(x: sp.Matrix | sp.Expr | None) -> object:
    if x is None:
        return None
    if isinstance(x, sp.MatrixBase):
        return [str(v) for v in x]
    return str(x)


def analyse_chart(chart_: CentredChart) -> dict[str, object]:
    """Per-step, per-cycle and accumulated drifts for general and typed covariances."""
    n = chart_.n_coords
    cov = symbolic_covariance(n)
    cycle = cycle_for(chart_.dim)
    per_step = {}
    for normal in cycle:
        exp = expand_join(chart_, normal)
        per_step["xyz"[normal]] = {
            "linear_is_half_identity": bool((exp.linear - sp.eye(n) / 2).is_zero_matrix),
            "drift_general_covariance": _jsonable(exp.drift(cov)),
        }
    types = {}
    for kind in PERTURBATION_TYPES:
        c = type_covariance(chart_, kind)
        if c is None:
            types[kind] = {"covariance": None, "verdict": absent_reason(chart_, kind)}
            continue
        acc = accumulated_drift(chart_, c)
        trans = sp.Matrix([acc[k] for k in chart_.transverse]) if chart_.transverse else None
        types[kind] = {
            "covariance": _jsonable(c),
            "per_step_transverse": {
                "xyz"[a]: _jsonable(sp.Matrix([expand_join(chart_, a).drift(c)[k]
                                               for k in chart_.transverse]))
                for a in cycle},
            "cycle_drift": _jsonable(cycle_drift(chart_, c)),
            "accumulated_drift": _jsonable(acc),
            "accumulated_transverse": _jsonable(trans),
            "verdict": verdict(trans),
        }
    return {
        "dim": chart_.dim,
        "class": chart_.name,
        "base_rows": _jsonable(chart_.base),
        "complement_rows": _jsonable(chart_.complement),
        "coordinates": list(chart_.coordinate_names()),
        "transverse_coordinates": [chart_.coordinate_names()[k] for k in chart_.transverse],
        "variance_factor_per_step": "1/2",
        "spread_factor_per_step": "1/sqrt(2)",
        "cycle": ["xyz"[a] for a in cycle],
        "variance_factor_per_cycle": f"1/{2 ** len(cycle)}",
        "accumulation_factor": f"{2 ** len(cycle)}/{2 ** len(cycle) - 1}",
        "per_step": per_step,
        "types": types,
    }


def stability_summary(charts: Sequence[str] | None = None) -> dict[str, object]:
    """JSON-serialisable summary of the stability analysis for the standard charts."""
    all_charts = standard_charts()
    names = list(all_charts) if charts is None else list(charts)
    out: dict[str, object] = {name: analyse_chart(all_charts[name]) for name in names}
    return out


