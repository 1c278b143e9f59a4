"""Figure 1: the constraint plane draws the landmarks where they map and the true density."""

from __future__ import annotations

import numpy as np
import pytest

import rgflow as rg
from rgflow.plot import plane
from rgflow.plot import projection as pj
from rgflow.pool.history import population_history


@pytest.fixture(scope="module")
def history():
    return population_history(2, "near_fpa", 3000, 4, seed=2, eps=0.1, isotropic=0.05)


def test_history_matches_run_pool(history):
    res = rg.run_pool(2, "near_fpa", 3000, 4, seed=2, eps=0.1, isotropic=0.05)
    np.testing.assert_array_equal(history[4], res.rows)


def test_landmarks_drawn_where_they_map(history):
    fig, axes = plane.plot_constraint_plane(history, [0, 4])
    ax = axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    fpa = lines["FPA set, χ = 0"]
    r = np.hypot(fpa.get_xdata(), fpa.get_ydata())
    np.testing.assert_allclose(r, pj.radius_of_chi(0.0))
    # every point of the FPA circle is a traceless constraint (chi = 0) under the inverse map
    v = pj.from_disk(fpa.get_xdata(), fpa.get_ydata())
    np.testing.assert_allclose(pj.chi_of_rows(v), 0.0, atol=1e-12)
    par = lines["det q = 0 (χ = 1/2)"]
    v = pj.from_disk(par.get_xdata(), par.get_ydata())
    dets = np.linalg.det(rg.from_mandel(v))
    np.testing.assert_allclose(dets, 0.0, atol=1e-12)
    star = lines["pressureless, q ∝ I"]
    v = pj.from_disk(star.get_xdata(), star.get_ydata())
    np.testing.assert_allclose(pj.chi_of_rows(v), 1.0)
    assert fig.legends and fig.axes[-1].get_ylabel() == "density / uniform on RP²"


def test_density_integrates_to_population(history):
    fig, axes = plane.plot_constraint_plane(
        history, [0, 2, 4], window=None, n_radial=10, n_angular=24
    )
    dens = plane.densities(axes)
    assert sorted(dens) == [0, 2, 4]
    for gen, ax in zip([0, 2, 4], axes, strict=True):
        d = dens[gen]
        assert d.kind == "polar" and d.n_outside == 0
        assert d.counts.sum() == history[gen].shape[0] == 3000
        # what is drawn: density relative to uniform; its integral over the disk / pi = 1
        mesh = ax.collections[0]
        drawn = np.ma.filled(mesh.get_array(), 0.0).reshape(d.counts.shape)
        assert np.sum(drawn * d.area) / np.pi == pytest.approx(1.0)
        np.testing.assert_allclose(drawn * d.n * d.area / np.pi, d.counts)
        # the histogram is that of the projected members
        np.testing.assert_array_equal(d.counts, pj.disk_histogram(history[gen], 10, 24))


def test_zoomed_density_integrates_to_members_in_view():
    history = population_history(2, "near_pressureless", 3000, 4, seed=2, eps=0.1)
    fig, axes = plane.plot_constraint_plane(history, [4])  # auto zoom: the population is compact
    d = axes[0].rgflow_density
    assert d.kind == "cartesian"
    x0, x1 = axes[0].get_xlim()
    assert x1 - x0 < 0.9
    drawn = np.ma.filled(axes[0].collections[0].get_array(), 0.0).reshape(d.counts.shape)
    assert np.sum(drawn * d.area) / np.pi * d.n == pytest.approx(d.counts.sum())
    assert d.counts.sum() + d.n_outside == 3000
    assert d.n_outside <= 0.01 * 3000
    x, y = pj.to_disk(history[4])
    inside = (x >= x0) & (x <= x1) & (y >= d.edges[1][0]) & (y <= d.edges[1][-1])
    assert d.counts.sum() == np.count_nonzero(inside)
    # bins cut by the rim have their in-disk area, never more than the square
    cell = np.diff(d.edges[0])[0] * np.diff(d.edges[1])[0]
    assert np.all(d.area <= cell * (1 + 1e-12))


