"""Moment flow of ensembles near the invariant sets: centred charts, robust moments, the
second-order recursion, and the population histories they are computed from (pure numerics).

Variables: every member ``Q`` gets the gauge-invariant coordinates of the chart centred at a
base constraint ``Q*`` (exactly those of ``symbolic.stability``)::

    xi(Q) = (Q Q*^+)^{-1} (Q N^+),    N = complement rows of the chart

d = 2 (``xi`` has 2 coordinates):

* FPA class: ``Q* = (a, -a, b)`` (unit Mandel norm), the deviatoric part of the generation-0
  median constraint; ``xi = (xi_iso, xi_rot)`` with complement ``iso = (1, 1, 0)`` (transverse:
  off FPA) and ``rot = (-b, b, 2a)`` (along FPA).
* pressureless class: ``Q* = I`` (Mandel ``(1, 1, 0)``), ``xi = (xi_n, xi_s)`` with complement
  ``(1, -1, 0)``, ``(0, 0, 1)``; both transverse.

d = 3 (``xi`` is 3 x 3, flattened row-major to 9 coordinates ``xi[a, j]``: constraint row ``a``
of ``Q*``, complement direction ``j``), in an orthonormal frame (:class:`ChartD3`):

* FPA class: ``Q*`` = the canonical rows of ``rgflow.ensembles.fpa_base(3)`` (the near_fpa
  base; another base, e.g. a rotated one, can be passed); complement ``I / sqrt 3`` (``iso``),
  then two traceless directions (``dev``) orthonormal to ``Q*``.  Transverse: ``xi[a, iso]``,
  the isotropic part of each row (``chi = |xi[:, iso]|^2 + O(xi^3)``).
* pressureless class: ``Q*`` = ``rgflow.ensembles.pressureless_base(3)`` (row 0 = ``I /
  sqrt 3``); complement the near_pressureless offset direction ``D`` first, then two more
  orthonormal directions.  Transverse: row 0, ``xi[0, :]`` (``1 - chi = |xi[0, :]|^2 +
  O(xi^3)``).

Off-set mean (:meth:`MomentTrajectory.offset_of`).  d = 2: the signed median of the transverse
coordinate ``xi_0`` (``xi_iso`` or ``xi_n``).  d = 3: the set is left along three transverse
coordinates and the second-order drift has comparable components along all three (for the
near_fpa base it is largest on rows 1 and 2, not on row 0 where the ensemble's offset sits), so
no single signed coordinate shows it.  The off-set mean is the gauge-invariant norm ``|m_perp|``
of the vector of transverse medians: ``sqrt(chi)`` (FPA) or ``sqrt(1 - chi)`` (pressureless) of
the constraint at the median coordinates, to leading order -- the distance of the mean off the
set; it equals ``|isotropic|`` (near_fpa) or ``|offset|`` (near_pressureless) for the
noise-free base.  Its drift (:meth:`MomentTrajectory.drift_of`) is ``|m_perp - m_perp(0)|``.

Spread (:attr:`MomentTrajectory.spread`): ``sigma = sqrt(tr C)``, ``C`` the robust covariance of
``xi`` (squared IQR / 1.349 variances, Gnanadesikan-Kettenring covariance); in d = 3 a GOE
perturbation ``eps G`` of the rows gives ``C = eps^2 I_9`` at first order, ``sigma = 3 eps``.

The recursion (:func:`predicted_moments`) iterates, from a trajectory's moments at one
generation (the full mean vector and covariance matrix), ``C' = C / 2`` and ``m' = m + K_a : C``
with the Hessian drift ``K_a`` of ``symbolic.stability`` for the normal ``a`` of each generation
(alternating schedules: x, y in d = 2, x, y, z in d = 3).  d = 2: ``expand_join`` with the base
symbolic in ``(a, b)``.  d = 3: ``symbolic.drift.drift_hessians`` (exact, equal to
``expand_join``) at the exact rational point within rounding of the float base that keeps the
class property exactly (``exact_fpa_base_d3``: traceless rows; ``exact_pressureless_base_d3``:
row 0 = ``I``) -- an exact fixed point, since every constant constraint is one -- carried to the
orthonormal frame by the linear change of chart.  Fixed points: every ensemble with
``sigma = 0`` (the line of constant fixed points); ``m_perp = 0`` is the invariant set
(invariant for fluctuations along it only).

Sampling noise (:meth:`MomentTrajectory.offset_se`): the SE of the medians (``sqrt(pi / 2)
sqrt(C_ii / M)``, ``M`` members), summed in quadrature over the transverse coordinates; a d = 3
norm is biased upwards by noise of about this size.

Population histories (:func:`rgflow.pool.history.population_history`, :func:`as_history`)
map ``generation ->
canonical Mandel rows (N, c, m)``.  Nothing here draws, prints or reads files.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np

from rgflow import ensembles as ens
from rgflow import representation as rep
from rgflow import schedules as sch
from rgflow.errors import InputError
from rgflow.representation import isotropic_fraction_rows
from rgflow.results import point_info, sample_history, trusted_generation

#: Invariant-set classes with a centred chart.
CLASSES = ("fpa", "pressureless")
#: Standard deviation per interquartile range of a Gaussian.
IQR_TO_SIGMA = 1.0 / 1.3489795003921634
#: d = 2 names of the chart coordinates ``xi`` of each class (transverse first).
COORDINATE_NAMES = {"fpa": ("ξ_iso", "ξ_rot"), "pressureless": ("ξ_n", "ξ_s")}
#: d = 3 complement labels (columns of ``xi``) and the transverse flat indices of each class.
LABELS_D3 = {"fpa": ("iso", "dev_a", "dev_b"), "pressureless": ("D", "dev_b", "dev_c")}
TRANSVERSE_D3 = {"fpa": (0, 3, 6), "pressureless": (0, 1, 2)}
#: Largest absolute median of a generation-0 coordinate *along* the set accepted as "near the
#: base".
ALONG_SET_LIMIT = 0.1
_ISO3 = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]) / math.sqrt(3.0)
#: Relative tolerance of a given d = 3 chart base: FPA rows traceless, pressureless row 0 the
#: identity (:func:`chart_d3`).
BASE_TOL = 1e-9
#: A member has no d = 3 chart coordinates where ``|det(Q B^T)| <= SINGULAR_CHART_TOL |Q|^3``.
SINGULAR_CHART_TOL = 1e-12
#: Largest relative difference between the exact (symbolic) chart's subspaces and the numeric
#: chart's before the second-order recursion refuses them.
EXACT_CHART_TOL = 1e-12


def class_of_ensemble(ensemble: str) -> str | None:
    """Invariant-set class of an ensemble that is a small perturbation of one base point
    (:attr:`rgflow.ensembles.Ensemble.near_base_point`; None for other ensembles).

    ``fpa_random_axes`` has Haar-random principal axes (not near one base constraint; O(1)
    Cauchy-like chart spread), so the centred-chart moments and the recursion do not apply.
    """
    record = ens.ENSEMBLE_RECORDS.get(ensemble)
    return record.near_base_point if record is not None else None


def _check_class(cls: str) -> str:
    if cls not in CLASSES:
        raise InputError(f"class: expected 'fpa' or 'pressureless', got {cls!r}")
    return cls


def chart_matrices(cls: str, base: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(Q*, N)``: d = 2 base row (1, 3) and complement rows (2, 3) of the centred chart."""
    if cls == "pressureless":
        return np.array([[1.0, 1.0, 0.0]]), np.array([[1.0, -1.0, 0.0], [0.0, 0.0, 1.0]])
    _check_class(cls)
    a, b = float(base[0]), float(base[1])
    return np.array([[a, -a, b]]), np.array([[1.0, 1.0, 0.0], [-b, b, 2 * a]])


