"""Figure 4 and scan files: format checks, error bars equal to the CI variables, verdicts."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from rgflow import results
from rgflow.plot import scan
from rgflow.plot._style import VERDICT_COLOURS
from rgflow.scan import dataset as scan_dataset
from rgflow.scan import store as scan_store
from tests.plot.ticks import labels_apart, visible_tick_labels


def test_open_scan_round_trip(scan_file, scan_ds):
    ds = scan_store.open_scan(scan_file)
    np.testing.assert_allclose(ds["contraction"].values, scan_ds["contraction"].values)
    assert results.select_points(ds, dim=3) == [3]
    hist = results.sample_history(ds, 3)
    assert hist[0].shape == (1024, 3, 6)
    hist2 = results.sample_history(ds, 0)
    assert hist2[0].shape == (1024, 1, 3)


def test_not_a_scan(tmp_path, scan_ds):
    other = xr.Dataset({"a": ("x", [1.0])})
    with pytest.raises(ValueError, match="not an rgflow scan result"):
        scan_dataset.check_scan(other)
    path = tmp_path / "x.nc"
    other.to_netcdf(path, engine="h5netcdf")
    with pytest.raises(ValueError, match="not an rgflow scan result"):
        scan_store.open_scan(path)
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    with pytest.raises(ValueError, match="not an rgflow scan result"):
        scan_store.open_scan(text)
    with pytest.raises(ValueError, match="does not exist"):
        scan_store.open_scan(tmp_path / "missing.nc")
    broken = scan_ds.drop_vars("contraction_lo")
    with pytest.raises(ValueError, match="missing: contraction_lo"):
        scan_dataset.check_scan(broken)


def test_summary_error_bars_equal_ci(scan_ds):
    fig, grid = scan.plot_scan_summary(scan_ds)
    assert grid.shape == (2, 2)  # (contraction, drift) x (d = 2, d = 3)
    for row, var in enumerate(("contraction", "drift_chi")):
        for col, dim in enumerate((2, 3)):
            ax = grid[row, col]
            drawn_points = []
            for series, container in zip(ax.rgflow_series, ax.containers, strict=True):
                segs = container.lines[2][0].get_segments()
                pts = series["points"]
                drawn_points += pts
                lo = [s[:, 1].min() for s in segs]
                hi = [s[:, 1].max() for s in segs]
                np.testing.assert_allclose(lo, scan_ds[f"{var}_lo"].values[pts])
                np.testing.assert_allclose(hi, scan_ds[f"{var}_hi"].values[pts])
                centre = container.lines[0].get_ydata()
                np.testing.assert_allclose(centre, scan_ds[var].values[pts])
                np.testing.assert_allclose(series["eps"], scan_ds["eps"].values[pts])
                # dodged x stays within 5 % of eps
                np.testing.assert_allclose(series["x"], series["eps"], rtol=0.05)
            assert sorted(drawn_points) == results.select_points(scan_ds, dim=dim)
            assert ax.get_xlabel() == "noise amplitude ε" and ax.get_ylabel()


def test_summary_verdict_colours(scan_ds):
    fig, grid = scan.plot_scan_summary(scan_ds)
    ax = grid[0, 0]
    markers = [
        ln
        for ln in ax.get_lines()
        if ln.get_marker() not in ("None", "_", None) and len(ln.get_xdata()) == 1
    ]
    colours = sorted(ln.get_markerfacecolor() for ln in markers)
    pts = results.select_points(scan_ds, dim=2)
    expected = sorted(VERDICT_COLOURS[str(scan_ds["verdict"].values[i])] for i in pts)
    from matplotlib.colors import to_rgba

    assert [to_rgba(c) for c in colours] == sorted(to_rgba(c) for c in expected)
    pred = [ln for ln in ax.get_lines() if ln.get_gid() == "contraction_predicted"]
    assert pred and all(np.allclose(ln.get_ydata(), 2**-0.5) for ln in pred)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "near_fpa" in labels and "neutral" in labels and "stable" in labels


def test_summary_prefers_drift_distance(scan_ds):
    ds = scan_ds.copy()
    for s in ("", "_lo", "_hi"):
        ds[f"drift_distance{s}"] = ds[f"drift_chi{s}"] / 2
    fig, grid = scan.plot_scan_summary(ds)
    ax = grid[1, 0]
    assert "distance" in ax.get_ylabel()
    seg = ax.containers[0].lines[2][0].get_segments()
    pts = ax.rgflow_series[0]["points"]
    np.testing.assert_allclose([s[:, 1].min() for s in seg], ds["drift_distance_lo"].values[pts])


@pytest.mark.parametrize("eps", [(0.02, 0.2, 0.05), (1e-4, 0.3, 0.01)])
def test_summary_log_eps_labels_do_not_collide(scan_ds, eps):
    """Log eps axes (one decade or several): several labels, none of them overlapping."""
    ds = scan_ds.assign_coords(eps=("point", [*eps, 0.05]))
    fig, grid = scan.plot_scan_summary(ds)
    for row in range(2):
        axis = grid[row, 0].xaxis
        assert grid[row, 0].get_xscale() == "log"
        shown = visible_tick_labels(fig, axis)
        assert len(shown) >= 2 and labels_apart(shown), shown
        assert all(not t.label1.get_text() for t in axis.get_minor_ticks())


def test_summary_never_joins_pool_limited_points_and_names_them_once(scan_ds):
    """Artists, not files: no line segment reaches a pool-limited point (it would read as a
    physical crossover), and the legend names every entry once."""
    ds = scan_ds.copy(deep=True)
    verdicts = ds["verdict"].values.copy()
    verdicts[1] = "pool-limited"  # d = 2 near_fpa at the larger eps
    ds["verdict"] = ("point", verdicts)
    ds["slope_late"] = ds["drift_chi"]
    ds["slope_late_se"] = ds["drift_chi"] * 0 + 0.01
    fig, grid = scan.plot_scan_summary(ds)
    for ax in grid.ravel():
        limited_x = [s["x"][k] for s in ax.rgflow_series
                     for k, i in enumerate(s["points"]) if i == 1]
        lines = [ln for ln in ax.get_lines() if str(ln.get_gid()).endswith(":trusted")]
        for ln in lines:
            assert not np.isin(ln.get_xdata(), limited_x).any()
            assert ln.get_linestyle() != "None" and len(ln.get_xdata()) >= 2
        for container in ax.containers:  # the error bars themselves draw no joining line
            assert container.lines[0].get_linestyle() == "None"
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels.count("pool-limited") == 1 and len(labels) == len(set(labels)), labels
    # the trusted points of a group are still joined
    fig, grid = scan.plot_scan_summary(scan_ds)
    assert any(str(ln.get_gid()).endswith(":trusted") for ln in grid[0, 0].get_lines())