def test_labels_stay_in_their_panel_and_off_the_rim():
    """Zoom-window guide labels lie inside the window; rim labels (theta) outside the disk."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    kw = {"eps": 0.02, "isotropic": 0.05, "angle": 0.3}
    history = population_history(2, "near_fpa", 1024, 4, seed=2, **kw)
    fig, axes = plane.plot_constraint_plane(history, [0, 4])
    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw(renderer)
    zoomed = [ax for ax in axes if ax.rgflow_density.kind == "cartesian"]
    assert zoomed
    for ax in zoomed:
        frame = ax.get_window_extent(renderer)
        for text in ax.texts:
            box = text.get_window_extent(renderer)
            assert frame.x0 <= box.x0 and box.x1 <= frame.x1, text.get_text()
            assert frame.y0 <= box.y0 and box.y1 <= frame.y1, text.get_text()
    disk = axes[0]
    to_data = disk.transData.inverted()
    for text in (t for t in disk.texts if t.get_text().startswith("θ=")):
        (x0, y0), (x1, y1) = to_data.transform(text.get_window_extent(renderer).get_points())
        nearest = np.hypot(np.clip(0.0, x0, x1), np.clip(0.0, y0, y1))
        assert nearest > 1.0, text.get_text()  # the whole label is off the unit rim


def test_density_follows_population(history):
    """Members with chi < 1/2 are outside the parabolic ring: hyperbolic fraction agrees."""
    res = rg.run_pool(2, "near_fpa", 3000, 4, seed=2, eps=0.1, isotropic=0.05)
    for gen in (0, 4):
        d = plane.plane_density(history[gen], gen, n_radial=20)
        ring_chi = pj.chi_of_radius(d.edges[0])
        outer = d.counts[ring_chi[1:] < 0.5].sum() / d.n  # whole rings beyond R(chi = 1/2)
        split = d.counts[(ring_chi[:-1] > 0.5) & (ring_chi[1:] < 0.5)].sum() / d.n
        hyper = float(res.stats["hyperbolic_fraction"].sel(generation=gen))
        assert outer <= hyper + 1e-12 <= outer + split + 1e-12


def test_scatter_and_axes_reuse(history):
    fig, ax = plane.plot_constraint_plane(history, [0, 4], style="scatter")
    assert len(ax.collections) == 2
    fig2, axes = plane.plot_constraint_plane(history, [4], axes=[ax])
    assert fig2 is fig


def test_plane_bad_input(history):
    with pytest.raises(ValueError, match="d = 2"):
        plane.plot_constraint_plane({0: np.ones((5, 3, 6))})
    with pytest.raises(ValueError, match="not available"):
        plane.plot_constraint_plane(history, [99])
    with pytest.raises(ValueError, match="style"):
        plane.plot_constraint_plane(history, style="hexagons")
    with pytest.raises(ValueError, match="window"):
        plane.plot_constraint_plane(history, window="zoom")


@pytest.fixture(scope="module")
def contracted():
    """A near-pressureless population that contracts onto the centre (zoomed panels)."""
    return population_history(2, "near_pressureless", 3000, 8, seed=1, eps=0.05)


def test_zoomed_panels_have_a_scale_and_the_star_hides_nothing(contracted):
    from matplotlib.colors import to_rgba

    from tests.plot.ticks import visible_tick_labels

    fig, axes = plane.plot_constraint_plane(contracted, [0, 6, 8])
    for ax in axes:
        assert ax.rgflow_density.kind == "cartesian"  # zoomed around the centre
        # its scale: tick labels on both axes, inside the frame's range
        assert len(visible_tick_labels(fig, ax.xaxis)) >= 2
        assert len(visible_tick_labels(fig, ax.yaxis)) >= 2
        star = next(ln for ln in ax.get_lines() if ln.get_label() == "pressureless, q ∝ I")
        assert to_rgba(star.get_markerfacecolor())[3] == 0.0  # hollow: the density shows
        mesh = ax.collections[0]
        assert mesh.get_array().count() > 0  # members are drawn in the star's frame


def test_the_legend_names_only_landmarks_inside_a_frame(contracted, history):
    fig, _ = plane.plot_constraint_plane(contracted, [6, 8])
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == ["pressureless, q ∝ I"]
    fig, _ = plane.plot_constraint_plane(history, [0, 4], window=None)
    (legend,) = fig.legends
    assert len(legend.get_texts()) == 3  # the whole disk holds all three


def test_panels_past_the_trusted_horizon_are_marked_and_the_generations_named(history):
    fig, axes = plane.plot_constraint_plane(history, [0, 2, 4], trusted=2)
    for ax, gen in zip(axes, [0, 2, 4], strict=True):
        past = gen > 2
        assert ("past the trusted horizon" in ax.get_title()) == past
        marked = [s for s in ax.spines.values() if s.get_gid() == "past-horizon"]
        assert bool(marked) == past
        assert all(s.get_linestyle() == "--" and s.get_visible() for s in marked)
    note = fig._suptitle
    assert note.get_gid() == "generations-drawn"
    text = note.get_text()
    assert "generations drawn: 0, 2, 4 (of 0-4 available)" in text
    assert "trusted up to generation 2" in text
