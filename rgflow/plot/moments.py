"""Figure 2: moment-flow diagram -- (fluctuation spread, off-set mean) generation by generation,
with the second-order recursion of :mod:`symbolic.stability` drawn behind the Monte Carlo.

The quantities (centred charts, robust moments, the off-set mean ``|m_perp|``, the spread
``sigma = sqrt(tr C)``, the recursion and the sampling noise radius) are computed by
:mod:`rgflow.moments`; this module only draws them: x = spread, y = off-set mean (or its drift
from generation 0), the recursion as dashed curves from each trajectory's generation-0 moments
and as a faint family from other initial means.  Fixed points: every ensemble with
``sigma = 0`` (the line of constant fixed points); ``m_perp = 0`` is the invariant set.

Error bars: the sampling SE of the medians, summed in quadrature over the transverse
coordinates (:meth:`rgflow.moments.MomentTrajectory.offset_se`).  Trajectories whose initial
spreads differ by more than a factor 10 are drawn on a log spread axis (d = 3: log-log, where
the ``eps^2`` drift is a constant spacing).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.lines import Line2D

from rgflow.errors import InputError
from rgflow.moments import (
    MomentTrajectory,
    predicted_moments,
    spread_of,
    with_initial_offset,
)
from rgflow.plot._style import CATEGORY_CYCLE, OKABE_ITO, generations_text, new_axes, styled

#: The d = 2 transverse chart coordinate of each class (``rgflow.moments.COORDINATE_NAMES``),
#: in words and typeset: what the off-set mean measures.
TRANSVERSE_NAMES = {
    "fpa": r"isotropic part $\xi_\mathrm{iso}$",
    "pressureless": r"deviatoric part $\xi_n$",
}
#: The spread axis, typeset (``sigma = sqrt(tr C)``, C the robust covariance of the chart).
SPREAD_NAME = r"fluctuation spread $\sigma = \sqrt{\mathrm{tr}\,C}$"


def _axis_names(traj: MomentTrajectory) -> dict[str, str]:
    if traj.dim == 2:
        name = TRANSVERSE_NAMES[traj.cls]
        symbol = name.split(" ")[-1]
        return {
            "zero": f"{symbol} = 0",
            "y": f"off-set mean: median {name}",
            "drift": f"drift of the mean: median {symbol} − its value at g = 0",
            "x": f"{SPREAD_NAME} (chart units)",
        }
    if traj.cls == "fpa":
        perp = r"isotropic parts $|\mathrm{median}\,\xi_{a,\mathrm{iso}}|$"
        approx = r"$\approx \sqrt{\chi}$"
    else:
        perp = r"row 0 $|\mathrm{median}\,\xi_{0,j}|$"
        approx = r"$\approx \sqrt{1 - \chi}$"
    return {
        "zero": r"$|m_\perp| = 0$",
        "y": rf"off-set mean $|m_\perp|$ = {perp} {approx}",
        "drift": r"transverse drift of the mean $|m_\perp - m_\perp(g = 0)|$",
        "x": f"{SPREAD_NAME} (9 chart coordinates)",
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
        raise InputError(
            "moment flow: no trajectories of the FPA or pressureless class "
            "(near_fpa / near_pressureless ensembles)"
        )
    kinds = {(t.dim, t.cls) for t in trajectories}
    if len(kinds) != 1:
        got = ", ".join(f"{c} d = {d}" for d, c in sorted(kinds))
        raise InputError(f"moment flow: one class and dimension per diagram, got {got}")
    dim, cls = kinds.pop()
    if scale not in ("auto", "linear", "log"):
        raise InputError(f"scale: expected 'auto', 'linear' or 'log', got {scale!r}")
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
    any_late = False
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
            bg = with_initial_offset(ref, m0)
            pm, pc = predicted_moments(bg, steps=len(ref.generations) + 6)
            ax.plot(
                spread_of(pc),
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
                spread_of(pc),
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
        horizon = t.extra.get("trusted")
        late = (np.asarray(t.generations) > horizon) if horizon is not None else None
        if late is not None and np.any(late):  # past the trusted horizon: hollow, as the cobweb
            ax.plot(x[late], y[late], "o", ms=5, mfc="white", mec=colour, mew=1.0, zorder=3.5,
                    gid=f"untrusted:{t.label}")
            any_late = True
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
    if any_late:
        handles.append(Line2D([], [], marker="o", ls="none", ms=5, mfc="white", mec="0.3",
                              label="hollow: past the trusted horizon (N and N/4 disagree)"))
    gens = sorted({int(g) for t in trajectories for g in t.generations})
    handles.append(
        Line2D([], [], color="none", label=f"generations drawn: {generations_text(gens)}")
    )
    if errors and any(t.counts is not None for t in trajectories):
        handles.append(
            Line2D([], [], color="0.3", marker="|", ls="none", ms=8, label="±1 SE of the medians")
        )
    if not logx and s_max > 0:  # every spread 0 (eps = 0): matplotlib's own limits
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
