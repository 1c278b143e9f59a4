"""Figure 2: moment-flow diagram -- (fluctuation spread, off-set mean) generation by generation,
with the second-order recursion of :mod:`symbolic.stability` drawn behind the Monte Carlo.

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

Off-set mean (y axis).  d = 2: the signed median of the transverse coordinate ``xi_0``
(``xi_iso`` or ``xi_n``).  d = 3: the set is left along three transverse coordinates and the
second-order drift has comparable components along all three (for the near_fpa base it is
largest on rows 1 and 2, not on row 0 where the ensemble's offset sits), so no single signed
coordinate shows it.  The y axis is the gauge-invariant norm ``|m_perp|`` of the vector of
transverse medians: ``sqrt(chi)`` (FPA) or ``sqrt(1 - chi)`` (pressureless) of the constraint at
the median coordinates, to leading order -- the distance of the mean off the set; it equals
``|isotropic|`` (near_fpa) or ``|offset|`` (near_pressureless) for the noise-free base.  The
"drift of the mean" panel shows ``|m_perp - m_perp(0)|``.

Spread (x axis): ``sigma = sqrt(tr C)``, ``C`` the robust covariance of ``xi`` (squared IQR /
1.349 variances, Gnanadesikan-Kettenring covariance); in d = 3 a GOE perturbation ``eps G`` of
the rows gives ``C = eps^2 I_9`` at first order, ``sigma = 3 eps``.

The analytic curves iterate, from each trajectory's generation-0 moments (the full mean vector
and covariance matrix), ``C' = C / 2`` and ``m' = m + K_a : C`` with the Hessian drift ``K_a``
of ``symbolic.stability`` for the normal ``a`` of each generation (alternating schedules: x, y
in d = 2, x, y, z in d = 3), then project with the same scalar.  d = 2: ``expand_join`` with the
base symbolic in ``(a, b)``.  d = 3: ``symbolic.stability.drift_hessians`` (exact, equal to
``expand_join``) at the exact rational point within rounding of the float base that keeps the
class property exactly (``exact_fpa_base_d3``: traceless rows; ``exact_pressureless_base_d3``:
row 0 = ``I``) -- an exact fixed point, since every constant constraint is one -- carried to the
orthonormal frame by the linear change of chart.  Fixed points: every ensemble with
``sigma = 0`` (the line of constant fixed points); ``m_perp = 0`` is the invariant set
(invariant for fluctuations along it only).

Error bars: the sampling SE of the medians (``sqrt(pi / 2) sqrt(C_ii / M)``, ``M`` members),
summed in quadrature over the transverse coordinates; a d = 3 norm is biased upwards by noise of
about this size.  Trajectories whose initial spreads differ by more than a factor 10 are drawn
on a log spread axis (d = 3: log-log, where the ``eps^2`` drift is a constant spacing).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cache

import numpy as np
from matplotlib.lines import Line2D

from rgflow.plot._style import CATEGORY_CYCLE, OKABE_ITO, new_axes, styled
from rgflow.plot.data import as_history, point_info, sample_history

CLASSES = ("fpa", "pressureless")
IQR_TO_SIGMA = 1.0 / 1.3489795003921634
COORDINATE_NAMES = {"fpa": ("ξ_iso", "ξ_rot"), "pressureless": ("ξ_n", "ξ_s")}
#: d = 3 complement labels (columns of ``xi``) and the transverse flat indices of each class.
LABELS_D3 = {"fpa": ("iso", "dev_a", "dev_b"), "pressureless": ("D", "dev_b", "dev_c")}
TRANSVERSE_D3 = {"fpa": (0, 3, 6), "pressureless": (0, 1, 2)}
#: Largest |median| of a generation-0 coordinate *along* the set accepted as "near the base".
ALONG_SET_LIMIT = 0.1
_ISO3 = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]) / math.sqrt(3.0)


def class_of_ensemble(ensemble: str) -> str | None:
    """Invariant-set class of an ensemble that is a small perturbation of one base point.

    ``fpa_random_axes`` has Haar-random principal axes (not near one base constraint; O(1)
    Cauchy-like chart spread), so the centred-chart moments and the recursion do not apply.
    """
    if ensemble == "near_fpa":
        return "fpa"
    if ensemble == "near_pressureless":
        return "pressureless"
    return None


def _check_class(cls: str) -> str:
    if cls not in CLASSES:
        raise ValueError(f"class: expected 'fpa' or 'pressureless', got {cls!r}")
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
    tolerance 1e-9), else ``ValueError`` (one line).
    """
    from rgflow import ensembles as ens
    from rgflow import representation as rep

    _check_class(cls)
    if base is None:
        rows = ens.fpa_base(3) if cls == "fpa" else ens.pressureless_base(3)
    else:
        rows = np.asarray(base, dtype=float)
        if rows.shape != (3, 6):
            raise ValueError(f"base: expected d = 3 Mandel rows of shape (3, 6), got {rows.shape}")
        rows = rep.canonical_rows(rows, "base")
    if cls == "fpa":
        if np.max(np.abs(rows @ _ISO3)) > 1e-9:
            raise ValueError("base: an FPA base must have traceless rows")
        first = _ISO3
    else:
        if abs(abs(rows[0] @ _ISO3) - 1.0) > 1e-9:
            raise ValueError("base: a pressureless base must have the identity as its row 0")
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
        ok = np.abs(np.linalg.det(a)) > 1e-12 * scale
    out = np.full((q.shape[0], 9), np.nan)
    if np.any(ok):
        out[ok] = np.linalg.solve(a[ok], b[ok]).reshape(-1, 9)
    return out


