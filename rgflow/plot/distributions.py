"""Figure 3: distributions of chi (and in d = 2 the principal-axis angle and the hyperbolic
fraction) against generation, as column-normalised heat maps on tail-revealing axes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.ticker import NullLocator

from rgflow.moments import as_history, chi_of
from rgflow.plot import projection as pj
from rgflow.plot._style import OKABE_ITO, SEQUENTIAL, generations_text, new_grid, styled

#: chi is clipped into [CHI_FLOOR, 1 - CHI_FLOOR] for the logit axis (counts are kept).
CHI_FLOOR = 1e-12
QUANTILE_STYLES = {0.5: "-", 0.1: "--", 0.9: "--", 0.01: ":", 0.99: ":"}
QUANTILE_LABELS = {0.5: "median", 0.1: "10 / 90 %", 0.01: "1 / 99 %"}


def _span(values) -> str:
    lo, hi = int(min(values)), int(max(values))
    return f"{lo}" if lo == hi else f"{lo}-{hi}"


def _sample_text(hist: GenerationHistogram, stats) -> str:
    """What the heat maps count: ``"sample of M of N = ..."`` when the statistics give the
    population's size (``n_members``), else ``"M members"``."""
    drawn = _span(hist.sizes)
    if stats is None or "n_members" not in stats:
        return f"{drawn} members per generation"
    counts = np.asarray(stats["n_members"].values, dtype=float)
    gens = np.asarray(stats["generation"].values, dtype=int)
    shown = counts[np.isin(gens, hist.generations) & np.isfinite(counts)]
    if shown.size == 0:
        return f"{drawn} members per generation"
    total = _span(shown)
    if total == drawn:
        return f"all N = {total} members"
    return f"sample of {drawn} of N = {total}"


@dataclass
class GenerationHistogram:
    """Counts ``(n_bins, n_generations)`` of one observable (attached as ``ax.rgflow_histogram``).

    Column ``k`` holds the members of generation ``generations[k]`` in the bins ``edges``; it
    sums to that generation's sample size ``sizes[k]``.  The colour is ``counts / sizes``.
    """

    name: str
    generations: np.ndarray
    edges: np.ndarray
    counts: np.ndarray
    sizes: np.ndarray

    @property
    def fraction(self) -> np.ndarray:
        return self.counts / self.sizes[None, :]


def _histogram(name, values_by_gen: dict[int, np.ndarray], edges) -> GenerationHistogram:
    gens = np.array(sorted(values_by_gen))
    counts = np.zeros((edges.size - 1, gens.size), dtype=np.int64)
    sizes = np.zeros(gens.size, dtype=np.int64)
    for k, g in enumerate(gens):
        v = np.clip(values_by_gen[g], edges[0], edges[-1])
        counts[:, k] = np.histogram(v, bins=edges)[0]
        sizes[k] = v.size
    return GenerationHistogram(name, gens, edges, counts, sizes)


def _logit(p):
    return np.log10(p / (1.0 - p))


def chi_edges(values: np.ndarray, n_bins: int = 60) -> np.ndarray:
    """Bin edges uniform in logit(chi) covering all finite values (clipped to the floor)."""
    v = np.clip(values[np.isfinite(values)], CHI_FLOOR, 1.0 - CHI_FLOOR)
    lo, hi = _logit(v.min()), _logit(v.max())
    pad = max(0.25, 0.03 * (hi - lo))
    lo, hi = max(lo - pad, _logit(CHI_FLOOR)), min(hi + pad, _logit(1.0 - CHI_FLOOR))
    t = np.linspace(lo, hi, n_bins + 1)
    return 1.0 / (1.0 + 10.0 ** (-t))


def _heatmap(ax, hist: GenerationHistogram, cmap, norm):
    # one column per generation, blank where no sample was kept (a scan keeps every
    # generation up to 12, then every 10th): a sampled column is never stretched over others
    gens = np.arange(hist.generations[0], hist.generations[-1] + 1)
    x_edges = np.concatenate([gens - 0.5, [gens[-1] + 0.5]])
    full = np.zeros((hist.counts.shape[0], gens.size))
    full[:, hist.generations - gens[0]] = hist.fraction
    frac = np.ma.masked_equal(full, 0.0)
    mesh = ax.pcolormesh(x_edges, hist.edges, frac, cmap=cmap, norm=norm, rasterized=True)
    ax.set_facecolor("white")
    ax.rgflow_histogram = hist
    return mesh


