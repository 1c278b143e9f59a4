"""Figure 1: the d = 2 constraint plane with populations drawn as densities."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from rgflow.errors import InputError
from rgflow.moments import as_history
from rgflow.plot import projection as pj
from rgflow.plot._style import (
    OKABE_ITO,
    SEQUENTIAL,
    generation_colours,
    generations_text,
    new_axes,
    new_grid,
    styled,
)

#: chi values of the thin guide circles.
CHI_GUIDES = (0.9, 0.1)


@dataclass
class PlaneDensity:
    """The histogram drawn on one panel (also attached as ``ax.rgflow_density``).

    ``kind == "polar"``: equal-area rings ``edges[0]`` (radius) x sectors ``edges[1]`` (angle
    ``2 theta``) over the whole disk.  ``kind == "cartesian"``: square bins ``edges[0]`` (x) x
    ``edges[1]`` (y) over a zoom window.  ``area[i, j]`` is the part of bin ``(i, j)`` inside the
    disk; ``density = counts / (n * area / pi)`` is the density relative to the uniform
    (rotation-invariant) distribution of constraints, so ``sum(density * area) / pi * n``
    equals ``counts.sum() = n - n_outside`` (members outside a zoom window are not drawn).
    """

    generation: int
    kind: str
    counts: np.ndarray
    edges: tuple[np.ndarray, np.ndarray]
    area: np.ndarray
    n: int
    n_outside: int = 0

    @property
    def density(self) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            out = self.counts / (self.n * self.area / math.pi)
        return np.where(self.area > 0, out, 0.0)

    def corners(self) -> tuple[np.ndarray, np.ndarray]:
        """Cartesian corner coordinates of the bins (for ``pcolormesh``)."""
        a, b = np.meshgrid(self.edges[0], self.edges[1], indexing="ij")
        if self.kind == "polar":
            return a * np.cos(b), a * np.sin(b)
        return a, b


def _disk_area(x_edges: np.ndarray, y_edges: np.ndarray, sub: int = 8) -> np.ndarray:
    """Area of each rectangular bin inside the unit disk (sub-sampled midpoint rule)."""
    fx = (np.arange(sub) + 0.5) / sub
    xs = x_edges[:-1, None] + np.diff(x_edges)[:, None] * fx[None, :]
    ys = y_edges[:-1, None] + np.diff(y_edges)[:, None] * fx[None, :]
    inside = (xs[:, None, :, None] ** 2 + ys[None, :, None, :] ** 2) <= 1.0
    cell = np.diff(x_edges)[:, None] * np.diff(y_edges)[None, :]
    return inside.mean(axis=(2, 3)) * cell


#: Sub-samples per side of a zoom bin when its area inside the disk is measured.
RIM_SUBSAMPLES = 8
#: Largest half-width of a zoom window (disk units): a wider one draws the whole disk.
MAX_HALF_WIDTH = 0.45
#: Radius (disk units) around the densest part of a population that is taken as its main
#: cluster when the population as a whole is too spread for a zoom.
CLUSTER_RADIUS = 0.25
#: A zoom onto the main cluster is used only if it holds at least this fraction of members.
MIN_CLUSTER_FRACTION = 0.25


def _quantile_window(x, y, coverage: float, margin: float):
    tail = (1.0 - coverage) / 2
    lo = np.array([np.quantile(x, tail), np.quantile(y, tail)])
    hi = np.array([np.quantile(x, 1 - tail), np.quantile(y, 1 - tail)])
    centre = (lo + hi) / 2
    half = max(float(np.max(hi - lo)) / 2 * (1 + margin), 0.02)
    if half > MAX_HALF_WIDTH:
        return None
    return (centre[0] - half, centre[0] + half, centre[1] - half, centre[1] + half)


def auto_window(populations, coverage: float = 0.995, margin: float = 0.15):
    """Square zoom window ``(x0, x1, y0, y1)`` chosen from the members' quantiles, or ``None``
    (draw the whole disk).

    The window holds the central ``coverage`` of every population (per coordinate) when that
    is much smaller than the disk.  Otherwise, if the members gather in a cluster (within
    ``CLUSTER_RADIUS`` of the densest cell of a coarse grid) holding at least
    ``MIN_CLUSTER_FRACTION`` of them, the window holds the central ``coverage`` of that
    cluster: a population split into distant clusters (e.g. the two antipodal rim points of
    one FPA constraint, which the disk draws apart) is zoomed on its largest one instead of
    drawn as specks on the whole disk.  The members left outside are counted
    (:attr:`PlaneDensity.n_outside`) and their share stated on the panel."""
    points = [pj.to_disk(rows) for rows in populations]
    x = np.concatenate([p[0] for p in points])
    y = np.concatenate([p[1] for p in points])
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size == 0:
        return None
    whole = _quantile_window(x, y, coverage, margin)
    if whole is not None:
        return whole
    counts, xe, ye = np.histogram2d(x, y, bins=16, range=[[-1.0, 1.0], [-1.0, 1.0]])
    i, j = np.unravel_index(int(np.argmax(counts)), counts.shape)
    cell = (x >= xe[i]) & (x <= xe[i + 1]) & (y >= ye[j]) & (y <= ye[j + 1])
    cx, cy = float(np.median(x[cell])), float(np.median(y[cell]))
    near = np.hypot(x - cx, y - cy) <= CLUSTER_RADIUS
    if np.mean(near) < MIN_CLUSTER_FRACTION:
        return None
    return _quantile_window(x[near], y[near], coverage, margin)


def draw_plane_frame(ax, labels: bool = True) -> dict:
    """Draw the landmarks of RP^2 in the disk; returns the artists by name.

    The FPA circle (``chi = 0``) is the rim, the pressureless point the centre, the parabolic
    circle ``det q = 0`` (``chi = 1/2``) separates elliptic (inside) from hyperbolic.
    """
    t = np.linspace(0.0, 2 * math.pi, 361)
    artists = {}
    r_fpa = float(pj.radius_of_chi(0.0))
    (artists["fpa"],) = ax.plot(
        r_fpa * np.cos(t), r_fpa * np.sin(t), color="black", lw=1.6, label="FPA set, χ = 0"
    )
    r_par = pj.PARABOLIC_RADIUS
    (artists["parabolic"],) = ax.plot(
        r_par * np.cos(t),
        r_par * np.sin(t),
        color=OKABE_ITO["vermillion"],
        lw=1.3,
        ls="--",
        label="det q = 0 (χ = 1/2)",
    )
    for chi in CHI_GUIDES:
        r = float(pj.radius_of_chi(chi))
        ax.plot(r * np.cos(t), r * np.sin(t), color="0.6", lw=0.5, ls=":")
        if labels:
            ax.text(
                r * math.cos(-2.45),
                r * math.sin(-2.45),
                f"χ={chi:g}",
                fontsize=6.5,
                color="0.25",
                ha="center",
                va="center",
                bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 0.5},
            )
    (artists["pressureless"],) = ax.plot(
        [0.0],
        [0.0],
        marker="*",
        ms=11,
        ls="none",
        mfc="none",  # hollow: a population gathered at the centre stays visible through it
        mec=OKABE_ITO["orange"],
        mew=1.4,
        zorder=4,
        label="pressureless, q ∝ I",
    )
    # principal-axis angle on the rim: theta = phi / 2
    for theta_deg in (0, 45, 90, 135):
        phi = math.radians(2 * theta_deg)
        ax.plot(
            [0.97 * math.cos(phi), math.cos(phi)],
            [0.97 * math.sin(phi), math.sin(phi)],
            color="black",
            lw=0.8,
        )
        if labels:  # anchored on the side away from the disk: centred labels cut the rim
            c, s = round(math.cos(phi)), round(math.sin(phi))
            ax.text(
                1.04 * c,
                1.04 * s,
                f"θ={theta_deg}°",
                fontsize=7,
                ha={1: "left", -1: "right"}.get(c, "center"),
                va={1: "bottom", -1: "top"}.get(s, "center"),
            )
    if labels:
        box = {"fc": "white", "ec": "none", "alpha": 0.7, "pad": 0.5}
        ax.text(0.0, -0.3, "elliptic", fontsize=7, ha="center", color="black", bbox=box)
        ax.text(0.0, -0.78, "hyperbolic", fontsize=7, ha="center", color="black", bbox=box)
    ax.set_aspect("equal")
    ax.set_xlim(-1.22, 1.22)
    ax.set_ylim(-1.22, 1.22)
    ax.set_xticks([])
    ax.set_yticks([])
    for side in ax.spines.values():
        side.set_visible(False)
    ax.set_xlabel("radius √(1 − √χ),  angle 2θ")
    return artists


def plane_density(
    rows,
    generation: int = 0,
    n_radial: int = 20,
    n_angular: int = 48,
    window=None,
    n_bins: int = 48,
) -> PlaneDensity:
    """Histogram of a d = 2 population: equal-area polar bins over the whole disk, or
    ``n_bins`` x ``n_bins`` square bins over a zoom ``window = (x0, x1, y0, y1)``."""
    if window is None:
        counts = pj.disk_histogram(rows, n_radial, n_angular)
        r_edges, phi_edges = pj.polar_edges(n_radial, n_angular)
        area = np.full(counts.shape, math.pi / counts.size)
        return PlaneDensity(
            int(generation), "polar", counts, (r_edges, phi_edges), area, int(counts.sum())
        )
    x, y = pj.to_disk(rows)
    x_edges = np.linspace(window[0], window[1], n_bins + 1)
    y_edges = np.linspace(window[2], window[3], n_bins + 1)
    inside = (x >= x_edges[0]) & (x <= x_edges[-1]) & (y >= y_edges[0]) & (y <= y_edges[-1])
    counts = np.histogram2d(x[inside], y[inside], bins=(x_edges, y_edges))[0].astype(np.int64)
    area = _disk_area(x_edges, y_edges, RIM_SUBSAMPLES)
    # a bin the rim cuts so thinly that no sub-sample point is inside the disk, yet holding
    # members (a population on the FPA set, chi = 0, sits on the rim): less than one sub-cell
    cell = np.diff(x_edges)[:, None] * np.diff(y_edges)[None, :]
    area = np.where((area == 0) & (counts > 0), cell / (2 * RIM_SUBSAMPLES**2), area)
    return PlaneDensity(
        int(generation),
        "cartesian",
        counts,
        (x_edges, y_edges),
        area,
        int(x.size),
        int(np.count_nonzero(~inside)),
    )


def _draw_density(ax, dens: PlaneDensity, norm, cmap):
    xc, yc = dens.corners()
    values = np.ma.masked_equal(dens.density, 0.0)
    return ax.pcolormesh(xc, yc, values, norm=norm, cmap=cmap, shading="flat", rasterized=True)


def _zoom_guides(ax, window) -> None:
    """Circles of constant chi that cross a zoom window, labelled."""
    t = np.linspace(0.0, 2 * math.pi, 721)
    corners = np.array(
        [
            [window[0], window[2]],
            [window[0], window[3]],
            [window[1], window[2]],
            [window[1], window[3]],
        ]
    )
    r_far = float(np.max(np.hypot(corners[:, 0], corners[:, 1])))
    cx = min(max(0.0, window[0]), window[1])
    cy = min(max(0.0, window[2]), window[3])
    r_near = math.hypot(cx, cy)
    levels = [1 - 10.0**-k for k in range(1, 9)] + [10.0**-k for k in range(1, 9)]
    width = window[1] - window[0]
    shown = [c for c in levels if max(r_near, 0.12 * width) < float(pj.radius_of_chi(c)) < r_far]
    placed: list[tuple[float, float]] = []  # label anchors: a label is ~0.15 widths long
    for chi in shown[:4]:
        r = float(pj.radius_of_chi(chi))
        ax.plot(r * np.cos(t), r * np.sin(t), color="0.45", lw=0.6, ls=":")
        # label where the circle crosses the window, nearest the window's lower-left corner
        pts = np.stack([r * np.cos(t), r * np.sin(t)], axis=1)
        ok = (
            (pts[:, 0] > window[0])
            & (pts[:, 0] < window[1])
            & (pts[:, 1] > window[2])
            & (pts[:, 1] < window[3])
        )
        if np.any(ok):
            k = np.flatnonzero(ok)[np.argmin(pts[ok, 1] - 0.3 * pts[ok, 0])]
            text = f"1−χ={1 - chi:.0e}" if chi > 0.5 else f"χ={chi:.0e}"
            # on the window's edge the text grows into the window (else it is cut by the frame
            # or runs into the next panel); below a circle inside the window it hangs under it,
            # shifted inwards near a side (a label is about 0.15 window widths long)
            x, y = pts[k]
            if any(abs(x - px) < 0.3 * width and abs(y - py) < 0.06 * width for px, py in placed):
                continue  # it would print over a neighbour's label: the circle stays unlabelled
            placed.append((x, y))
            edge = 0.02 * width
            if min(x - window[0], window[1] - x, y - window[2], window[3] - y) < edge:
                ha = "right" if x > (window[0] + window[1]) / 2 else "left"
                va = "top" if y > (window[2] + window[3]) / 2 else "bottom"
            else:
                ha = "center"
                if window[1] - x < 0.1 * width:
                    ha = "right"
                elif x - window[0] < 0.1 * width:
                    ha = "left"
                va = "bottom" if y - window[2] < 0.06 * width else "top"
            ax.text(
                x,
                y,
                text,
                fontsize=6.5,
                color="0.2",
                ha=ha,
                va=va,
                bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 0.3},
            )


@styled
def plot_constraint_plane(
    populations,
    generations: Sequence[int] | None = None,
    *,
    axes=None,
    style: str = "density",
    window="auto",
    n_radial: int = 20,
    n_angular: int = 48,
    n_bins: int = 48,
    cmap: str = SEQUENTIAL,
    title: str | None = None,
    max_points: int = 1500,
    population_n: int | Mapping[int, int] | None = None,
    trusted: int | None = None,
):
    """Populations of d = 2 constraints on the constraint plane (RP^2 as an equal-area disk).

    Parameters
    ----------
    populations : mapping generation -> rows, or sequence of rows
        Canonical d = 2 Mandel rows ``(N, 1, 3)`` (or ``(N, 3)``) per generation, e.g. from
        :func:`rgflow.pool.history.population_history` or a scan file's ``sample_rows``.
    generations : sequence of int, optional
        Generations to draw (default: up to four, spread over the available ones).
    axes : matplotlib axes, optional
        ``style="density"``: one axes per generation (small multiples); ``"scatter"``: one
        axes, members coloured by generation.
    style : {"density", "scatter"}
        Density: colour = density relative to the uniform distribution on RP^2 (log scale).
        Scatter: up to ``max_points`` members per generation.
    window : "auto", None or (x0, x1, y0, y1)
        Zoom window in disk coordinates.  ``"auto"``: per panel, a square around 99.5 % of
        that generation's members when it is much smaller than the disk (square bins, circles
        of constant chi labelled), else the whole disk with equal-area polar bins (``None``).
        A given window is shared by all panels.  A zoomed panel states in its x label the
        percentage of the drawn members outside its frame.
    population_n : int or mapping generation -> int, optional
        Size of the population the rows are a sample of (a scan keeps a stride sample of at
        most ``--sample-size`` members, default 1024, of a population of ``N``).  Panel titles
        then read ``sample of M of N = ...``; without it they give the number of members
        drawn, ``M members``.
    trusted : int, optional
        Last trusted generation (a scan's ``trusted_generations``): panels of later
        generations are marked past the trusted horizon (title, dashed grey frame, gid
        ``past-horizon``), as the cobweb draws such map points hollow.

    A zoomed panel has ticks in disk coordinates (its scale; the labelled circles of constant
    chi give the physical one); the pressureless star is hollow, so that a population gathered
    at the centre is never hidden under it; the legend names only the landmarks inside a
    frame; the figure says which generations it draws of those available.

    Returns
    -------
    (fig, axes)
        ``axes`` is an array of panels (density) or one axes (scatter).  Each density panel
        carries its :class:`PlaneDensity` as ``ax.rgflow_density``.
    """
    history = as_history(populations)
    if any(rows.shape[-1] != 3 for rows in history.values()):
        raise InputError("populations: the constraint plane needs d = 2 constraints")
    available = sorted(history)
    if generations is None:
        k = min(4, len(available))
        idx = np.unique(np.round(np.linspace(0, len(available) - 1, k)).astype(int))
        generations = [available[i] for i in idx]
    missing = [g for g in generations if g not in history]
    if missing:
        raise InputError(f"generations: {missing} not available (have {available})")
    if style == "scatter":
        fig, ax = new_axes(axes, figsize=(5.2, 4.6))
        frame = draw_plane_frame(ax)
        handles = [frame["fpa"], frame["parabolic"], frame["pressureless"]]
        colours = generation_colours(generations, cmap)
        for gen, col in zip(generations, colours, strict=True):
            x, y = pj.to_disk(history[gen])
            step = max(1, x.size // max_points)
            ax.scatter(x[::step], y[::step], s=3, color=col, alpha=0.6, lw=0, rasterized=True)
            handles.append(
                Line2D([], [], marker="o", ls="none", color=col, label=f"generation {gen}")
            )
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
        if title:
            ax.set_title(title)
        return fig, ax
    if style != "density":
        raise InputError(f"style: expected 'density' or 'scatter', got {style!r}")
    fig, flat = new_grid(axes, len(generations), ncols=4, panel=(3.0, 3.05))
    if isinstance(window, str):
        if window != "auto":
            raise InputError(f"window: expected 'auto', None or (x0, x1, y0, y1), got {window!r}")
        windows = {g: auto_window([history[g]]) for g in generations}
    else:
        windows = dict.fromkeys(generations, window)
    dens = {
        g: plane_density(history[g], g, n_radial, n_angular, windows[g], n_bins)
        for g in generations
    }
    positive = [d.density[d.density > 0] for d in dens.values()]
    positive = [v for v in positive if v.size]
    if positive:
        peak = max(float(v.max()) for v in positive)
        floor = min(float(v.min()) for v in positive)
        norm = LogNorm(vmin=max(floor, peak * 1e-4), vmax=peak)
    else:  # no member inside any frame (a given window): empty panels, stated below
        norm = LogNorm(vmin=1e-2, vmax=1.0)
    mesh = None
    visible: dict[str, Line2D] = {}  # landmarks inside some panel's frame (for the legend)
    for ax, gen in zip(flat, generations, strict=False):
        mesh = _draw_density(ax, dens[gen], norm, cmap)
        window = windows[gen]
        artists = draw_plane_frame(ax, labels=ax is flat[0] and window is None)
        ax.rgflow_density = dens[gen]
        past = trusted is not None and gen > trusted
        ax.set_title(f"generation {gen}" + (" (past the trusted horizon)" if past else "")
                     + f"\n{_size_text(dens[gen].n, gen, population_n)}",
                     color="0.35" if past else "black")
        for name, artist in artists.items():
            if name in LANDMARK_RADII and _in_frame(LANDMARK_RADII[name], window):
                visible.setdefault(name, artist)
        if window is not None:
            ax.set_xlim(window[0], window[1])
            ax.set_ylim(window[2], window[3])
            _zoom_guides(ax, window)
            for side in ax.spines.values():
                side.set_visible(True)
                side.set_color("0.5")
            # the zoomed panel's scale: ticks in disk coordinates
            for axis in (ax.xaxis, ax.yaxis):
                axis.set_major_locator(MaxNLocator(3))
            ax.tick_params(labelsize=6, length=2.5, pad=1.5, colors="0.3")
            outside = dens[gen].n_outside
            ax.set_xlabel(
                f"zoom ×{2 / (window[1] - window[0]):.0f}: {_percent(outside, dens[gen].n)} "
                f"of the\n{dens[gen].n} drawn are outside the frame"
            )
        if past:
            for side in ax.spines.values():
                side.set_visible(True)
                side.set_color("0.45")
                side.set_linestyle("--")
                side.set_gid("past-horizon")
    order = ("fpa", "parabolic", "pressureless")
    handles = [visible[name] for name in order if name in visible]
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncols=3, frameon=False)
    drawn = ", ".join(str(g) for g in generations)
    note = f"generations drawn: {drawn} (of {generations_text(available)} available)"
    if trusted is not None:
        note += f"; trusted up to generation {trusted}"

    cbar = fig.colorbar(mesh, ax=list(flat[: len(generations)]), shrink=0.85)
    cbar.set_label("density / uniform on RP²")
    heading = fig.suptitle(f"{title}\n{note}" if title else note, fontsize=9)
    heading.set_gid("generations-drawn")
    return fig, flat[: len(generations)]


#: Radii of the landmarks in the disk (the FPA rim, the parabolic circle, the centre).
LANDMARK_RADII = {"fpa": float(pj.radius_of_chi(0.0)), "parabolic": pj.PARABOLIC_RADIUS,
                  "pressureless": 0.0}


def _in_frame(radius: float, window) -> bool:
    """Whether the circle of ``radius`` about the centre (the centre itself for 0) passes
    through a zoom ``window`` (always on a whole-disk panel, ``window=None``)."""
    if window is None:
        return True
    x0, x1, y0, y1 = window
    near = math.hypot(min(max(0.0, x0), x1), min(max(0.0, y0), y1))
    far = max(math.hypot(x, y) for x in (x0, x1) for y in (y0, y1))
    return near <= radius <= far


def _size_text(drawn: int, generation: int, population_n) -> str:
    """``"sample of M of N = ..."`` (the population's size, when known) or ``"M members"``."""
    total = population_n.get(generation) if isinstance(population_n, Mapping) else population_n
    if total is None:
        return f"{drawn} members"
    if int(total) == drawn:
        return f"all N = {drawn} members"
    return f"sample of {drawn} of N = {int(total)}"


def _percent(part: int, whole: int) -> str:
    """A percentage that is never rounded to 0 or 100 when it is not."""
    if part == 0 or whole == 0:
        return "0 %"
    value = 100 * part / whole
    if value < 0.1:
        return "< 0.1 %"
    if part < whole and value > 99.9:
        return "> 99.9 %"
    return f"{value:.1f} %"


def densities(axes) -> Mapping[int, PlaneDensity]:
    """The densities drawn on the panels returned by :func:`plot_constraint_plane`."""
    return {ax.rgflow_density.generation: ax.rgflow_density for ax in np.ravel(axes)}
