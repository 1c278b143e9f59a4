"""Shared figure conventions: pyplot-free figures, fonts, colour-blind-safe colours.

Figures are created as :class:`matplotlib.figure.Figure` objects without pyplot, so no window
is ever opened, no global figure list grows, and saving renders with Agg (PNG) or the vector
backends (PDF, SVG) whatever the session's interactive backend is.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

from rgflow.errors import InputError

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
    "transient": OKABE_ITO["yellow"],
    "pool-limited": "#999999",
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
            raise InputError(f"axes: need {n} axes, got {flat.size}")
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
    """Save with the shared resolution (PNG at zlib level 3: smaller than the default 6 on
    these figures, and a sixth of a scan's figure time less)."""
    png = (fmt or str(path).rsplit(".", 1)[-1]).lower() == "png"
    extra = {"pil_kwargs": {"compress_level": 3}} if png else {}
    fig.savefig(path, format=fmt, dpi=RC["savefig.dpi"], **extra)


def tick_label(x: float, _pos=None) -> str:
    """Short tick label: a plain number (``0.02``, ``0.999``) in [1e-3, 1e4), else mathtext
    ``2×10⁻⁴``; numbers within 1e-3 of 1 (logit axes) as ``1 − 10⁻⁵``."""
    if not np.isfinite(x) or x <= 0:
        return "0" if x == 0 else ""
    if 0.5 < x < 1 and 1 - x < 1e-3:
        return f"$1 - {_power_label(1 - x)[1:-1]}$"
    if 1e-3 <= x < 1e4:
        return f"{x:.6g}"
    return _power_label(x)


def _power_label(x: float) -> str:
    exponent = math.floor(math.log10(x) + 1e-9)
    mantissa = round(x / 10.0**exponent)
    if mantissa == 10:  # x just below a decade by rounding
        mantissa, exponent = 1, exponent + 1
    if mantissa == 1:
        return f"$10^{{{exponent}}}$"
    return f"${mantissa}\\times10^{{{exponent}}}$"


def _scaled(v: np.ndarray, scale: str) -> np.ndarray:
    return np.log10(v / (1 - v)) if scale == "logit" else np.log10(v)


def spaced_ticks(lo: float, hi: float, scale: str, max_labels: int = 6) -> list[float]:
    """Major tick values on a ``"log"`` or ``"logit"`` axis over ``[lo, hi]`` whose labels do not
    run into each other: 1, 2, 5 times the decades (and, on logit axes, 1/2 and one minus them),
    decades first, each kept only if it lies at least ``1 / max_labels`` of the axis from every
    kept one."""
    cands = [m * 10.0**k for k in range(-16, 17) for m in (1, 5, 2)]
    if scale == "logit":
        small = [v for v in cands if v < 0.5]
        cands = [0.5, *small, *(1 - v for v in small)]
    cands = [v for v in cands if lo <= v <= hi and (scale != "logit" or 0 < v < 1)]
    if not cands:
        return []
    span = float(np.diff(_scaled(np.array([lo, hi]), scale))[0])
    gap = span / max_labels
    kept: list[float] = []
    # decades (and 1/2) before the 5s and 2s: the coarse labels survive a crowded axis
    order = sorted(cands, key=lambda v: _mantissa_rank(v))
    for v in order:
        t = float(_scaled(np.array([v]), scale)[0])
        if all(abs(t - float(_scaled(np.array([w]), scale)[0])) >= gap for w in kept):
            kept.append(v)
    return sorted(kept)


def _mantissa_rank(v: float) -> int:
    if v == 0.5:
        return 0
    x = min(v, 1 - v) if v > 0.5 else v
    mantissa = round(x / 10.0 ** math.floor(math.log10(x) + 1e-9))
    return {1: 0, 10: 0, 5: 1, 2: 2}.get(mantissa, 3)


def readable_log_axis(axis, scale: str, lo: float, hi: float, max_labels: int = 6) -> None:
    """Set spaced major ticks (:func:`spaced_ticks`) with :func:`tick_label` labels and unlabelled
    minor ticks on a log or logit ``axis`` (an ``XAxis`` / ``YAxis``) over ``[lo, hi]``.

    Matplotlib's own locators label 2, 3, 4, ... times a decade on short log axes and every
    0.5 x 10^k on short logit axes; those labels collide.
    """
    ticks = spaced_ticks(lo, hi, scale, max_labels)
    if len(ticks) < 2:  # too short for two nice values: keep matplotlib's ticks
        return
    axis.set_major_locator(FixedLocator(ticks))
    axis.set_major_formatter(FuncFormatter(tick_label))
    axis.set_minor_formatter(NullFormatter())


def generations_text(generations) -> str:
    """Generations in words (what a figure says it draws): consecutive runs as ``0-12``, the
    rest listed (``0-12, 22, 32, 42``)."""
    gens = sorted(int(g) for g in generations)
    parts, start = [], gens[0]
    for prev, g in zip(gens, gens[1:] + [None], strict=True):
        if g is None or g != prev + 1:
            parts.append(f"{start}" if start == prev else f"{start}-{prev}")
            start = g
    return ", ".join(parts)