def fpa_base(rows: np.ndarray) -> tuple[float, float]:
    """``(a, b)`` of the unit deviatoric part of the median constraint of d = 2 rows."""
    v = np.asarray(rows, dtype=float).reshape(-1, 3)
    proj = np.einsum("ni,nj->nij", v, v) / np.einsum("ni,ni->n", v, v)[:, None, None]
    _, vecs = np.linalg.eigh(np.median(proj, axis=0))
    top = vecs[:, -1]
    dev = top - (top[0] + top[1]) / 2 * np.array([1.0, 1.0, 0.0])
    dev /= np.linalg.norm(dev)
    a, b = (dev[0] - dev[1]) / 2, dev[2]
    if a < 0 or (a == 0 and b < 0):  # gauge: a >= 0 (same constraint)
        a, b = -a, -b
    return float(a), float(b)


# ---------------------------------------------------------------------------- d = 3 chart
@dataclass(frozen=True, eq=False)
class ChartD3:
    """Numeric d = 3 centred chart in an orthonormal frame (see the module docs).

    Attributes
    ----------
    cls : str
        ``"fpa"`` or ``"pressureless"``.
    base : numpy.ndarray
        ``(3, 6)`` orthonormal Mandel rows of ``Q*``.
    complement : numpy.ndarray
        ``(3, 6)`` orthonormal rows ``N`` spanning the orthogonal complement of ``Q*``; row 0 is
        ``I / sqrt 3`` (FPA) or the near_pressureless offset direction ``D`` (pressureless).
    """

    cls: str
    base: np.ndarray
    complement: np.ndarray

    @property
    def labels(self) -> tuple[str, ...]:
        """Labels of the complement directions (columns of ``xi``)."""
        return LABELS_D3[self.cls]

    @property
    def transverse(self) -> tuple[int, ...]:
        """Flat coordinate indices that vanish on the invariant set."""
        return TRANSVERSE_D3[self.cls]

    @property
    def along(self) -> tuple[int, ...]:
        """Flat coordinate indices along the invariant set."""
        return tuple(k for k in range(9) if k not in self.transverse)

    def coordinate_names(self) -> tuple[str, ...]:
        """Names ``"ξ[row, label]"`` of the 9 flat coordinates."""
        return tuple(f"ξ[{r},{lab}]" for r in range(3) for lab in self.labels)

    def key(self) -> tuple[str, bytes, bytes]:
        """Hashable identity of the chart (class and the exact bytes of its frame)."""
        return (self.cls, self.base.tobytes(), self.complement.tobytes())