def _exact_chart(chart: ChartD3):
    """The symbolic chart at the exact rational point within rounding of ``chart.base``."""
    from symbolic import stability as st

    if chart.cls == "fpa":
        return st.fpa_chart_d3(st.exact_fpa_base_d3(chart.base.tolist()))
    return st.pressureless_chart_d3(st.exact_pressureless_base_d3(chart.base.tolist()))


@cache
def _hessians_d3(key: tuple[str, bytes, bytes]) -> np.ndarray:
    from symbolic import stability as st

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
    if resid > 1e-12:
        raise RuntimeError(f"moment flow: exact chart differs from the numeric one ({resid:.1e})")
    lin = np.kron(np.linalg.inv(g), s.T)  # row-major vec(G^{-1} X S) = (G^{-1} (x) S^T) vec(X)
    inv = np.linalg.inv(lin)
    out = np.empty((3, 9, 9, 9))
    for normal in range(3):
        exact_h = st.drift_hessians(exact, normal)
        h_r = np.array([np.array(h.tolist(), dtype=float) for h in exact_h])
        # C_r = L^-1 C L^-T and m = L m_r:  H[k] = sum_l L[k, l] L^-T H_r[l] L^-1
        out[normal] = np.einsum("kl,lij->kij", lin, np.einsum("ai,lab,bj->lij", inv, h_r, inv))
    out = (out + np.swapaxes(out, 2, 3)) / 2
    out.setflags(write=False)
    return out


