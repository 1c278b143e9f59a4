"""Figure 2: moment-flow diagram -- (fluctuation spread, off-set mean) generation by generation,
with the second-order recursion of :mod:`symbolic.stability` drawn behind the Monte Carlo.

Variables (d = 2, exactly those of ``symbolic.stability``): every member ``Q`` gets the
gauge-invariant coordinates of the chart centred at a base constraint ``Q*``::

    xi(Q) = (Q Q*^+)^{-1} (Q N^+),    N = complement rows of the chart

* FPA class: ``Q* = (a, -a, b)`` (unit Mandel norm), the deviatoric part of the generation-0
  median constraint; ``xi = (xi_iso, xi_rot)`` with complement ``iso = (1, 1, 0)`` (transverse:
  off FPA) and ``rot = (-b, b, 2a)`` (along FPA).
* pressureless class: ``Q* = I`` (Mandel ``(1, 1, 0)``), ``xi = (xi_n, xi_s)`` with complement
  ``(1, -1, 0)``, ``(0, 0, 1)``; both transverse.

Per generation the diagram shows the off-set mean ``m = median xi_0`` (``xi_iso`` or ``xi_n``,
the coordinate the second-order drift acts on) against the fluctuation spread
``sigma = sqrt(tr C)``, ``C`` the robust covariance of ``xi`` (squared IQR / 1.349 variances,
Gnanadesikan-Kettenring covariance).  The analytic curves iterate, from each trajectory's
generation-0 moments, ``C' = C / 2`` and ``m' = m + K_a : C`` with the Hessian drift ``K_a`` of
``symbolic.stability.expand_join`` for the normal ``a`` of each generation (alternating or fixed
schedules only).  Fixed points: every ensemble with ``sigma = 0`` (the line of constant fixed
points); ``m = 0`` is the invariant set (invariant for fluctuations along it only).
"""

from __future__ import annotations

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


