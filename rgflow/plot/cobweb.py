"""Figure 5: cobweb / return map of a scalar (default: chi of the population median) for a
one-parameter family of ensembles, with the fixed points marked.

The families of a scan are :func:`rgflow.results.scan_families`; the fixed point of each
sequence is its :func:`rgflow.results.aitken_limit`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.lines import Line2D

from rgflow.errors import InputError
from rgflow.plot._style import CATEGORY_CYCLE, OKABE_ITO, new_axes, readable_log_axis, styled
from rgflow.results import aitken_limit

CLIP = 1e-12


@styled
def plot_cobweb(
    sequences: Mapping[str, Sequence[float]],
    *,
    ax=None,
    step: int = 1,
    scale: str = "logit",
    quantity: str = "median χ",
    title: str | None = None,
):
    """Return map ``x_{g+step}`` against ``x_g`` with the cobweb staircase of each sequence.

    Parameters
    ----------
    sequences : mapping label -> sequence of x_g (g = 0, 1, ...)
        One entry per member of the one-parameter family.
    step : int
        Generations per map application (2 = one x, y cycle of the alternating schedule).
    scale : {"logit", "log", "linear"}
        Axis scale (logit shows the approach to chi = 0 and chi = 1 alike).

    Fixed points: the diagonal ``x_{g+step} = x_g`` (every constant ensemble is fixed: the
    map's points approach it); each family member's limit (Aitken extrapolation of its last
    terms) is marked with a star on the diagonal.  Each sequence's points carry
    ``gid = "map:<label>"``, its fixed point ``"fixed:<label>"``.
    """
    if not sequences:
        raise InputError("cobweb: no sequences given")
    if step < 1:
        raise InputError(f"step: must be >= 1, got {step}")
    fig, ax = new_axes(ax, figsize=(5.6, 4.8))
    lo, hi = np.inf, -np.inf
    handles = []
    for k, (label, seq) in enumerate(sequences.items()):
        x = np.asarray(seq, dtype=float)
        x = x[np.isfinite(x)]  # points with a shorter generation budget are NaN-padded
        if scale == "logit":
            x = np.clip(x, CLIP, 1 - CLIP)
        colour = CATEGORY_CYCLE[k % len(CATEGORY_CYCLE)]
        if x.size <= step:
            raise InputError(f"cobweb: sequence {label!r} has {x.size} terms, need > {step}")
        xs, ys = x[:-step], x[step:]
        (pts,) = ax.plot(
            xs,
            ys,
            "o",
            ms=4.5,
            color=colour,
            mec="black",
            mew=0.4,
            zorder=3,
            label=str(label),
            gid=f"map:{label}",
        )
        handles.append(pts)
        # cobweb staircase of the first chain: (x0, x0) -> (x0, x1) -> (x1, x1) -> ...
        chain = x[::step]
        cx = np.repeat(chain, 2)[1:-1]
        cy = np.repeat(chain, 2)[2:]
        cx = np.concatenate([[chain[0]], cx])
        cy = np.concatenate([[chain[0]], cy])
        ax.plot(cx[: cy.size], cy, color=colour, lw=0.8, alpha=0.7, zorder=2)
        star = aitken_limit(chain)
        if scale == "logit":
            star = float(np.clip(star, CLIP, 1 - CLIP))
        ax.plot(
            [star],
            [star],
            marker="*",
            ms=12,
            color=colour,
            mec="black",
            mew=0.6,
            ls="none",
            zorder=4,
            gid=f"fixed:{label}",
        )
        lo, hi = min(lo, np.min(x), star), max(hi, np.max(x), star)
    if scale == "logit":
        pad = 0.3
        t = np.log10(np.array([lo, hi]) / (1 - np.array([lo, hi])))
        lim = 1 / (1 + 10 ** -(t + np.array([-pad, pad])))
    elif scale == "log":
        lim = np.array([lo / 1.5, hi * 1.5])
    elif scale == "linear":
        pad = 0.05 * (hi - lo + 1e-12)
        lim = np.array([lo - pad, hi + pad])
    else:
        raise InputError(f"scale: expected 'logit', 'log' or 'linear', got {scale!r}")
    diag = np.geomspace(*lim, 200) if scale != "linear" else np.linspace(*lim, 200)
    ax.plot(diag, diag, color="0.4", lw=1.0, ls="--", zorder=1)
    if scale != "linear":
        ax.set_xscale(scale)
        ax.set_yscale(scale)
    ax.set_xlim(*lim)
    ax.set_ylim(*lim)
    if scale != "linear":  # matplotlib's labels of short log / logit axes collide
        for axis in (ax.xaxis, ax.yaxis):
            readable_log_axis(axis, scale, *lim)
    ax.set_xlabel(f"{quantity} at generation g")
    ax.set_ylabel(f"{quantity} at generation g + {step}")
    handles += [
        Line2D([], [], color="0.4", ls="--", label="diagonal: fixed points (σ → 0)"),
        Line2D(
            [],
            [],
            marker="*",
            ms=10,
            ls="none",
            color=OKABE_ITO["black"],
            mfc="white",
            label="limit (fixed point reached)",
        ),
    ]
    ax.legend(handles=handles, loc="upper left", fontsize=7.5, framealpha=0.85)
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    return fig, ax