def drift_hessians_d3(chart: ChartD3) -> np.ndarray:
    """Drift Hessians ``(3 normals, 9, 9, 9)`` in the coordinates of ``chart`` (cached).

    One-step drift of the mean for normal ``a``: ``(K_a : C)_k = sum_ij H[a, k, i, j] C_ij``.
    From :func:`symbolic.stability.drift_hessians` at the exact rational base (well under a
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
        return np.sqrt(np.trace(self.cov, axis1=1, axis2=2))

    def offset_of(self, mean: np.ndarray) -> np.ndarray:
        """The y-axis scalar of mean vectors ``(..., k)``: d = 2 ``m_0``; d = 3 ``|m_perp|``."""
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
        return self.offset_of(self.mean)

    def median_se(self) -> np.ndarray | None:
        """Sampling standard errors ``(G, k)`` of the median coordinates (Gaussian shape:
        ``sqrt(pi / 2) sqrt(C_ii / M)``, ``M`` members), or ``None`` without counts."""
        if self.counts is None:
            return None
        var = np.diagonal(self.cov, axis1=1, axis2=2)
        return np.sqrt(np.pi / 2 * np.maximum(var, 0.0) / np.asarray(self.counts)[:, None])

    def offset_se(self, relative: bool = False) -> np.ndarray | None:
        """Noise radius of the plotted scalar: ``sqrt(sum_perp SE_i^2)`` of the medians (with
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
    if schedule == "alternating":
        return [(g - 1) % dim for g in generations if g >= 1]
    return None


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
        raise ValueError("populations: generations mix d = 2 and d = 3 rows")
    dim = 2 if widths.pop() == 3 else 3
    gens = np.array(sorted(history))
    chart = None
    if dim == 3:
        chart = base if isinstance(base, ChartD3) else chart_d3(cls, base)
        if chart.cls != cls:
            raise ValueError(f"base: a chart of class {chart.cls!r}, not {cls!r}")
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
            raise ValueError(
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
        raise ValueError("moment flow: no analytic recursion for a random schedule")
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
        out.append(traj)
    return out


def _axis_names(traj: MomentTrajectory) -> dict[str, str]:
    if traj.dim == 2:
        name = COORDINATE_NAMES[traj.cls][0]
        return {
            "zero": f"{name} = 0",
            "y": f"off-set mean: median {name}",
            "drift": f"drift of the mean: median {name} − its generation-0 value",
            "x": "fluctuation spread σ = (tr C)^½ (chart units)",
        }
    if traj.cls == "fpa":
        perp, approx = "|median ξ[:, iso]|", "≈ √χ"
    else:
        perp, approx = "|median ξ[0, :]|", "≈ √(1 − χ)"
    return {
        "zero": "|m⊥| = 0",
        "y": f"off-set mean |m⊥| = {perp} {approx}",
        "drift": "transverse drift of the mean |m⊥ − m⊥(g = 0)|",
        "x": "fluctuation spread σ = (tr C)^½ (9 chart coordinates)",
    }


@styled
def plot_moment_flow(
    trajectories: Sequence[MomentTrajectory],
    *,
    ax=None,
    analytic: bool = True,
    background: int = 7,
    relative: bool = False,
    errors: bool = True,
    scale: str = "auto",
    title: str | None = None,
):
    """Moment-flow diagram: off-set mean against fluctuation spread, one curve per ensemble.

    Monte Carlo points (markers, arrows from generation to generation) over the analytic
    second-order recursion started at each trajectory's generation 0 (dashed) and a faint
    family of recursion curves from other initial means at the same initial covariance (d = 3:
    initial means along the ensembles' offset coordinate ``xi[0, 0]``).  ``relative=True``
    draws the drift of the mean from generation 0 (invisible next to large offsets) and no
    background family.  All trajectories must be of one class and dimension.  Each MC line has
    ``gid = "mc:<label>"`` and the analytic ones ``"analytic:<label>"``.  ``errors``: vertical
    bars of the sampling noise radius of the medians (:meth:`MomentTrajectory.offset_se`), where
    the trajectory knows its member counts; in d = 3 a norm within its bar of 0 is noise.
    ``scale``: ``"linear"``, ``"log"`` (log spread axis; in d = 3 also a log y axis, where the
    ``eps^2`` scaling of the drift reads as equal spacing) or ``"auto"`` (log when the initial
    spreads differ by more than a factor 10, as in a scan over decades of eps).
    """
    trajectories = list(trajectories)
    if not trajectories:
        raise ValueError(
            "moment flow: no trajectories of the FPA or pressureless class "
            "(near_fpa / near_pressureless ensembles)"
        )
    kinds = {(t.dim, t.cls) for t in trajectories}
    if len(kinds) != 1:
        got = ", ".join(f"{c} d = {d}" for d, c in sorted(kinds))
        raise ValueError(f"moment flow: one class and dimension per diagram, got {got}")
    dim, cls = kinds.pop()
    if scale not in ("auto", "linear", "log"):
        raise ValueError(f"scale: expected 'auto', 'linear' or 'log', got {scale!r}")
    s0 = [float(t.spread[0]) for t in trajectories]
    if scale == "auto":
        scale = "log" if min(s0) > 0 and max(s0) > 10 * min(s0) else "linear"
    logx = scale == "log"
    logy = logx and dim == 3  # d = 3 plots norms (>= 0); d = 2 a signed coordinate
    fig, ax = new_axes(ax, figsize=(8.0, 4.6))
    names = _axis_names(trajectories[0])
    s_max = max(float(np.nanmax(t.spread)) for t in trajectories)

    def y_of(t: MomentTrajectory, mean: np.ndarray) -> np.ndarray:
        return t.drift_of(mean, t.mean[0]) if relative else t.offset_of(mean)

    def curve(y: np.ndarray) -> np.ndarray:  # log axes: leave out zeros (generation 0's drift)
        return np.where(y > 0, y, np.nan) if logy else y

    y_all = np.concatenate([y_of(t, t.mean) for t in trajectories])
    handles = []
    can_predict = analytic and all(t.normals is not None for t in trajectories)
    if can_predict and background and not relative:
        ref = max(trajectories, key=lambda t: float(t.spread[0]))  # family spans the x range
        lo, hi = float(np.nanmin(y_all)), float(np.nanmax(y_all))
        pad = 0.25 * (hi - lo) + 0.3 * s_max
        starts = np.linspace(lo - pad, hi + pad, background)
        if dim == 3:
            starts = np.linspace(0.0, hi + pad, background)
        if logy:
            positive = y_all[np.isfinite(y_all) & (y_all > 0)]
            low = float(positive.min()) if positive.size else 1e-6
            starts = np.geomspace(low / 3, 3 * max(hi, low), background)
        for m0 in starts:
            bg = MomentTrajectory(
                "",
                cls,
                ref.generations,
                ref.mean.copy(),
                ref.cov.copy(),
                ref.base,
                ref.normals,
                chart=ref.chart,
            )
            if dim == 3:
                bg.mean[0, list(ref.transverse)] = 0.0
            bg.mean[0, 0] = m0
            pm, pc = predicted_moments(bg, steps=len(ref.generations) + 6)
            ax.plot(
                np.sqrt(np.trace(pc, axis1=1, axis2=2)),
                curve(bg.offset_of(pm)),
                color="0.82",
                lw=0.8,
                zorder=0,
            )
    for k, t in enumerate(trajectories):
        colour = CATEGORY_CYCLE[k % len(CATEGORY_CYCLE)]
        x, y = t.spread, y_of(t, t.mean)
        if can_predict:
            pm, pc = predicted_moments(t)
            ax.plot(
                np.sqrt(np.trace(pc, axis1=1, axis2=2)),
                curve(y_of(t, pm)),
                ls="--",
                lw=1.2,
                color=colour,
                alpha=0.8,
                zorder=1,
                gid=f"analytic:{t.label}",
            )
        (line,) = ax.plot(
            x,
            y,
            "o",
            ms=5,
            color=colour,
            mec="black",
            mew=0.5,
            zorder=3,
            label=t.label,
            gid=f"mc:{t.label}",
        )
        handles.append(line)
        err = t.offset_se(relative) if errors else None
        if err is not None:
            ax.errorbar(
                x,
                y,
                yerr=err,
                fmt="none",
                ecolor=colour,
                elinewidth=0.7,
                capsize=1.5,
                alpha=0.55,
                zorder=2,
            )
        for j in range(len(x) - 1):
            ends = np.array([x[j], y[j], x[j + 1], y[j + 1]])
            if np.all(np.isfinite(ends)) and not (logy and min(y[j], y[j + 1]) <= 0):
                ax.annotate(
                    "",
                    xy=(x[j + 1], y[j + 1]),
                    xytext=(x[j], y[j]),
                    zorder=2,
                    arrowprops={
                        "arrowstyle": "->",
                        "color": colour,
                        "lw": 1.0,
                        "shrinkA": 3,
                        "shrinkB": 3,
                    },
                )
    set_name = (
        "FPA set" if cls == "fpa" else ("pressureless point" if dim == 2 else "pressureless set")
    )
    if logx:  # the fixed line sigma = 0 and (d = 3) the set lie off the log axes
        ax.set_xscale("log")
        handles.append(
            Line2D([], [], color="none", label="σ → 0 (far left): constant fixed points")
        )
    else:
        ax.axvline(0.0, color="black", lw=2.2, zorder=1)
        handles.append(Line2D([], [], color="black", lw=2.2, label="σ = 0: constant fixed points"))
    if logy:
        ax.set_yscale("log")
        handles.append(
            Line2D([], [], color="none", label=f"{names['zero']} (far below): {set_name}")
        )
    else:
        ax.axhline(0.0, color=OKABE_ITO["vermillion"], lw=1.0, ls=":", zorder=1)
        handles.append(
            Line2D(
                [],
                [],
                color=OKABE_ITO["vermillion"],
                lw=1.0,
                ls=":",
                label=f"{names['zero']}: {set_name}",
            )
        )
    if can_predict:
        handles.append(Line2D([], [], color="0.3", ls="--", label="2nd-order recursion"))
        if background and not relative:
            handles.append(
                Line2D([], [], color="0.82", lw=0.8, label="recursion, other initial means")
            )
    if errors and any(t.counts is not None for t in trajectories):
        handles.append(
            Line2D([], [], color="0.3", marker="|", ls="none", ms=8, label="±1 SE of the medians")
        )
    if not logx:
        ax.set_xlim(-0.04 * s_max, 1.08 * s_max)
    ax.set_xlabel(names["x"])
    ax.set_ylabel(names["drift"] if relative else names["y"])
    ax.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7.5, frameon=False
    )
    ax.grid(alpha=0.3)
    ax.set_title(title or f"moment flow near the {set_name} (d = {dim})")
    return fig, ax


def move_legend(source, target) -> None:
    """Show ``source``'s legend (the absolute panel's: it names every line) beside ``target``
    in place of ``target``'s own, for side-by-side absolute / relative panels."""
    legend = source.get_legend()
    if legend is None:
        return
    handles = list(legend.legend_handles)
    labels = [t.get_text() for t in legend.get_texts()]
    legend.remove()
    if target.get_legend() is not None:
        target.get_legend().remove()
    target.legend(
        handles,
        labels,
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize=7.5,
        frameon=False,
    )
