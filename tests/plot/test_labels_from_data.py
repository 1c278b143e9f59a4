"""Issue 16, figures that said more than the data: every label is read from the Dataset it
shows (the verdicts of rgflow.verdicts), lines of different offsets are never joined, the
constraint plane's zoom and N are the data's, and a figure not written is named with why."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.text import Text

from rgflow import results
from rgflow.cli.plot import print_skipped
from rgflow.plot import figures, plane, scan
from rgflow.plot import projection as pj
from rgflow.scan import run as scan_run
from rgflow.scan import spec as scan_spec

OFFSETS = (0.0, 0.01)


@pytest.fixture(scope="module")
def small_ds():
    """A real format-2 scan: d = 2 and d = 3 near_fpa, two eps, two offsets, 6 generations
    (8 points; every verdict is 'transient': the run is too short to be asymptotic)."""
    return scan_run.run_scan(
        dims=[2, 3],
        ensembles=["near_fpa"],
        eps=[0.01, 0.1],
        offset=list(OFFSETS),
        n=256,
        generations=6,
        replicas=2,
        escalate=0,
    )


def _texts(fig) -> list[str]:
    return [t.get_text() for t in fig.findobj(Text) if t.get_text()]


def _family(ds, dim: int = 2, offset: float = 0.0) -> tuple[str, dict[float, int]]:
    for name, members in results.family_points(ds).items():
        first = next(iter(members.values()))
        if int(ds["dim"].values[first]) == dim and ds["offset"].values[first] == offset:
            return name, members
    raise AssertionError(f"no family d = {dim} offset = {offset}")


def test_cobweb_labels_are_the_files_verdicts(small_ds):
    name, members = _family(small_ds)
    assert "offset=0" in name  # families of different offsets are apart
    fig, ax = figures.family_cobweb(small_ds, name)
    texts = " | ".join(_texts(fig))
    assert "fixed point" not in texts
    for eps, point in members.items():
        verdict = str(small_ds["verdict"].values[point])
        assert verdict == "transient"  # too few generations for an asymptotic verdict
        assert ax.rgflow_legend[f"ε = {eps:g}"] == f"ε = {eps:g}: {verdict}"
    # a transient member does not settle: no extrapolated limit is drawn for it
    assert not [ln for ln in ax.get_lines() if str(ln.get_gid()).startswith("fixed:")]


@pytest.mark.parametrize("verdict", ["unstable", "stable", "pool-limited", "neutral"])
def test_cobweb_label_follows_a_changed_verdict(small_ds, verdict):
    name, members = _family(small_ds)
    eps, point = sorted(members.items())[0]
    ds = small_ds.copy(deep=True)
    values = ds["verdict"].values.copy()
    values[point] = verdict
    ds["verdict"] = ("point", values)
    ds["asymptotic"] = ds["asymptotic"].copy(data=np.where(
        np.arange(ds.sizes["point"]) == point, float(verdict != "pool-limited"),
        ds["asymptotic"].values))  # fmt: skip
    fig, ax = figures.family_cobweb(ds, name)
    label = f"ε = {eps:g}"
    assert ax.rgflow_legend[label] == f"{label}: {verdict}"
    assert f"{label}: {verdict}" in _texts(fig)
    stars = {ln.get_gid() for ln in ax.get_lines() if str(ln.get_gid()).startswith("fixed:")}
    assert stars == ({f"fixed:{label}"} if verdict in ("stable", "neutral") else set())
    assert "fixed point" not in " ".join(_texts(fig))


def test_cobweb_hollows_points_past_the_trusted_horizon(small_ds):
    name, members = _family(small_ds)
    eps, point = sorted(members.items())[0]
    ds = small_ds.copy(deep=True)
    trusted = ds["trusted_generations"].values.copy()
    trusted[point] = 3
    ds["trusted_generations"] = ("point", trusted)
    fig, ax = figures.family_cobweb(ds, name)
    label = f"ε = {eps:g}"
    step = 2  # d = 2 alternating: one x, y cycle
    shown = next(ln for ln in ax.get_lines() if ln.get_gid() == f"map:{label}")
    hollow = next(ln for ln in ax.get_lines() if ln.get_gid() == f"untrusted:{label}")
    # points (x_g, x_{g+2}) with g + 2 > 3 are past the horizon: g = 2, 3, 4
    assert np.count_nonzero(np.isfinite(shown.get_xdata())) == 2
    assert len(hollow.get_xdata()) == 7 - step - 2
    assert any("trusted horizon" in t for t in _texts(fig))


def test_format_1_cobweb_says_fixed_window(scan_ds):
    name = "d=2 near_fpa (alternating, pool)"
    fig, ax = figures.family_cobweb(scan_ds, name)
    for eps, point in results.family_points(scan_ds)[name].items():
        verdict = str(scan_ds["verdict"].values[point])
        assert ax.rgflow_legend[f"ε = {eps:g}"] == f"ε = {eps:g}: {verdict} (fixed-window verdict)"
    assert "fixed point" not in " ".join(_texts(fig))


def test_summary_one_line_per_offset_with_named_legend(small_ds):
    fig, grid = scan.plot_scan_summary(small_ds)
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    for col, dim in enumerate((2, 3)):
        for row in range(2):
            ax = grid[row, col]
            series = ax.rgflow_series
            assert len(series) == len(ax.containers) == len(OFFSETS)  # one ensemble
            labels = [s["label"] for s in series]
            assert len(set(labels)) == len(labels)
            assert labels == [f"near_fpa offset={o:g}" for o in OFFSETS]
            for s in series:  # every line joins points of one offset only
                assert len({float(small_ds["offset"].values[p]) for p in s["points"]}) == 1
                assert len(s["points"]) == 2  # the two eps
            assert sorted(p for s in series for p in s["points"]) == results.select_points(
                small_ds, dim=dim
            )
    assert {"near_fpa offset=0", "near_fpa offset=0.01"} <= set(legend)
    # the lines differ in style, and the legend entries carry those styles
    styles = [ln.get_linestyle() for ln in grid[0, 0].get_lines()
              if str(ln.get_gid()).endswith(":trusted")]  # the lines joining trusted points
    assert len(styles) == len(OFFSETS) and len(set(styles)) == len(styles)


def test_summary_splits_a_format_1_file_by_offset(scan_ds):
    """Points 0 and 1 (d = 2 near_fpa, eps 0.05 and 0.1) at different offsets: two lines."""
    ds = scan_ds.assign_coords(offset=("point", [0.0, 0.01, 0.0, 0.0]))
    fig, grid = scan.plot_scan_summary(ds)
    labels = [s["label"] for s in grid[0, 0].rgflow_series]
    assert labels == [
        "near_fpa offset=0",
        "near_fpa offset=0.01",
        "near_pressureless offset=0",
    ]
    assert [s["points"] for s in grid[0, 0].rgflow_series] == [[0], [1], [2]]


def _two_rim_clusters(n_major: int, n_minor: int, seed: int = 0) -> np.ndarray:
    """d = 2 rows in two compact clusters at antipodal rim points (one FPA constraint, drawn
    apart by the disk): ``n_major`` near (0.97, 0), ``n_minor`` near (-0.97, 0)."""
    rng = np.random.default_rng(seed)
    x = np.concatenate([0.97 + 0.005 * rng.standard_normal(n_major),
                        -0.97 + 0.005 * rng.standard_normal(n_minor)])  # fmt: skip
    y = 0.01 * rng.standard_normal(x.size)
    return pj.from_disk(x, y)[:, None, :]


def test_plane_zooms_on_the_data_and_states_the_share_outside():
    rows = _two_rim_clusters(1200, 800)
    fig, axes = plane.plot_constraint_plane({0: rows}, population_n=32768)
    ax = axes[0]
    dens = ax.rgflow_density
    assert dens.kind == "cartesian"  # a zoom, not specks on the whole disk
    x, y = pj.to_disk(rows)
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    inside = (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
    assert np.count_nonzero(inside) == dens.counts.sum() >= 0.99 * 1200
    stated = f"{100 * np.count_nonzero(~inside) / x.size:.1f} % of the\n2000 drawn"
    assert stated in ax.get_xlabel()
    assert ax.get_title() == "generation 0\nsample of 2000 of N = 32768"


def test_plane_compact_population_is_nearly_all_in_frame():
    rows = _two_rim_clusters(2000, 0)
    fig, axes = plane.plot_constraint_plane({0: rows})
    ax = axes[0]
    x, y = pj.to_disk(rows)
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    share = np.mean((x >= x0) & (x <= x1) & (y >= y0) & (y <= y1))
    assert share >= 0.995
    assert f"{100 * (1 - share):.1f} % of the" in ax.get_xlabel()
    assert ax.get_title() == "generation 0\n2000 members"  # no N claimed without one


def test_scan_plane_titles_give_the_sample_and_the_true_n(small_ds):
    point = results.select_points(small_ds, dim=2)[0]
    fig, axes = figures.point_plane(small_ds, point)
    n = int(small_ds["n"].values[point])
    assert f"N={n}" in fig._suptitle.get_text()
    for ax in axes:
        gen = ax.rgflow_density.generation
        members = int(small_ds["n_members"].sel(pool="N").isel(point=point, replica=0)
                      .sel(generation=gen))  # fmt: skip
        assert members == n
        drawn = ax.rgflow_density.n
        assert drawn == min(n, scan_spec.SAMPLE_MEMBERS)
        expected = f"all N = {n} members" if drawn == n else f"sample of {drawn} of N = {n}"
        assert ax.get_title().endswith(expected)


def test_every_point_gets_a_distributions_figure_or_a_reason(small_ds, tmp_path, monkeypatch):
    every = range(small_ds.sizes["point"])
    names = {f"distributions_point{p:03d}" for p in every}
    done = figures.kind_figures(small_ds, "distributions", tmp_path / "all")
    assert {p.stem for p in done} == names and not done.skipped  # d = 3 FPA points included
    # a point without a stored sample, and a cap below the number of points
    ds = small_ds.copy(deep=True)
    ds["sample_rows"][dict(point=1)] = np.nan
    monkeypatch.setattr(figures, "MAX_POINT_FIGURES", 5)
    out = figures.kind_figures(ds, "distributions", tmp_path / "capped")
    skipped = {s.figure: s.reason for s in out.skipped}
    assert {p.stem for p in out} | set(skipped) == names
    assert not {p.stem for p in out} & set(skipped)
    assert "no population sample" in skipped["distributions_point001"]
    assert "--kind distributions --point 7" in skipped["distributions_point007"]
    # the standard set lists the same capped points as skipped (its jobs leave them out)
    unlisted = {s.figure for s in figures.unlisted_figures(ds)}
    assert {f"distributions_point{p:03d}" for p in range(5, 8)} <= unlisted
    assert {f"plane_point{p:03d}" for p in results.select_points(ds, dim=3)} <= unlisted


def test_skipped_figures_print_one_line_each(small_ds, tmp_path, capsys):
    out = figures.kind_figures(small_ds, "plane", tmp_path)
    print_skipped(out)
    lines = capsys.readouterr().out.splitlines()
    d3 = results.select_points(small_ds, dim=3)
    assert lines == [
        f"skipped: plane_point{p:03d}: d = 3 point: the constraint plane is the d = 2 figure"
        for p in d3
    ]


def test_plane_of_a_population_on_the_fpa_set_is_drawn():
    """eps = 0 near_fpa: every member is the same constraint on the rim (chi = 0); it crashed
    the figure step ("zero-size array").  Drawn, every member in the frame and counted."""
    rows = np.repeat(pj.from_disk(np.array([1.0]), np.array([0.0]))[:, None, :], 256, axis=0)
    fig, axes = plane.plot_constraint_plane({0: rows, 1: rows})
    for ax in axes:
        dens = ax.rgflow_density
        assert dens.counts.sum() == 256 and dens.n_outside == 0
        assert np.all(dens.density[dens.counts > 0] > 0)
        assert "0 % of the\n256 drawn" in ax.get_xlabel()
    # a given window that holds no member: empty panels, said so, no crash
    fig, axes = plane.plot_constraint_plane({0: rows}, window=(-0.5, -0.4, 0.0, 0.1))
    assert "100.0 % of the\n256 drawn" in axes[0].get_xlabel()


def test_distributions_say_sample_and_population_size(small_ds):
    point = results.select_points(small_ds, dim=3)[0]
    fig, axes = figures.point_distributions(small_ds, point)
    n = int(small_ds["n"].values[point])
    drawn = axes[0].rgflow_histogram.sizes
    assert set(drawn.tolist()) == {min(n, scan_spec.SAMPLE_MEMBERS)}
    expected = f"all N = {n} members" if drawn[0] == n else f"sample of {drawn[0]} of N = {n}"
    assert axes[0].rgflow_sample_text == expected
    assert any(t.endswith(f"({expected})") for t in _texts(fig))  # the colour bar's label


def test_scan_figure_helpers_draw_on_given_axes(small_ds):
    from matplotlib.figure import Figure

    fig = Figure()
    ax = fig.add_subplot()
    name, _ = _family(small_ds)
    assert figures.family_cobweb(small_ds, name, ax=ax) == (fig, ax)
    fig3 = Figure()
    axes = fig3.subplots(1, 3)
    got, _ = figures.point_distributions(small_ds, 0, axes=axes)
    assert got is fig3
