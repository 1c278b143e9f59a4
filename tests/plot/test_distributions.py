"""Figure 3: chi / theta heat maps and the hyperbolic fraction against generation."""

from __future__ import annotations

import numpy as np
import pytest

import rgflow as rg
from rgflow import moments
from rgflow.plot import distributions
from rgflow.plot import projection as pj
from rgflow.pool.history import population_history


@pytest.fixture(scope="module")
def run():
    kw = dict(eps=0.1, isotropic=0.05, angle=0.3)
    hist = population_history(2, "near_fpa", 2000, 5, seed=4, **kw)
    res = rg.run_pool(2, "near_fpa", 2000, 5, seed=4, **kw)
    return hist, res.stats


def test_columns_sum_to_sample_and_quantiles_match(run):
    hist, stats = run
    fig, axes = distributions.plot_distributions(hist, stats)
    h = axes[0].rgflow_histogram
    np.testing.assert_array_equal(h.counts.sum(axis=0), [2000] * 6)
    np.testing.assert_allclose(h.fraction.sum(axis=0), 1.0)
    # the histogram is of chi of the members
    chi0 = moments.chi_of(hist[0])
    assert (
        h.counts[:, 0].tolist()
        == np.histogram(np.clip(chi0, h.edges[0], h.edges[-1]), h.edges)[0].tolist()
    )
    assert axes[0].get_yscale() == "logit"
    median = next(ln for ln in axes[0].get_lines() if ln.get_gid() == "chi-quantile-0.5")
    np.testing.assert_allclose(median.get_ydata(), stats["chi"].sel(quantile=0.5).values)
    # theta panel: the principal-axis angles in degrees
    ht = axes[1].rgflow_histogram
    counts0 = np.histogram(np.degrees(pj.principal_angle(hist[0])), ht.edges)[0]
    np.testing.assert_array_equal(ht.counts[:, 0], counts0)
    # hyperbolic fraction of the full population, and the sample's own
    pop = next(ln for ln in axes[2].get_lines() if ln.get_gid() == "hyperbolic-population")
    np.testing.assert_allclose(pop.get_ydata(), stats["hyperbolic_fraction"].values)
    samp = next(ln for ln in axes[2].get_lines() if ln.get_gid() == "hyperbolic-sample")
    # full population here, so the two agree exactly
    np.testing.assert_allclose(samp.get_ydata(), stats["hyperbolic_fraction"].values)
    labels = [ax.get_ylabel() for ax in axes]
    assert all(labels) and all(ax.get_xlabel() == "generation g" for ax in axes)


def test_d3_has_one_panel_and_sample_quantiles():
    hist = population_history(3, "near_fpa", 500, 2, seed=1, eps=0.05)
    fig, axes = distributions.plot_distributions(hist)
    assert len(axes) == 1
    med = next(ln for ln in axes[0].get_lines() if ln.get_gid() == "chi-quantile-0.5")
    expected = [np.quantile(moments.chi_of(hist[g]), 0.5) for g in range(3)]
    np.testing.assert_allclose(med.get_ydata(), expected)


def test_heavy_tails_are_kept():
    """Members far in the tails (chi ~ 1e-9 or 1 - 1e-9) are counted, not dropped."""
    rows = pj.from_disk(np.array([0.0, 0.9999999, 0.3]), np.zeros(3))[:, None, :]
    fig, axes = distributions.plot_distributions({0: rows, 1: rows})
    h = axes[0].rgflow_histogram
    assert h.counts.sum() == 6
    assert h.edges[0] < 1e-12 * 10 and h.edges[-1] > 1 - 1e-6


def test_bad_populations():
    with pytest.raises(ValueError, match="populations"):
        distributions.plot_distributions({0: np.ones((3, 4))})
    with pytest.raises(ValueError, match="no generations"):
        distributions.plot_distributions({})


def test_unsampled_generations_are_blank_columns():
    """A scan keeps samples at generations 0..12, 22, 32, ...: each sampled generation is one
    column wide, the generations between them are blank (not the neighbour's column spread)."""
    hist = population_history(2, "near_fpa", 300, 5, seed=1, eps=0.1)
    kept = {g: hist[g] for g in (0, 1, 5)}
    fig, axes = distributions.plot_distributions(kept)
    mesh = axes[0].collections[0]
    frac = mesh.get_array().reshape(-1, 6)  # bins x generations 0..5
    columns = ~np.all(np.ma.getmaskarray(frac), axis=0)
    assert columns.tolist() == [True, True, False, False, False, True]


def test_generations_past_the_trusted_horizon_are_shaded_and_the_drawn_ones_named():
    """From the figure's artists: every panel shades exactly the generations after the trusted
    horizon, the legend names it, and the figure says which generations it draws."""
    history = population_history(2, "near_fpa", 256, 8, seed=3, eps=0.05)
    sparse = {g: rows for g, rows in history.items() if g <= 4 or g == 8}
    fig, axes = distributions.plot_distributions(sparse, trusted=3)
    for ax in axes:
        spans = [a for a in ax.patches if a.get_gid() == "past-horizon"]
        assert len(spans) == 1
        x0, x1 = spans[0].get_x(), spans[0].get_x() + spans[0].get_width()
        assert x0 == pytest.approx(3.5) and x1 == pytest.approx(8.5)
    labels = [t.get_text() for t in axes[0].get_legend().get_texts()]
    assert "past the trusted horizon (g > 3)" in labels
    texts = [t.get_text() for t in fig.texts if t.get_gid() == "drawn-generations"]
    assert texts == ["generations drawn: 0-4, 8 (blank columns: no sample stored)"]
    fig, axes = distributions.plot_distributions(sparse, trusted=8)  # trusted throughout
    assert not [a for ax in axes for a in ax.patches if a.get_gid() == "past-horizon"]
