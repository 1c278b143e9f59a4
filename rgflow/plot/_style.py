"""Shared figure conventions: pyplot-free figures, fonts, colour-blind-safe colours.

Figures are created as :class:`matplotlib.figure.Figure` objects without pyplot, so no window
is ever opened, no global figure list grows, and saving renders with Agg (PNG) or the vector
backends (PDF, SVG) whatever the session's interactive backend is.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable

import matplotlib
import numpy as np
from matplotlib.figure import Figure

#: Okabe & Ito (2008) palette for categories (safe for common colour-vision deficiencies).
OKABE_ITO = {
    "black": "#000000",
    "orange": "#E69F00",
    "sky_blue": "#56B4E9",
    "bluish_green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "reddish_purple": "#CC79A7",
}
CATEGORY_CYCLE = [
    OKABE_ITO[k]
    for k in ("blue", "orange", "bluish_green", "vermillion", "reddish_purple", "sky_blue")
]
#: Verdict colours of the scan summary (greyscale-distinct: dark, mid, light, grey hatch).
VERDICT_COLOURS = {
    "stable": OKABE_ITO["bluish_green"],
    "neutral": OKABE_ITO["blue"],
    "unstable": OKABE_ITO["vermillion"],
    "undecided": "#999999",
}
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
#: Sequential colour map for densities and generations (perceptually uniform, greyscale-safe).
SEQUENTIAL = "viridis"

RC = {
    "font.size": 10,
    "axes.labelsize": 10,
    "axes.titlesize": 10,
    "legend.fontsize": 8,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
    "figure.dpi": 100,
    "savefig.dpi": 110,
    "axes.prop_cycle": matplotlib.cycler(color=CATEGORY_CYCLE),
}


def styled(func):
    """Run a plot function under the shared rc settings (fonts, colour cycle)."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with matplotlib.rc_context(RC):
            return func(*args, **kwargs)

    return wrapper


def new_figure(figsize) -> Figure:
    return Figure(figsize=figsize, layout="constrained")


def new_axes(ax=None, figsize=(5.0, 4.0)):
    """Return ``(fig, ax)``: the given axes and its figure, or a new figure with one axes."""
    if ax is not None:
        return ax.figure, ax
    fig = new_figure(figsize)
    return fig, fig.add_subplot()


def new_grid(axes, n: int, ncols: int, panel=(3.0, 3.0), **kwargs):
    """Return ``(fig, axes)`` with at least ``n`` axes (a flat array), reusing ``axes`` if given."""
    if axes is not None:
        flat = np.atleast_1d(np.asarray(axes, dtype=object)).ravel()
        if flat.size < n:
            raise ValueError(f"axes: need {n} axes, got {flat.size}")
        return flat[0].figure, flat
    ncols = max(1, min(ncols, n))
    nrows = -(-n // ncols)
    fig = new_figure((panel[0] * ncols + 0.8, panel[1] * nrows + 0.3))
    flat = fig.subplots(nrows, ncols, squeeze=False, **kwargs).ravel()
    for extra in flat[n:]:
        extra.set_visible(False)
    return fig, flat


def generation_colours(generations: Iterable[int], cmap: str = SEQUENTIAL):
    """One colour per generation from a sequential map (trimmed: no near-white end)."""
    gens = list(generations)
    cm = matplotlib.colormaps[cmap]
    if len(gens) == 1:
        return [cm(0.0)]
    return [cm(0.9 * k / (len(gens) - 1)) for k in range(len(gens))]


def save(fig, path, fmt: str | None = None) -> None:
    """Save with the shared resolution."""
    fig.savefig(path, format=fmt, dpi=RC["savefig.dpi"])