def _unit_sign(v: np.ndarray) -> np.ndarray:
    """``v`` with its largest-magnitude component positive (a deterministic sign)."""
    return v if v[np.argmax(np.abs(v))] >= 0 else -v


def chart_d3(cls: str, base: np.ndarray | None = None) -> ChartD3:
    """The d = 3 chart of a class at ``base`` rows (default: the ensemble's base point).

    ``base`` (3 x 6 Mandel rows, any gauge) is brought to orthonormal rows by Gram-Schmidt in
    the given order; FPA rows must be traceless and pressureless row 0 the identity (relative
    tolerance :data:`BASE_TOL`), else ``ValueError`` (one line).
    """
    _check_class(cls)
    if base is None:
        rows = ens.fpa_base(3) if cls == "fpa" else ens.pressureless_base(3)
    else:
        rows = np.asarray(base, dtype=float)
        if rows.shape != (3, 6):
            raise InputError(f"base: expected d = 3 Mandel rows of shape (3, 6), got {rows.shape}")
        rows = rep.canonical_rows(rows, "base")
    if cls == "fpa":
        if np.max(np.abs(rows @ _ISO3)) > BASE_TOL:
            raise InputError("base: an FPA base must have traceless rows")
        first = _ISO3
    else:
        if abs(abs(rows[0] @ _ISO3) - 1.0) > BASE_TOL:
            raise InputError("base: a pressureless base must have the identity as its row 0")
        rows = rows.copy()
        rows[0] = _ISO3
        d = ens.pressureless_offset_direction(3)
        d = d - rows.T @ (rows @ d)
        first = d / np.linalg.norm(d)
    proj = np.eye(6) - rows.T @ rows - np.outer(first, first)
    u, _, _ = np.linalg.svd(proj)
    rest = [_unit_sign(u[:, k]) for k in range(2)]
    comp = np.vstack([first, *rest])
    return ChartD3(cls, np.ascontiguousarray(rows), np.ascontiguousarray(comp))


def coordinates_d3(rows, chart: ChartD3) -> np.ndarray:
    """``xi`` ``(N, 9)`` of d = 3 rows ``(N, 3, 6)`` (any gauge); NaN where ``Q Q*^T`` is
    singular (a member with no chart coordinates)."""
    q = np.asarray(rows, dtype=float).reshape(-1, 3, 6)
    scale = np.linalg.norm(q, axis=(1, 2)) ** 3
    a = q @ chart.base.T
    b = q @ chart.complement.T
    with np.errstate(invalid="ignore"):
        ok = np.abs(np.linalg.det(a)) > SINGULAR_CHART_TOL * scale
    out = np.full((q.shape[0], 9), np.nan)
    if np.any(ok):
        out[ok] = np.linalg.solve(a[ok], b[ok]).reshape(-1, 9)
    return out


