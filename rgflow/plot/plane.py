"""Figure 1: the d = 2 constraint plane with populations drawn as densities."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.lines import Line2D

from rgflow.plot import projection as pj
from rgflow.plot._style import OKABE_ITO, SEQUENTIAL, generation_colours, new_axes, new_grid, styled
from rgflow.plot.data import as_history

#: chi values of the thin guide circles.
CHI_GUIDES = (0.9, 0.1)


@dataclass
class PlaneDensity:
    """The equal-area histogram drawn on one panel (also attached as ``ax.rgflow_density``).

    ``counts[i, j]`` members fall in ring ``r_edges[i:i+2]`` and sector ``phi_edges[j:j+2]``;
    every bin has area ``pi / counts.size``, so ``density = counts * counts.size / n`` is the
    density relative to the uniform (rotation-invariant) distribution of constraints.
    """

    generation: int
    counts: np.ndarray
    r_edges: np.ndarray
    phi_edges: np.ndarray
    n: int

    @property
    def density(self) -> np.ndarray:
        return self.counts * self.counts.size / self.n

    @property
    def bin_area(self) -> float:
        return math.pi / self.counts.size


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
        mfc=OKABE_ITO["orange"],
        mec="black",
        mew=0.6,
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
        if labels:
            ax.text(
                1.1 * math.cos(phi),
                1.1 * math.sin(phi),
                f"θ={theta_deg}°",
                fontsize=7,
                ha="center",
                va="center",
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


def plane_density(rows, generation: int = 0, n_radial: int = 20, n_angular: int = 48):
    """The :class:`PlaneDensity` of a d = 2 population (equal-area polar histogram)."""
    counts = pj.disk_histogram(rows, n_radial, n_angular)
    r_edges, phi_edges = pj.polar_edges(n_radial, n_angular)
    return PlaneDensity(int(generation), counts, r_edges, phi_edges, int(counts.sum()))


def _draw_density(ax, dens: PlaneDensity, norm, cmap):
    rr, pp = np.meshgrid(dens.r_edges, dens.phi_edges, indexing="ij")
    values = np.ma.masked_equal(dens.density, 0.0)
    mesh = ax.pcolormesh(
        rr * np.cos(pp),
        rr * np.sin(pp),
        values,
        norm=norm,
        cmap=cmap,
        shading="flat",
        rasterized=True,
    )
    return mesh


@styled
def plot_constraint_plane(
    populations,
    generations: Sequence[int] | None = None,
    *,
    axes=None,
    style: str = "density",
    n_radial: int = 20,
    n_angular: int = 48,
    cmap: str = SEQUENTIAL,
    title: str | None = None,
    max_points: int = 1500,
):
    """Populations of d = 2 constraints on the constraint plane (RP^2 as an equal-area disk).

    Parameters
    ----------
    populations : mapping generation -> rows, or sequence of rows
        Canonical d = 2 Mandel rows ``(N, 1, 3)`` (or ``(N, 3)``) per generation, e.g. from
        :func:`rgflow.plot.data.population_history` or a scan file's ``sample_rows``.
    generations : sequence of int, optional
        Generations to draw (default: up to four, spread over the available ones).
    axes : matplotlib axes, optional
        ``style="density"``: one axes per generation (small multiples); ``"scatter"``: one
        axes, members coloured by generation.
    style : {"density", "scatter"}
        Density: equal-area polar histogram, colour = density relative to the uniform
        distribution (log scale).  Scatter: up to ``max_points`` members per generation.

    Returns
    -------
    (fig, axes)
        ``axes`` is an array of panels (density) or one axes (scatter).  Each density panel
        carries its :class:`PlaneDensity` as ``ax.rgflow_density``.
    """
    history = as_history(populations)
    if any(rows.shape[-1] != 3 for rows in history.values()):
        raise ValueError("populations: the constraint plane needs d = 2 constraints")
    available = sorted(history)
    if generations is None:
        k = min(4, len(available))
        idx = np.unique(np.round(np.linspace(0, len(available) - 1, k)).astype(int))
        generations = [available[i] for i in idx]
    missing = [g for g in generations if g not in history]
    if missing:
        raise ValueError(f"generations: {missing} not available (have {available})")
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
        raise ValueError(f"style: expected 'density' or 'scatter', got {style!r}")
    fig, flat = new_grid(axes, len(generations), ncols=4, panel=(3.0, 3.05))
    dens = {g: plane_density(history[g], g, n_radial, n_angular) for g in generations}
    peak = max(float(d.density.max()) for d in dens.values())
    floor = min(float(d.density[d.density > 0].min()) for d in dens.values())
    norm = LogNorm(vmin=max(floor, peak * 1e-4), vmax=peak)
    mesh = None
    for ax, gen in zip(flat, generations, strict=False):
        mesh = _draw_density(ax, dens[gen], norm, cmap)
        artists = draw_plane_frame(ax, labels=ax is flat[0])
        ax.rgflow_density = dens[gen]
        ax.set_title(f"generation {gen}  (N = {dens[gen].n})")
    handles = [artists["fpa"], artists["parabolic"], artists["pressureless"]]
    fig.legend(handles=handles, loc="outside lower center", ncols=3, frameon=False)
    cbar = fig.colorbar(mesh, ax=list(flat[: len(generations)]), shrink=0.85)
    cbar.set_label("density / uniform on RP²")
    if title:
        fig.suptitle(title)
    return fig, flat[: len(generations)]


def densities(axes) -> Mapping[int, PlaneDensity]:
    """The densities drawn on the panels returned by :func:`plot_constraint_plane`."""
    return {ax.rgflow_density.generation: ax.rgflow_density for ax in np.ravel(axes)}