def chart_matrices(cls: str, base: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(Q*, N)``: base row (1, 3) and complement rows (2, 3) of the centred chart."""
    if cls == "pressureless":
        return np.array([[1.0, 1.0, 0.0]]), np.array([[1.0, -1.0, 0.0], [0.0, 0.0, 1.0]])
    if cls != "fpa":
        raise ValueError(f"class: expected 'fpa' or 'pressureless', got {cls!r}")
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


def centred_coordinates(rows, cls: str, base=None) -> np.ndarray:
    """``xi`` ``(N, 2)`` of d = 2 rows in the chart centred at the base (module docs)."""
    q_star, comp = chart_matrices(cls, base)
    v = np.asarray(rows, dtype=float).reshape(-1, 3)
    qp = q_star.T / float((q_star @ q_star.T)[0, 0])
    npl = comp.T @ np.linalg.inv(comp @ comp.T)
    with np.errstate(divide="ignore", invalid="ignore"):
        return (v @ npl) / (v @ qp)


def robust_moments(xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Median and robust covariance (Gnanadesikan-Kettenring with IQR scales) of ``xi``."""
    xi = xi[np.all(np.isfinite(xi), axis=1)]

    def var(u):
        q75, q25 = np.quantile(u, [0.75, 0.25])
        return ((q75 - q25) * IQR_TO_SIGMA) ** 2

    k = xi.shape[1]
    cov = np.empty((k, k))
    for i in range(k):
        cov[i, i] = var(xi[:, i])
        for j in range(i):
            cov[i, j] = cov[j, i] = (var(xi[:, i] + xi[:, j]) - var(xi[:, i] - xi[:, j])) / 4
    return np.median(xi, axis=0), cov


@dataclass
class MomentTrajectory:
    """Moments of one ensemble per generation in the centred chart (see the module docs)."""

    label: str
    cls: str
    generations: np.ndarray
    mean: np.ndarray  # (G, 2)
    cov: np.ndarray  # (G, 2, 2)
    base: tuple[float, float] | None = None
    normals: list[int] | None = None  # normal of the join that produced each generation >= 1
    extra: dict = field(default_factory=dict)

    @property
    def spread(self) -> np.ndarray:
        return np.sqrt(np.trace(self.cov, axis1=1, axis2=2))

    @property
    def offset(self) -> np.ndarray:
        return self.mean[:, 0]


def schedule_normals(schedule: str, dim: int, generations: Sequence[int]) -> list[int] | None:
    """Joining normals of generations ``>= 1`` for deterministic schedules (else ``None``)."""
    if schedule == "alternating":
        return [(g - 1) % dim for g in generations if g >= 1]
    return None


def moment_trajectory(
    populations, cls: str, label: str = "", schedule: str | None = "alternating", base=None
) -> MomentTrajectory:
    """Moments per generation of a d = 2 population history (``generation -> rows``)."""
    history = as_history(populations)
    if any(r.shape[-1] != 3 for r in history.values()):
        raise ValueError("populations: the moment-flow diagram is defined for d = 2 only")
    gens = np.array(sorted(history))
    if cls == "fpa" and base is None:
        base = fpa_base(history[int(gens[0])])
    means, covs = [], []
    for g in gens:
        m, c = robust_moments(centred_coordinates(history[int(g)], cls, base))
        means.append(m)
        covs.append(c)
    normals = schedule_normals(schedule, 2, gens.tolist()) if schedule else None
    return MomentTrajectory(label, cls, gens, np.array(means), np.array(covs), base, normals)


@cache
def _drift_functions(cls: str):
    """Numeric ``K_a : C`` for normals x, y from the symbolic expansion (cached)."""
    import sympy as sp

    from symbolic import stability as st

    chart = st.fpa_chart_d2() if cls == "fpa" else st.pressureless_chart_d2()
    cov = st.symbolic_covariance(2)
    a, b = sp.Symbol("a", real=True), sp.Symbol("b", real=True)
    args = (a, b, cov[0, 0], cov[0, 1], cov[1, 1])
    return [sp.lambdify(args, list(st.expand_join(chart, n).drift(cov)), "numpy") for n in (0, 1)]


def predicted_moments(traj: MomentTrajectory, start: int = 0, steps: int | None = None):
    """Second-order recursion from the moments of generation index ``start``: (mean, cov)."""
    if traj.normals is None:
        raise ValueError("moment flow: no analytic recursion for a random schedule")
    funcs = _drift_functions(traj.cls)
    a, b = traj.base if traj.base is not None else (1.0, 0.0)
    steps = len(traj.generations) - 1 - start if steps is None else steps
    m = traj.mean[start].copy()
    c = traj.cov[start].copy()
    means, covs = [m.copy()], [c.copy()]
    for k in range(steps):
        g = int(traj.generations[start]) + k + 1
        normal = (
            traj.normals[min(g - 1, len(traj.normals) - 1)]
            if g - 1 < len(traj.normals)
            else (g - 1) % 2
        )
        m = m + np.asarray(funcs[normal](a, b, c[0, 0], c[0, 1], c[1, 1]), dtype=float)
        c = c / 2
        means.append(m.copy())
        covs.append(c.copy())
    return np.array(means), np.array(covs)


def trajectories_from_scan(ds, points: Sequence[int] | None = None) -> list[MomentTrajectory]:
    """Moment trajectories of the d = 2 points of a scan with an invariant-set class."""
    out = []
    candidates = range(ds.sizes["point"]) if points is None else points
    for i in candidates:
        info = point_info(ds, i)
        cls = class_of_ensemble(info["ensemble"])
        if info["dim"] != 2 or cls is None:
            continue
        traj = moment_trajectory(sample_history(ds, i), cls, info["label"], info["schedule"])
        traj.extra["point"] = i
        out.append(traj)
    return out


@styled
def plot_moment_flow(
    trajectories: Sequence[MomentTrajectory],
    *,
    ax=None,
    analytic: bool = True,
    background: int = 7,
    relative: bool = False,
    title: str | None = None,
):
    """Moment-flow diagram: off-set mean against fluctuation spread, one curve per ensemble.

    Monte Carlo points (markers, arrows from generation to generation) over the analytic
    second-order recursion started at each trajectory's generation 0 (dashed) and a faint
    family of recursion curves from other initial means at the same initial covariance.
    ``relative=True`` draws ``m - m_0`` (the second-order drift of the mean, invisible next to
    large offsets) and no background family.  All trajectories must be of one class.  Each MC
    line has ``gid = "mc:<label>"`` and the analytic ones ``"analytic:<label>"``.
    """
    trajectories = list(trajectories)
    if not trajectories:
        raise ValueError("moment flow: no d = 2 trajectories of the FPA or pressureless class")
    classes = {t.cls for t in trajectories}
    if len(classes) != 1:
        raise ValueError(f"moment flow: one class per diagram, got {sorted(classes)}")
    cls = classes.pop()
    fig, ax = new_axes(ax, figsize=(8.0, 4.6))
    name = COORDINATE_NAMES[cls][0]
    s_max = max(float(np.nanmax(t.spread)) for t in trajectories)
    shift = {id(t): (t.offset[0] if relative else 0.0) for t in trajectories}
    y_all = np.concatenate([t.offset - shift[id(t)] for t in trajectories])
    handles = []
    can_predict = analytic and all(t.normals is not None for t in trajectories)
    if can_predict and background and not relative:
        ref = trajectories[0]
        lo, hi = float(np.nanmin(y_all)), float(np.nanmax(y_all))
        pad = 0.25 * (hi - lo) + 0.3 * s_max
        for m0 in np.linspace(lo - pad, hi + pad, background):
            bg = MomentTrajectory(
                "", cls, ref.generations, ref.mean.copy(), ref.cov.copy(), ref.base, ref.normals
            )
            bg.mean[0, 0] = m0
            pm, pc = predicted_moments(bg, steps=len(ref.generations) + 6)
            ax.plot(
                np.sqrt(np.trace(pc, axis1=1, axis2=2)), pm[:, 0], color="0.82", lw=0.8, zorder=0
            )
    for k, t in enumerate(trajectories):
        colour = CATEGORY_CYCLE[k % len(CATEGORY_CYCLE)]
        x, y = t.spread, t.offset - shift[id(t)]
        if can_predict:
            pm, pc = predicted_moments(t)
            ax.plot(
                np.sqrt(np.trace(pc, axis1=1, axis2=2)),
                pm[:, 0] - shift[id(t)],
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
        for j in range(len(x) - 1):
            if np.all(np.isfinite([x[j], y[j], x[j + 1], y[j + 1]])):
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
    ax.axvline(0.0, color="black", lw=2.2, zorder=1)
    ax.axhline(0.0, color=OKABE_ITO["vermillion"], lw=1.0, ls=":", zorder=1)
    set_name = "FPA set" if cls == "fpa" else "pressureless point"
    handles += [
        Line2D([], [], color="black", lw=2.2, label="σ = 0: constant fixed points"),
        Line2D(
            [], [], color=OKABE_ITO["vermillion"], lw=1.0, ls=":", label=f"{name} = 0: {set_name}"
        ),
    ]
    if can_predict:
        handles.append(Line2D([], [], color="0.3", ls="--", label="2nd-order recursion"))
    ax.set_xlim(-0.04 * s_max, 1.08 * s_max)
    ax.set_xlabel("fluctuation spread σ = (tr C)^½ (chart units)")
    if relative:
        ax.set_ylabel(f"drift of the mean: median {name} − its generation-0 value")
    else:
        ax.set_ylabel(f"off-set mean: median {name}")
    ax.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7.5, frameon=False
    )
    ax.grid(alpha=0.3)
    ax.set_title(title or f"moment flow near the {set_name} (d = 2)")
    return fig, ax