@styled
def plot_distributions(
    populations,
    stats=None,
    *,
    axes=None,
    n_bins: int = 60,
    cmap: str = SEQUENTIAL,
    title: str | None = None,
    trusted: int | None = None,
):
    """Heat maps over generations of chi (logit axis) and, in d = 2, theta and det q < 0.

    Parameters
    ----------
    populations : mapping generation -> rows, or sequence of rows
        Canonical Mandel rows per generation (d = 2 ``(N, 1, 3)`` or d = 3 ``(N, 3, 6)``).
    stats : xarray.Dataset, optional
        Per-generation statistics (``run_pool(...).stats`` or
        :func:`rgflow.results.point_stats`): its chi quantiles and hyperbolic fraction (of the
        full population) are drawn over the heat maps.  Without it the sample's own quantiles
        are drawn.
    axes : sequence of axes, optional
        Three axes in d = 2 (chi, theta, hyperbolic fraction), one in d = 3.
    trusted : int, optional
        Last trusted generation (a scan's ``trusted_generations``): the generations after it
        are shaded grey on every panel (gid ``past-horizon``) and named in the legend, as the
        cobweb draws them hollow; a pool artefact past it must not read as a result.

    Returns
    -------
    (fig, axes)
        Heat-map axes carry a :class:`GenerationHistogram` as ``ax.rgflow_histogram``.  The
        colour bar says what is counted: ``sample of M of N = ...`` when ``stats`` give the
        population's size (``n_members``), else ``M members per generation`` (also as
        ``axes[0].rgflow_sample_text``).
    """
    history = as_history(populations)
    dim = 2 if next(iter(history.values())).shape[-1] == 3 else 3
    chi = {g: chi_of(rows) for g, rows in history.items()}
    n_panels = 3 if dim == 2 else 1
    fig, flat = new_grid(axes, n_panels, ncols=3, panel=(3.6, 3.2))
    norm = LogNorm(vmin=1e-4, vmax=1.0)

    ax = flat[0]
    hist = _histogram("chi", chi, chi_edges(np.concatenate(list(chi.values())), n_bins))
    mesh = _heatmap(ax, hist, cmap, norm)
    ax.set_yscale("logit")
    # unlabelled minor ticks over a dozen decades: a third of the figure's drawing time
    ax.yaxis.set_minor_locator(NullLocator())
    ax.set_ylim(hist.edges[0], hist.edges[-1])
    ax.set_ylabel("isotropic fraction χ (logit scale)")
    ax.set_xlabel("generation g")
    if stats is not None and "chi" in stats:
        levels = np.asarray(stats["quantile"].values, dtype=float)
        q_values = np.asarray(stats["chi"].values, dtype=float)
        q_gens = np.asarray(stats["generation"].values, dtype=int)
        source = "population quantile"
    else:
        levels = np.array(sorted(QUANTILE_STYLES))
        q_gens = hist.generations
        q_values = np.stack([np.quantile(chi[g], levels) for g in q_gens])
        source = "sample quantile"
    for j, level in enumerate(levels):
        style = QUANTILE_STYLES.get(round(float(level), 4))
        if style is None:
            continue
        y = np.clip(q_values[:, j], hist.edges[0], hist.edges[-1])
        text = QUANTILE_LABELS.get(round(float(level), 4))
        ax.plot(
            q_gens,
            y,
            ls=style,
            color=OKABE_ITO["orange"],
            lw=1.4,
            label=text,
            gid=f"chi-quantile-{level:g}",
        )
    # below the axes: inside, the legend hides the tails the logit axis is there to show
    ax.legend(
        title=source,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.16),
        ncols=3,
        frameon=False,
        handlelength=1.8,
        columnspacing=1.0,
    )
    if dim == 2:
        ax = flat[1]
        theta = {g: np.degrees(pj.principal_angle(rows)) for g, rows in history.items()}
        h_theta = _histogram("theta", theta, np.linspace(0.0, 180.0, 73))
        _heatmap(ax, h_theta, cmap, norm)
        ax.set_ylim(0, 180)
        ax.set_yticks([0, 45, 90, 135, 180])
        ax.set_ylabel("principal-axis angle θ (deg)")
        ax.set_xlabel("generation g")

        ax = flat[2]
        gens = hist.generations
        sample = [float(np.mean(chi[g] < 0.5)) for g in gens]
        ax.plot(
            gens,
            sample,
            "o",
            mfc="none",
            color=OKABE_ITO["blue"],
            label="sample",
            gid="hyperbolic-sample",
        )
        if stats is not None and "hyperbolic_fraction" in stats:
            ax.plot(
                stats["generation"].values,
                stats["hyperbolic_fraction"].values,
                "-",
                color=OKABE_ITO["vermillion"],
                label="full population",
                gid="hyperbolic-population",
            )
        ax.set_ylim(-0.02, 1.02)
        ax.set_ylabel("hyperbolic fraction P(det q < 0)")
        ax.set_xlabel("generation g")
        # in the half the sample is not in ("best" is evaluated before the constrained layout
        # and can land on the points)
        ax.legend(loc="lower right" if np.nanmean(sample) > 0.5 else "upper right")
        ax.grid(alpha=0.3)
    last = max(history)
    if trusted is not None and trusted < last:
        for k, ax in enumerate(flat[:n_panels]):
            ax.axvspan(trusted + 0.5, last + 0.5, color="0.55", alpha=0.35, lw=0, zorder=4,
                       gid="past-horizon",
                       label=f"past the trusted horizon (g > {trusted})" if k == 0 else None)
        flat[0].legend(title=source, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncols=3,
                       frameon=False, handlelength=1.8, columnspacing=1.0)
    drawn = generations_text(hist.generations)
    flat[0].rgflow_generations_text = drawn
    fig.text(0.995, 0.995, f"generations drawn: {drawn} (blank columns: no sample stored)",
             ha="right", va="top", fontsize=7, color="0.3", gid="drawn-generations")
    cbar = fig.colorbar(mesh, ax=list(flat[: (2 if dim == 2 else 1)]), shrink=0.9)
    counted = _sample_text(hist, stats)
    cbar.ax.yaxis.set_minor_locator(NullLocator())
    cbar.set_label(f"fraction of generation per bin\n({counted})")
    flat[0].rgflow_sample_text = counted
    if title:
        fig.suptitle(title)
    return fig, flat[:n_panels]