def _exact_chart(chart: ChartD3):
    """The symbolic chart at the exact rational point within rounding of ``chart.base``."""
    # sympy is imported on first use only: the charts and moments need no symbolic algebra
    from symbolic import drift as dr
    from symbolic import stability as st

    if chart.cls == "fpa":
        return st.fpa_chart_d3(dr.exact_fpa_base_d3(chart.base.tolist()))
    return st.pressureless_chart_d3(dr.exact_pressureless_base_d3(chart.base.tolist()))


@cache
def _hessians_d3(key: tuple[str, bytes, bytes]) -> np.ndarray:
    from symbolic import drift as dr

    cls, base_bytes, comp_bytes = key
    chart = ChartD3(
        cls,
        np.frombuffer(base_bytes).reshape(3, 6),
        np.frombuffer(comp_bytes).reshape(3, 6),
    )
    exact = _exact_chart(chart)
    b_r = np.array(exact.base.tolist(), dtype=float)
    n_r = np.array(exact.complement.tolist(), dtype=float)
    # same subspaces up to rounding: B_r = G B, N_r = S N, so xi = G^{-1} xi_r S
    g = b_r @ chart.base.T
    s = n_r @ chart.complement.T
    resid = max(
        np.max(np.abs(b_r - g @ chart.base)) / np.max(np.abs(b_r)),
        np.max(np.abs(n_r - s @ chart.complement)) / np.max(np.abs(n_r)),
    )
    if resid > EXACT_CHART_TOL:
        raise RuntimeError(f"moment flow: exact chart differs from the numeric one ({resid:.1e})")
    lin = np.kron(np.linalg.inv(g), s.T)  # row-major vec(G^{-1} X S) = (G^{-1} (x) S^T) vec(X)
    inv = np.linalg.inv(lin)
    out = np.empty((3, 9, 9, 9))
    for normal in range(3):
        exact_h = dr.drift_hessians(exact, normal)
        h_r = np.array([np.array(h.tolist(), dtype=float) for h in exact_h])
        # C_r = L^-1 C L^-T and m = L m_r:  H[k] = sum_l L[k, l] L^-T H_r[l] L^-1
        out[normal] = np.einsum("kl,lij->kij", lin, np.einsum("ai,lab,bj->lij", inv, h_r, inv))
    out = (out + np.swapaxes(out, 2, 3)) / 2
    out.setflags(write=False)
    return out


def drift_hessians_d3(chart: ChartD3) -> np.ndarray:
    """Drift Hessians ``(3 normals, 9, 9, 9)`` in the coordinates of ``chart`` (cached).

    One-step drift of the mean for normal ``a``: ``(K_a : C)_k = sum_ij H[a, k, i, j] C_ij``.
    From :func:`symbolic.drift.drift_hessians` at the exact rational base (well under a
    second per class).
    """
    return _hessians_d3(chart.key())


# ----------------------------------------------------------------------------- moments
def centred_coordinates(rows, cls: str, base=None) -> np.ndarray:
    """Chart coordinates of rows: d = 2 ``(N, 2)``, d = 3 ``(N, 9)`` (module docs).

    ``base``: d = 2 ``(a, b)`` of the FPA base; d = 3 base rows ``(3, 6)`` or a
    :class:`ChartD3` (default: the ensemble's base point).
    """
    arr = np.asarray(rows, dtype=float)
    if arr.shape[-1] == 6:
        chart = base if isinstance(base, ChartD3) else chart_d3(cls, base)
        return coordinates_d3(arr, chart)
    q_star, comp = chart_matrices(cls, base)
    v = arr.reshape(-1, 3)
    qp = q_star.T / float((q_star @ q_star.T)[0, 0])
    npl = comp.T @ np.linalg.inv(comp @ comp.T)
    with np.errstate(divide="ignore", invalid="ignore"):
        return (v @ npl) / (v @ qp)


