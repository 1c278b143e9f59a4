"""scan_figures and the ``rgflow plot`` command layer: files written, one-line errors."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest
import xarray as xr

from rgflow.cli.plot import add_parser as add_plot_parser
from rgflow.cli.plot import render_scan_figures
from rgflow.cli.plot import run as run_plot
from rgflow.plot import scan_figures


def _parse(argv):
    parser = argparse.ArgumentParser(prog="rgflow")
    sub = parser.add_subparsers(dest="command", required=True)
    add_plot_parser(sub)
    return parser.parse_args(argv)


def test_scan_figures_writes_the_standard_set(scan_ds, tmp_path):
    paths = scan_figures(scan_ds, tmp_path / "figs")
    names = sorted(p.name for p in paths)
    assert "scan_summary.png" in names
    assert "moment_flow_fpa.png" in names and "moment_flow_pressureless.png" in names
    assert "moment_flow_fpa_d3.png" in names  # d = 3 near_fpa point
    assert "moment_flow_pressureless_d3.png" not in names  # no d = 3 near_pressureless point
    assert "plane_point000.png" in names and "plane_point003.png" not in names  # d = 3
    assert "distributions_point003.png" in names
    assert any(n.startswith("cobweb_d_3") for n in names)
    for p in paths:
        assert p.stat().st_size > 1000 and p.read_bytes()[:4] == b"\x89PNG"


def test_figures_rendered_in_worker_processes_are_the_serial_ones(scan_file, tmp_path):
    """Two spawned processes reading the results file write the same files, byte for byte, in
    the same order, as the serial loop (PNG via Agg is deterministic); bad ``workers`` is a
    one-line error."""
    from rgflow.plot.figures import POINTS_PER_JOB, figure_jobs
    from rgflow.scan.store import open_scan

    ds = open_scan(scan_file)
    serial = scan_figures(ds, tmp_path / "serial")
    parallel = render_scan_figures(ds, tmp_path / "parallel", "png", 2, scan_file)
    assert [p.name for p in parallel] == [p.name for p in serial]
    for a, b in zip(serial, parallel, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name
    jobs = figure_jobs(ds)
    assert len(jobs) > 2 and all(len(pts or []) <= POINTS_PER_JOB for _, pts in jobs)
    with pytest.raises(ValueError, match="workers: must be >= 1"):
        render_scan_figures(ds, tmp_path / "x", "png", 0, scan_file)


def test_run_plot_kinds_and_formats(scan_file, tmp_path, capsys):
    args = _parse(
        [
            "plot",
            str(scan_file),
            "--kind",
            "summary",
            "--kind",
            "plane",
            "--point",
            "0",
            "--out",
            str(tmp_path),
            "--format",
            "svg",
        ]
    )
    assert run_plot(args) == 0
    out = capsys.readouterr().out
    assert "scan_summary.svg" in out and "plane_point000.svg" in out
    assert (tmp_path / "plane_point000.svg").read_text().lstrip().startswith("<?xml")
    assert not (tmp_path / "plane_point001.svg").exists()


def test_run_plot_standard_set_with_workers(scan_file, tmp_path, capsys):
    assert run_plot(_parse(["plot", str(scan_file), "--out", str(tmp_path), "--workers", "2"])) == 0
    lines = capsys.readouterr().out.splitlines()
    printed = [line.split(": ", 1)[1] for line in lines if line.startswith("figure: ")]
    names = sorted(Path(p).name for p in printed)
    assert "scan_summary.png" in names and "moment_flow_fpa_d3.png" in names
    assert names == sorted(p.name for p in tmp_path.iterdir())  # every file, each printed once
    # every other line names one figure not written, with its reason
    skipped = [line for line in lines if not line.startswith("figure: ")]
    reason = "d = 3 point: the constraint plane is the d = 2 figure"
    assert skipped == [f"skipped: plane_point003: {reason}"]


def test_run_plot_default_folder(scan_file, capsys):
    assert run_plot(_parse(["plot", str(scan_file), "--kind", "summary"])) == 0
    assert (scan_file.parent / "figures" / "scan_summary.png").exists()


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (
            ["--kind", "plane", "--point", "3"],
            "'plane' needs a d = 2 point; the selected points have only d = 3",
        ),
        (["--kind", "heatmap"], "kind: unknown 'heatmap'"),
        (["--kind", "summary", "--point", "9"], "point: 9 out of range"),
        (["--workers", "0"], "workers: must be >= 1, got 0"),
    ],
)
def test_run_plot_errors(scan_file, tmp_path, argv, match):
    args = _parse(["plot", str(scan_file), "--out", str(tmp_path)] + argv)
    with pytest.raises(ValueError, match=match) as err:
        run_plot(args)
    assert "\n" not in str(err.value)


def test_run_plot_d3_only_file(scan_ds, tmp_path):
    d3 = scan_ds.isel(point=[3])
    path = tmp_path / "d3.nc"
    d3.to_netcdf(path, engine="h5netcdf")
    with pytest.raises(ValueError, match="'plane' needs a d = 2 point; the file has only d = 3"):
        run_plot(_parse(["plot", str(path), "--kind", "plane", "--out", str(tmp_path)]))


def test_run_plot_not_a_scan(tmp_path):
    path = tmp_path / "other.nc"
    xr.Dataset({"a": ("x", [1.0])}).to_netcdf(path, engine="h5netcdf")
    with pytest.raises(ValueError, match="is not an rgflow scan result"):
        run_plot(_parse(["plot", str(path)]))
    junk = tmp_path / "junk.nc"
    junk.write_bytes(b"not netcdf at all")
    with pytest.raises(ValueError, match="not an rgflow scan result"):
        run_plot(_parse(["plot", str(junk)]))


def test_main_cli_exit_status(scan_file, tmp_path, capsys):
    from rgflow.cli import main

    assert main(["plot", str(scan_file), "--kind", "nope"]) == 2
    err = capsys.readouterr().err
    assert "unknown 'nope'" in err and "Traceback" not in err and err.count("\n") == 1


def test_format_1_files_still_show(scan_file, capsys):
    """Results written before the asymptotic verdicts (format rgflow-scan-1) keep opening."""
    from rgflow.cli import main

    assert main(["show", str(scan_file)]) == 0
    out = capsys.readouterr().out
    assert "contraction [95% CI]" in out and "drift/gen" in out  # the format-1 table


def test_run_plot_moments_d3_and_no_class(scan_ds, tmp_path, capsys):
    path = tmp_path / "scan.nc"
    scan_ds.to_netcdf(path, engine="h5netcdf")
    argv = ["plot", str(path), "--kind", "moments", "--point", "3", "--out", str(tmp_path)]
    assert run_plot(_parse(argv)) == 0
    assert "moment_flow_fpa_d3.png" in capsys.readouterr().out
    other = scan_ds.assign_coords(ensemble=("point", ["gaussian"] * scan_ds.sizes["point"]))
    other_path = tmp_path / "other.nc"
    other.to_netcdf(other_path, engine="h5netcdf")
    argv = ["plot", str(other_path), "--kind", "moments", "--out", str(tmp_path)]
    match = "'moments' needs a point of a near_fpa or near_pressureless ensemble; the file has none"
    with pytest.raises(ValueError, match=match) as err:
        run_plot(_parse(argv))
    assert "\n" not in str(err.value)


def test_figure_workers_are_tied_to_the_parent_process(monkeypatch, tmp_path):
    # the mechanism (exit when the parent dies) is tested on scan workers in test_faults;
    # this checks that the figure workers' initializer installs it with the parent's pid
    from rgflow import parallel
    from rgflow.plot import figures

    seen = []
    monkeypatch.setattr(parallel, "exit_with_parent", lambda parent: seen.append(parent))
    monkeypatch.setattr(figures, "open_scan", lambda source: f"read {source}")
    monkeypatch.setattr(figures, "_WORKER_SCAN", None)
    parallel._init_worker(None, 4242, figures.load_worker_scan, ("results.nc",))
    assert seen == [4242] and figures._WORKER_SCAN == "read results.nc"
    parallel._init_worker(None, None, figures.load_worker_scan, ("other.nc",))
    assert seen == [4242] and figures._WORKER_SCAN == "read other.nc"
