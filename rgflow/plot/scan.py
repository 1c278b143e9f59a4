"""Figure 4: scan summary -- contraction factor and chi drift against eps for every ensemble
and dimension, with the replica confidence intervals and the verdicts as colours."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.lines import Line2D
from scipy import stats as sps

from rgflow.plot._style import MARKERS, VERDICT_COLOURS, new_grid, readable_log_axis, styled
from rgflow.results import group_keys, group_label, scan_groups
from rgflow.scan.dataset import check_scan

PANELS = (
    ("contraction", "spread contraction κ per generation"),
    ("drift_chi", "drift of log median χ / gen."),
)
#: Preferred drift variable (the one the scan's class verdict uses), when the file has it.
DRIFT_DISTANCE = ("drift_distance", "drift of log median distance to set / gen.")


#: Format 2: the late-window slope the asymptotic verdict rests on.
LATE_SLOPE = ("slope_late", "late-window slope of log distance to set / gen.")


def _with_late_interval(ds):
    """``slope_late_lo`` / ``_hi``: the 95 % Student-t interval over replicas."""
    replicas = int(ds.sizes.get("replica", 2))
    half = float(sps.t.ppf(0.975, max(replicas - 1, 1))) * ds["slope_late_se"]
    return ds.assign(slope_late_lo=ds["slope_late"] - half, slope_late_hi=ds["slope_late"] + half)


#: Line styles of the groups that share an ensemble (its marker) but differ in another
#: coordinate (offset, N, schedule, mode): one per distinct value, named in the legend.
LINE_STYLES = ("-", "--", ":", "-.", (0, (5, 1.5, 1, 1.5, 1, 1.5)), (0, (1, 3)), (0, (8, 3)))


def _trusted_runs(limited: np.ndarray) -> list[np.ndarray]:
    """Index runs of consecutive points that are not pool-limited (two points or more)."""
    runs, current = [], []
    for k, lim in enumerate(np.asarray(limited, dtype=bool)):
        if lim:
            if len(current) > 1:
                runs.append(np.array(current))
            current = []
        else:
            current.append(k)
    if len(current) > 1:
        runs.append(np.array(current))
    return runs


@styled
def plot_scan_summary(ds, *, axes=None, title: str | None = None):
    """Contraction factor and drift against eps, one column per dimension in the scan.

    The drift is ``slope_late`` (format 2: the late-window slope of the log median distance to
    the invariant set, on which the asymptotic verdict rests), else ``drift_distance`` (format
    1: the whole-run slope), else ``drift_chi``.

    One line per group of points that differ only in eps (:func:`rgflow.results.scan_groups`:
    points of different ``offset``, ``n``, schedule or mode are never joined); line style = the
    values of those coordinates, each line named in the legend (``near_fpa offset=0.01``).
    Markers: shape = ensemble, fill colour = verdict (hollow: pool-limited, i.e. the N and N/4
    pools disagree; format 2: the verdict says so; lines join neighbouring trusted points only,
    gid ``VAR:LABEL:trusted``); error bars: the 95 % confidence interval
    over replicas
    (``*_lo`` .. ``*_hi``); black bars: the analytic contraction (``contraction_predicted``).
    Reference lines: kappa = 1 (no contraction), kappa = 1/sqrt2 (linear theory), drift 0.

    Returns
    -------
    (fig, axes)
        ``axes`` has shape (2, n_dims); each axes has ``ax.rgflow_series``: a list of dicts
        (``points``, ``eps``, ``value``, ``lo``, ``hi``) of what was drawn.
    """
    ds = check_scan(ds)
    dims = sorted({int(d) for d in np.asarray(ds["dim"].values)})
    fig, flat = new_grid(axes, 2 * len(dims), ncols=len(dims), panel=(4.2, 3.0))
    grid = np.asarray(flat[: 2 * len(dims)], dtype=object).reshape(2, len(dims))
    eps_all = np.asarray(ds["eps"].values, dtype=float)
    ensembles = sorted({str(e) for e in ds["ensemble"].values})
    marker_of = {e: MARKERS[k % len(MARKERS)] for k, e in enumerate(ensembles)}
    # one line style per distinct value of the grouping coordinates other than the ensemble
    every_group = [key for dim in dims for key in scan_groups(ds, dim)]
    rests = list(dict.fromkeys(key[1:] for key in every_group))
    style_of = {rest: LINE_STYLES[k % len(LINE_STYLES)] for k, rest in enumerate(rests)}
    line_handles: dict[str, Line2D] = {}
    verdicts = [str(v) for v in ds["verdict"].values]
    if "slope_late" in ds:  # format 2: the asymptotic verdict and its late window
        limited = np.array([v == "pool-limited" for v in verdicts])
    elif "pool_limited" in ds:
        limited = np.asarray(ds["pool_limited"].values, dtype=bool)
    else:
        limited = np.zeros(eps_all.size, dtype=bool)
    panels = list(PANELS)
    if "slope_late" in ds:
        ds = _with_late_interval(ds)
        panels[1] = LATE_SLOPE
    elif all(f"{DRIFT_DISTANCE[0]}{s}" in ds for s in ("", "_lo", "_hi")):
        panels[1] = DRIFT_DISTANCE
    for col, dim in enumerate(dims):
        groups = scan_groups(ds, dim)
        for row, (var, ylabel) in enumerate(panels):
            ax = grid[row, col]
            ax.rgflow_series = []
            for g, (key, pts) in enumerate(groups.items()):
                label = group_label(ds, key)
                style = style_of[key[1:]]
                # small multiplicative dodge so groups at the same eps stay visible
                x = eps_all[pts] * 10 ** (0.012 * (g - (len(groups) - 1) / 2))
                y = np.asarray(ds[var].values, dtype=float)[pts]
                lo = np.asarray(ds[f"{var}_lo"].values, dtype=float)[pts]
                hi = np.asarray(ds[f"{var}_hi"].values, dtype=float)[pts]
                # the line joins neighbouring trusted points only: a line into a pool-limited
                # point would read as a physical crossover
                for run in _trusted_runs(limited[pts]):
                    ax.plot(x[run], y[run], ls=style, color="0.35", lw=0.9, zorder=2,
                            gid=f"{var}:{label}:trusted")  # fmt: skip
                ax.errorbar(
                    x,
                    y,
                    yerr=np.vstack([y - lo, hi - y]),
                    fmt="",
                    ls="none",
                    color="0.35",
                    lw=0.9,
                    capsize=3,
                    elinewidth=1.0,
                    zorder=2,
                    gid=f"{var}:{label}",
                    label=label,
                )
                line_handles.setdefault(
                    label,
                    Line2D([], [], color="0.35", lw=0.9, ls=style, marker=marker_of[key[0]],
                           mfc="0.8", mec="k", ms=7, label=label),
                )  # fmt: skip
                for k, i in enumerate(pts):
                    colour = VERDICT_COLOURS.get(verdicts[i], VERDICT_COLOURS["undecided"])
                    ax.plot(
                        x[k],
                        y[k],
                        marker=marker_of[key[0]],
                        ms=7,
                        ls="none",
                        zorder=3,
                        mfc="white" if limited[i] else colour,
                        mec=colour if limited[i] else "k",
                        mew=1.6 if limited[i] else 0.6,
                    )
                ax.rgflow_series.append(
                    {
                        "label": label,
                        "key": dict(zip(group_keys(ds), key, strict=True)),
                        "points": pts,
                        "eps": eps_all[pts],
                        "x": x,
                        "value": y,
                        "lo": lo,
                        "hi": hi,
                    }
                )
                if var == "contraction" and "contraction_predicted" in ds:
                    pred = np.asarray(ds["contraction_predicted"].values, dtype=float)[pts]
                    if np.any(np.isfinite(pred)):
                        ax.plot(
                            x,
                            pred,
                            marker="_",
                            ms=16,
                            mew=2,
                            ls="none",
                            color="black",
                            zorder=4,
                            gid="contraction_predicted",
                        )
            if var == "contraction":
                ax.axhline(1.0, color="0.5", lw=0.8, ls=":")
                ax.axhline(1 / math.sqrt(2), color="0.5", lw=0.8, ls="--")
                ax.text(
                    1.0,
                    1 / math.sqrt(2),
                    " 1/√2",
                    transform=ax.get_yaxis_transform(),
                    va="center",
                    fontsize=7,
                    color="0.3",
                )
                ax.text(
                    1.0,
                    1.0,
                    " 1",
                    transform=ax.get_yaxis_transform(),
                    va="center",
                    fontsize=7,
                    color="0.3",
                )
            else:
                ax.axhline(0.0, color="0.5", lw=0.8, ls=":")
            x_here = eps_all[np.asarray(ds["dim"].values) == dim]
            if x_here.size and np.all(x_here > 0) and x_here.max() / x_here.min() > 3:
                ax.set_xscale("log")
                # matplotlib labels the minor ticks of a short log axis, and they collide
                readable_log_axis(ax.xaxis, "log", *ax.get_xlim())
            ax.set_xlabel("noise amplitude ε")
            ax.set_ylabel(ylabel)
            ax.set_title(f"d = {dim}")
            ax.grid(alpha=0.3)
    shape_handles = list(line_handles.values())
    # pool-limited points are drawn hollow: one legend entry for them (below), not two
    used = [v for v in VERDICT_COLOURS if v in set(verdicts)
            and not (v == "pool-limited" and np.any(limited))]
    verdict_handles = [
        Line2D([], [], marker="o", ls="none", mfc=VERDICT_COLOURS[v], mec="k", ms=7, label=v)
        for v in used
    ]
    extra = [Line2D([], [], marker="_", ls="none", color="k", ms=14, mew=2, label="analytic κ")]
    if np.any(limited):
        extra.append(
            Line2D(
                [],
                [],
                marker="o",
                ls="none",
                mfc="white",
                mec="0.3",
                mew=1.6,
                ms=7,
                label="pool-limited",
            )
        )
    fig.legend(
        handles=shape_handles + verdict_handles + extra,
        loc="outside right center",
        frameon=False,
        title="line: points differing in ε\nfill: verdict",
    )
    if title:
        fig.suptitle(title)
    return fig, grid