def robust_moments(xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Median and robust covariance (Gnanadesikan-Kettenring with IQR scales) of ``xi``.

    ``C_ii = (IQR(xi_i) / 1.349)^2`` and ``C_ij = (V(xi_i + xi_j) - V(xi_i - xi_j)) / 4`` with
    the same IQR variance ``V``; members with a non-finite coordinate are left out.
    """
    xi = xi[np.all(np.isfinite(xi), axis=1)]
    k = xi.shape[1]
    ii, jj = np.tril_indices(k, -1)
    columns = [xi, xi[:, ii] + xi[:, jj], xi[:, ii] - xi[:, jj]]
    var = []
    for col in columns:  # by blocks: bounded memory for large populations
        for lo in range(0, col.shape[1], 16):
            q75, q25 = np.quantile(col[:, lo : lo + 16], [0.75, 0.25], axis=0)
            var.append(((q75 - q25) * IQR_TO_SIGMA) ** 2)
    v = np.concatenate(var)
    cov = np.diag(v[:k])
    off = (v[k : k + ii.size] - v[k + ii.size :]) / 4
    cov[ii, jj] = off
    cov[jj, ii] = off
    return np.median(xi, axis=0), cov


def spread_of(cov: np.ndarray) -> np.ndarray:
    """Fluctuation spread ``sigma = sqrt(tr C)`` of covariances ``(..., k, k)``."""
    return np.sqrt(np.trace(np.asarray(cov, dtype=float), axis1=-2, axis2=-1))


@dataclass
class MomentTrajectory:
    """Moments of one ensemble per generation in the centred chart (see the module docs).

    d = 2: ``mean`` ``(G, 2)``, ``cov`` ``(G, 2, 2)``, ``base = (a, b)`` (FPA); d = 3:
    ``mean`` ``(G, 9)``, ``cov`` ``(G, 9, 9)`` and the :class:`ChartD3` in ``chart``.
    """

    label: str
    cls: str
    generations: np.ndarray
    mean: np.ndarray
    cov: np.ndarray
    base: tuple[float, float] | None = None
    normals: list[int] | None = None  # normal of the join that produced each generation >= 1
    extra: dict = field(default_factory=dict)
    chart: ChartD3 | None = None
    counts: np.ndarray | None = None  # members with finite coordinates, per generation

    @property
    def dim(self) -> int:
        """Spatial dimension (3 when the trajectory carries a :class:`ChartD3`)."""
        return 2 if self.chart is None else 3

    @property
    def transverse(self) -> tuple[int, ...]:
        """Flat indices of the coordinates off the invariant set."""
        return (0,) if self.chart is None else self.chart.transverse

    @property
    def spread(self) -> np.ndarray:
        """Fluctuation spread ``sigma = sqrt(tr C)`` per generation."""
        return spread_of(self.cov)

    def offset_of(self, mean: np.ndarray) -> np.ndarray:
        """Off-set mean of mean vectors ``(..., k)``: d = 2 ``m_0``; d = 3 ``|m_perp|``."""
        mean = np.asarray(mean, dtype=float)
        if self.chart is None:
            return mean[..., 0]
        return np.linalg.norm(mean[..., list(self.transverse)], axis=-1)

    def drift_of(self, mean: np.ndarray, start: np.ndarray) -> np.ndarray:
        """Drift of mean vectors from ``start``: d = 2 ``m_0 - start_0``; d = 3 the norm of
        the transverse part of ``mean - start``."""
        diff = np.asarray(mean, dtype=float) - np.asarray(start, dtype=float)
        return self.offset_of(diff)

    @property
    def offset(self) -> np.ndarray:
        """Off-set mean per generation (:meth:`offset_of` of ``mean``)."""
        return self.offset_of(self.mean)

    def median_se(self) -> np.ndarray | None:
        """Sampling standard errors ``(G, k)`` of the median coordinates (Gaussian shape:
        ``sqrt(pi / 2) sqrt(C_ii / M)``, ``M`` members), or ``None`` without counts."""
        if self.counts is None:
            return None
        var = np.diagonal(self.cov, axis1=1, axis2=2)
        return np.sqrt(np.pi / 2 * np.maximum(var, 0.0) / np.asarray(self.counts)[:, None])

    def offset_se(self, relative: bool = False) -> np.ndarray | None:
        """Noise radius of the off-set mean: ``sqrt(sum_perp SE_i^2)`` of the medians (with
        generation 0's added in quadrature for the drift, ``relative=True``).  A norm
        ``|m_perp|`` below about this radius is dominated by sampling noise (biased up)."""
        se = self.median_se()
        if se is None:
            return None
        se2 = se[:, list(self.transverse)] ** 2
        if relative:
            se2 = se2 + se2[:1]
            se2[0] = 0.0
        return np.sqrt(se2.sum(axis=1))


def schedule_normals(schedule: str, dim: int, generations: Sequence[int]) -> list[int] | None:
    """Joining normals of generations ``>= 1`` for deterministic schedules (else ``None``)."""
    record = sch.SCHEDULE_RECORDS.get(schedule)
    if record is None or record.random or record.needs_normal:
        return None
    return [record.normal(dim, g, 0) for g in generations if g >= 1]


def moment_trajectory(
    populations, cls: str, label: str = "", schedule: str | None = "alternating", base=None
) -> MomentTrajectory:
    """Moments per generation of a population history (``generation -> rows``), d = 2 or 3.

    ``base``: d = 2 ``(a, b)`` of the FPA base (default: from the generation-0 median); d = 3
    base rows ``(3, 6)`` or a :class:`ChartD3` (default: the ensemble's base point, as every
    near_fpa with ``angle = 0`` and every near_pressureless ensemble).  A d = 3 history whose
    generation-0 median lies far along the set from the base (``> ALONG_SET_LIMIT``, e.g. a
    rotated near_fpa) raises ``ValueError``: pass its base.
    """
    _check_class(cls)
    history = as_history(populations)
    widths = {r.shape[-1] for r in history.values()}
    if len(widths) != 1:
        raise InputError("populations: generations mix d = 2 and d = 3 rows")
    dim = 2 if widths.pop() == 3 else 3
    gens = np.array(sorted(history))
    chart = None
    if dim == 3:
        chart = base if isinstance(base, ChartD3) else chart_d3(cls, base)
        if chart.cls != cls:
            raise InputError(f"base: a chart of class {chart.cls!r}, not {cls!r}")
        base = None
    elif cls == "fpa" and base is None:
        base = fpa_base(history[int(gens[0])])
    means, covs, counts = [], [], []
    for g in gens:
        rows = history[int(g)]
        xi = coordinates_d3(rows, chart) if dim == 3 else centred_coordinates(rows, cls, base)
        m, c = robust_moments(xi)
        means.append(m)
        covs.append(c)
        counts.append(int(np.sum(np.all(np.isfinite(xi), axis=1))))
    if dim == 3:
        far = float(np.max(np.abs(means[0][list(chart.along)])))
        if not far <= ALONG_SET_LIMIT:
            raise InputError(
                f"populations: generation 0 lies far from the chart base (|median| along the "
                f"set {far:.2g} > {ALONG_SET_LIMIT}); pass base= rows of its base constraint"
            )
    normals = schedule_normals(schedule, dim, gens.tolist()) if schedule else None
    return MomentTrajectory(
        label,
        cls,
        gens,
        np.array(means),
        np.array(covs),
        base,
        normals,
        chart=chart,
        counts=np.array(counts),
    )


@cache
def _drift_functions(cls: str):
    """Numeric d = 2 ``K_a : C`` for normals x, y from the symbolic expansion (cached)."""
    import sympy as sp

    from symbolic import stability as st

    chart = st.fpa_chart_d2() if cls == "fpa" else st.pressureless_chart_d2()
    cov = st.symbolic_covariance(2)
    a, b = sp.Symbol("a", real=True), sp.Symbol("b", real=True)
    args = (a, b, cov[0, 0], cov[0, 1], cov[1, 1])
    return [sp.lambdify(args, list(st.expand_join(chart, n).drift(cov)), "numpy") for n in (0, 1)]


def drift_step(traj: MomentTrajectory, normal: int, cov: np.ndarray) -> np.ndarray:
    """One-step second-order drift ``K_normal : C`` of the mean in ``traj``'s chart."""
    if traj.dim == 3:
        return np.einsum("kij,ij->k", drift_hessians_d3(traj.chart)[normal], cov)
    a, b = traj.base if traj.base is not None else (1.0, 0.0)
    funcs = _drift_functions(traj.cls)
    return np.asarray(funcs[normal](a, b, cov[0, 0], cov[0, 1], cov[1, 1]), dtype=float)


def predicted_moments(traj: MomentTrajectory, start: int = 0, steps: int | None = None):
    """Second-order recursion from the moments of generation index ``start``: (mean, cov).

    Iterates the full mean vector and covariance matrix (d = 3: 9 and 9 x 9); generations past
    the trajectory continue the alternating cycle.
    """
    if traj.normals is None:
        raise InputError("moment flow: no analytic recursion for a random schedule")
    steps = len(traj.generations) - 1 - start if steps is None else steps
    m = traj.mean[start].copy()
    c = traj.cov[start].copy()
    means, covs = [m.copy()], [c.copy()]
    for k in range(steps):
        g = int(traj.generations[start]) + k + 1
        normal = traj.normals[g - 1] if g - 1 < len(traj.normals) else (g - 1) % traj.dim
        m = m + drift_step(traj, normal, c)
        c = c / 2
        means.append(m.copy())
        covs.append(c.copy())
    return np.array(means), np.array(covs)


def with_initial_offset(traj: MomentTrajectory, offset: float) -> MomentTrajectory:
    """A copy of ``traj`` whose generation-0 mean is moved off the set by ``offset``.

    The mean's first coordinate (``xi_0``; d = 3 ``xi[0, 0]``, the ensembles' offset
    coordinate) becomes ``offset`` and, in d = 3, the other transverse coordinates 0; the
    covariances, chart and normals are kept, label and member counts are not.  The
    :func:`predicted_moments` of such copies give a family of recursion curves from other initial
    means at the same initial covariance.
    """
    out = MomentTrajectory(
        "",
        traj.cls,
        traj.generations,
        traj.mean.copy(),
        traj.cov.copy(),
        traj.base,
        traj.normals,
        chart=traj.chart,
    )
    if traj.dim == 3:
        out.mean[0, list(traj.transverse)] = 0.0
    out.mean[0, 0] = offset
    return out


def trajectories_from_scan(ds, points: Sequence[int] | None = None) -> list[MomentTrajectory]:
    """Moment trajectories of the near_fpa / near_pressureless points of a scan (d = 2, 3).

    d = 3 charts are at the ensembles' base points (scans draw near_fpa with ``angle = 0``).
    """
    out = []
    candidates = range(ds.sizes["point"]) if points is None else points
    for i in candidates:
        info = point_info(ds, i)
        cls = class_of_ensemble(info["ensemble"])
        if cls is None:
            continue
        traj = moment_trajectory(sample_history(ds, i), cls, info["label"], info["schedule"])
        traj.extra["point"] = i
        traj.extra["trusted"] = trusted_generation(ds, i)  # None: the file does not say
        out.append(traj)
    return out


# ------------------------------------------------------------------- population histories
def as_history(populations: Mapping[int, Any] | Any) -> dict[int, np.ndarray]:
    """Normalise ``{generation: rows}`` or a sequence of rows (generation = index).

    Returns ``generation -> float rows (N, c, m)`` sorted by generation (2-D rows ``(N, m)``
    get ``c = 1``); ``ValueError`` (one line) for rows that are not canonical Mandel rows of
    d = 2 or 3, or no generation.
    """
    if isinstance(populations, Mapping):
        items = populations.items()
    else:
        items = enumerate(populations)
    out = {}
    for gen, rows in items:
        arr = np.asarray(rows, dtype=float)
        if arr.ndim == 2:
            arr = arr[:, None, :]
        if arr.ndim != 3 or arr.shape[-1] not in (3, 6):
            raise InputError(
                f"populations: generation {gen}: expected canonical Mandel rows (N, c, m), "
                f"got shape {arr.shape}"
            )
        out[int(gen)] = arr
    if not out:
        raise InputError("populations: no generations given")
    return dict(sorted(out.items()))


def chi_of(rows: np.ndarray) -> np.ndarray:
    """Isotropic fraction of canonical rows (orthonormal rows; d = 2 unit rows)."""
    arr = np.asarray(rows, dtype=float)
    if arr.shape[-1] == 3:  # normalise d = 2 rows so that any nonzero scale is accepted
        arr = arr / np.linalg.norm(arr, axis=-1, keepdims=True)
    return isotropic_fraction_rows(arr)
