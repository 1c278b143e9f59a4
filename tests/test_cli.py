"""The command line through its real entry point (subprocesses), results files, verdicts."""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from rgflow.numbers import plus_minus
from rgflow.scan import fit as scan_fit
from rgflow.scan import run as scan_run
from rgflow.scan import spec as scan_spec
from rgflow.scan import store as scan_store
from rgflow.scan import tasks as scan_tasks
from tests.helpers import table_blocks, table_field


def finished_runs(out: Path) -> list[Path]:
    """A scan folder's finished-run files (not the sample files of runs that keep one)."""
    return [p for p in (out / "tasks").glob("*.npz") if not p.name.endswith(".sample.npz")]


REPO = Path(__file__).resolve().parents[1]
SMALL = [
    "--dims",
    "2",
    "--ensembles",
    "near_pressureless",
    "near_fpa",
    "--eps",
    "0.001",
    "--offset",
    "0",
    "--n",
    "2048",
    "--generations",
    "5",
    "--replicas",
    "3",
    "--no-figures",
]


def rgflow(*args: str, timeout: float = 600, **kwargs) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("rgflow")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "rgflow.cli"]
    return subprocess.run(
        cmd + list(args),
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=kwargs.pop("cwd", None),
        env=kwargs.pop("env", None),
    )


@pytest.fixture(scope="module")
def small_scan(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("scan") / "out"
    res = rgflow("scan", *SMALL, "--out", str(out), "--workers", "1", "--quiet")
    assert res.returncode == 0, res.stderr
    (out.parent / "stdout.txt").write_text(res.stdout)
    return out


def test_small_scan_verdicts_are_the_exact_linear_result(small_scan):
    ds = scan_store.open_scan(small_scan / "results.nc")
    assert ds.sizes["point"] == 2 and ds.sizes["replica"] == 3
    for i in range(2):
        p = ds.isel(point=i)
        # contraction 1/sqrt2 within the replica interval (and the interval is tight)
        assert float(p.contraction_lo) <= 1 / math.sqrt(2) <= float(p.contraction_hi)
        assert float(p.contraction_hi) - float(p.contraction_lo) < 0.05
        assert float(p.contraction_predicted) == pytest.approx(1 / math.sqrt(2))
        assert str(p.verdict_fluctuations.values) == "stable"
        # distance to the set shrinks like the spread: log slope -ln(2)/2 per generation
        assert float(p.drift_distance_lo) < -math.log(2) / 2 < float(p.drift_distance_hi)
        assert str(p.verdict_fixed_window.values) == "stable"
        # five generations are no asymptotic regime: the verdict says so
        assert str(p.verdict.values) == "transient" and int(p.asymptotic) == 0
        assert float(p.drift_predicted) == pytest.approx(-math.log(2) / 2)
        assert int(p.pool_limited) == 0
    assert list(ds.verdict_class.values) == ["pressureless", "fpa"]
    # provenance inside the file
    assert ds.attrs["rgflow_version"] and ds.attrs["host"] and ds.attrs["start_time"]
    assert scan_spec.ScanSpec(
        **{
            k: tuple(v) if isinstance(v, list) else v
            for k, v in json.loads(ds.attrs["provenance"]).items()
        }
    )


def test_mean_offset_off_the_set_is_neutral(tmp_path):
    """A mean displacement off FPA (isotropic part) or off pressureless persists: the
    distance to the set stays constant while the fluctuations contract (exact recursion)."""
    out = tmp_path / "offset"
    res = rgflow(
        "scan",
        "--dims",
        "2",
        "--ensembles",
        "near_pressureless",
        "near_fpa",
        "--eps",
        "0.0005",
        "--offset",
        "0.02",
        "--n",
        "4096",
        "--generations",
        "6",
        "--replicas",
        "3",
        "--workers",
        "1",
        "--quiet",
        "--no-figures",
        "--out",
        str(out),
    )
    assert res.returncode == 0, res.stderr
    ds = scan_store.open_scan(out / "results.nc")
    assert list(ds.verdict_fixed_window.values) == ["neutral", "neutral"]
    assert list(ds.verdict.values) == ["transient", "transient"]
    assert list(ds.verdict_fluctuations.values) == ["stable", "stable"]
    assert np.all(np.abs(ds.drift_distance.values) < 0.02)
    assert list(ds.drift_predicted.values) == [0.0, 0.0]
    assert list(ds.offset.values) == [0.02, 0.02]


@pytest.mark.slow
def test_auto_generations_give_asymptotic_verdicts_d2(tmp_path):
    """Run to the asymptotic regime (60 generations in d = 2): a centred narrow ensemble
    approaches its set and settles on the O(eps^2) floor (stable); a mean offset persists
    (neutral): the exact recursion's answer, now from the asymptotic procedure."""
    out = tmp_path / "auto"
    res = rgflow(
        "scan", "--dims", "2", "--ensembles", "near_pressureless", "near_fpa", "--eps", "0.01",
        "--offset", "0", "0.05", "--n", "2048", "--generations", "auto", "--replicas", "3",
        "--workers", "1", "--quiet", "--no-figures", "--out", str(out),
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    ds = scan_store.open_scan(out / "results.nc")
    assert list(ds.generations.values) == [60] * 4
    assert np.all(ds.asymptotic.values == 1)
    by_offset = {float(o): [] for o in ds.offset.values}
    for i in range(ds.sizes["point"]):
        by_offset[float(ds.offset.values[i])].append(str(ds.verdict.values[i]))
    assert by_offset[0.0] == ["stable", "stable"]
    assert by_offset[0.05] == ["neutral", "neutral"]
    assert set(ds.axes.values) == {"fixed"}
    # the table shows the verdict and the window it rests on
    table = rgflow("show", str(out / "results.nc")).stdout
    window = f"{int(ds.window_start.values[0])}-{int(ds.window_end.values[0])}"
    assert int(ds.window_end.values[0]) == 60 and int(ds.window_start.values[0]) >= 40
    assert window in table and "neutral" in table


@pytest.mark.slow
def test_d3_random_axes_is_not_unstable_on_its_first_generations(tmp_path):
    """The first-wave scan called d = 3 FPA with random axes unstable from 12 generations.
    Run to 120: with axis-aligned normals the pool's early drift turns over.  That turnover
    lies past the trusted horizon of a heavy-tailed law at N = 4096 (rgflow.trust: the
    genealogy bound), so the verdict is pool-limited, never unstable, and names the route
    past the horizon; the raw series still shows the transient and its end."""
    out = tmp_path / "d3"
    res = rgflow(
        "scan", "--dims", "3", "--ensembles", "fpa_random_axes", "--eps", "0.01", "--offset",
        "0", "--n", "4096", "--generations", "120", "--replicas", "3", "--workers", "1",
        "--quiet", "--no-figures", "--out", str(out),
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    ds = scan_store.open_scan(out / "results.nc")
    p = ds.isel(point=0)
    assert str(p.verdict.values) == "pool-limited"
    assert str(p.trust_limited_by.values) == "genealogy"
    assert float(p.trusted_generations) < 12
    assert "tree route" in str(p.beyond_horizon.values)
    assert str(p.axes.values) == "disordered"
    # the pool's raw series (not a verdict): the early growth, then its turnover
    median = int(np.flatnonzero(ds["quantile"].values == 0.5)[0])
    curve = np.log(p["distance_fpa"].sel(pool="N").values[:, :, median]).mean(axis=0)
    assert curve[12] - curve[0] > 0.02 * 12
    assert 10 < int(np.argmax(curve)) < 60


def test_run_scan_dataset_is_readable_by_show_and_plot(tmp_path):
    """The notebook route: run_scan returns the Dataset; written to disk, the CLI reads it."""
    ds = scan_run.run_scan(dims=[2], ensembles=["near_fpa"], eps=[0.01], n=4096, generations=8,
                     replicas=2)
    for name in ("verdict", "detail", "asymptotic", "window_start", "window_end",
                 "trusted_generations", "landmark_final", "axes", "slope_late"):
        assert name in ds, name
        assert ds[name].attrs.get("description"), name
    assert list(ds.verdict.values) == ["transient", "transient"]  # 8 generations: no regime
    path = tmp_path / "results.nc"
    scan_store.write_results(path, ds)
    res = rgflow("show", str(path))
    assert res.returncode == 0 and "transient" in res.stdout, res.stderr
    res = rgflow("plot", str(path), "--kind", "summary", "--out", str(tmp_path / "figs"))
    assert res.returncode == 0, res.stderr
    assert list((tmp_path / "figs").glob("*.png"))


def test_pure_fpa_stays_on_fpa(tmp_path):
    out = tmp_path / "fpa"
    res = rgflow(
        "scan",
        "--dims",
        "2",
        "3",
        "--ensembles",
        "fpa_random_axes",
        "--eps",
        "0",
        "--offset",
        "0",
        "--n",
        "1024",
        "--generations",
        "4",
        "--replicas",
        "2",
        "--workers",
        "1",
        "--quiet",
        "--no-figures",
        "--out",
        str(out),
    )
    assert res.returncode == 0, res.stderr
    ds = scan_store.open_scan(out / "results.nc")
    assert float(ds["chi"].max()) < 1e-12
    assert np.all(ds["distance_final"].values < 1e-6)


def test_show_prints_the_table(small_scan):
    res = rgflow("show", str(small_scan / "results.nc"))
    assert res.returncode == 0, res.stderr
    assert "d=2 near_pressureless eps=0.001 N=2048" in res.stdout
    assert "0.707" in res.stdout and "transient" in res.stdout


def test_the_printed_table_gives_every_row_a_reason_and_an_uncertainty(small_scan):
    """What a user reads: the table ``rgflow scan`` printed and ``rgflow show`` prints (the
    same), one block per grid point with its verdict, the number that decided it, a reason in
    words and standard errors that match the results file."""
    printed = (small_scan.parent / "stdout.txt").read_text()
    shown = rgflow("show", str(small_scan / "results.nc")).stdout
    ds = scan_store.open_scan(small_scan / "results.nc")
    assert shown.strip() in printed
    found = table_blocks(printed)
    assert len(found) == ds.sizes["point"] == 2
    for i, block in enumerate(found):
        p = ds.isel(point=i)
        assert str(p.label.values) in block[0] and block[0].split()[-1] == str(p.verdict.values)
        reason = table_field(block, "reason")
        assert reason == str(p.reason.values) and len(reason.split()) >= 5
        assert table_field(block, "decided by").startswith(str(p.decided_by.values))
        numbers = table_field(block, "numbers")
        late = plus_minus(float(p.slope_late), float(p.slope_late_se), signed=True)
        assert f"contraction {plus_minus(float(p.contraction), float(p.contraction_se))}" in numbers
        assert f"late slope {late}/gen" in numbers
        assert re.search(r"± \d", numbers)
    assert "0.0000" not in printed


def test_same_command_resumes_and_skips_finished_runs(small_scan):
    before = (small_scan / "results.nc").stat().st_mtime
    res = rgflow("scan", *SMALL, "--out", str(small_scan), "--workers", "1", "--quiet")
    assert res.returncode == 0, res.stderr
    assert (small_scan / "results.nc").stat().st_mtime >= before


def test_a_rerun_says_what_it_reused(tmp_path, small_scan):
    out = tmp_path / "again"
    shutil.copytree(small_scan, out)
    total = len(list(finished_runs(out)))
    res = rgflow("scan", *SMALL, "--out", str(out), "--workers", "1")
    assert res.returncode == 0, res.stderr
    assert f"all {total} runs cached" in res.stdout
    sorted(finished_runs(out))[0].unlink()
    res = rgflow("scan", *SMALL, "--out", str(out), "--workers", "1")
    assert res.returncode == 0, res.stderr
    assert f"resuming: {total - 1} of {total} runs cached in the folder, 1 to run" in res.stdout


def test_kill_minus_9_and_resume_equals_uninterrupted(tmp_path, small_scan):
    out = tmp_path / "killed"
    exe = Path(sys.executable).with_name("rgflow")
    proc = subprocess.Popen(
        [str(exe), "scan", *SMALL, "--out", str(out), "--workers", "1", "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 300
    while time.time() < deadline:
        done = list(finished_runs(out)) if (out / "tasks").exists() else []
        if len(done) >= 3:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    finished = len(list(finished_runs(out)))
    assert 3 <= finished < 12, "the scan was not killed mid-way"
    res = rgflow("scan", *SMALL, "--out", str(out), "--workers", "1", "--quiet")
    assert res.returncode == 0, res.stderr
    resumed = xr.open_dataset(out / "results.nc", engine="h5netcdf").load()
    fresh = xr.open_dataset(small_scan / "results.nc", engine="h5netcdf").load()
    assert scan_store.same_results(resumed, fresh)


#: Slow enough (d = 3, 60 generations: about a second a run) that an interrupt sent after two
#: finished runs arrives while the others still run.
SLOWER = [{"2": "3", "2048": "16384", "5": "60"}.get(a, a) for a in SMALL]


@pytest.fixture(scope="module")
def slower_scan(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("slower") / "out"
    res = rgflow("scan", *SLOWER, "--out", str(out), "--workers", "1", "--quiet")
    assert res.returncode == 0, res.stderr
    return out


@pytest.mark.parametrize("workers", ["1", "2"])
def test_ctrl_c_stops_cleanly_and_resumes(tmp_path, slower_scan, workers):
    out = tmp_path / f"interrupted-{workers}"
    exe = Path(sys.executable).with_name("rgflow")
    proc = subprocess.Popen(
        [str(exe), "scan", *SLOWER, "--out", str(out), "--workers", workers, "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # a job started in the background of a non-interactive shell (as CI may run us)
        # inherits SIGINT ignored, and Python then installs no KeyboardInterrupt handler
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 300
    while time.time() < deadline:
        if (out / "tasks").exists() and len(list(finished_runs(out))) >= 2:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, ("the scan was not interrupted", proc.returncode, err)
    assert "interrupted; run the same command again to resume" in err
    assert "Traceback" not in err
    res = rgflow("scan", *SLOWER, "--out", str(out), "--workers", "1", "--quiet")
    assert res.returncode == 0, res.stderr
    resumed = xr.open_dataset(out / "results.nc", engine="h5netcdf").load()
    fresh = xr.open_dataset(slower_scan / "results.nc", engine="h5netcdf").load()
    assert scan_store.same_results(resumed, fresh)


def test_local_workers_and_dask_give_identical_results(tmp_path, small_scan):
    distributed = pytest.importorskip("dask.distributed")
    local2 = tmp_path / "two-workers"
    res = rgflow("scan", *SMALL, "--out", str(local2), "--workers", "2", "--quiet")
    assert res.returncode == 0, res.stderr
    reference = xr.open_dataset(small_scan / "results.nc", engine="h5netcdf").load()
    assert scan_store.same_results(
        xr.open_dataset(local2 / "results.nc", engine="h5netcdf").load(), reference
    )
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        out = tmp_path / "dask"
        res = rgflow(
            "scan", *SMALL, "--out", str(out), "--scheduler", cluster.scheduler_address, "--quiet"
        )
        assert res.returncode == 0, res.stderr
    remote = xr.open_dataset(out / "results.nc", engine="h5netcdf").load()
    assert scan_store.same_results(remote, reference)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["scan", "--bogus"], "unrecognized arguments"),
        (["scan", "--ensembles", "lognormal"], "ensembles: unknown 'lognormal'"),
        (["scan", "--eps", "5"], r"eps: must be in \[0, 1\]"),
        (["scan", "--dims", "4"], r"dims: must be in \[2, 3\]"),
        (["scan", "--replicas", "1"], r"replicas: must be in \[2, 64\]"),
        (["scan", "--generations", "0"], "generations: must be in"),
        (["scan", "--n", "3"], r"n: must be in \[16"),
        (["scan", "--schedules", "zigzag"], "schedules: unknown"),
        (["scan", "--modes", "lattice", "--n", "1000"], "n: lattice mode needs"),
        (["scan", "--ensembles", "staggered"], "staggered"),
        (["scan", "--generations", "x"], "expected 'auto' or an integer"),
        (["frobnicate"], "invalid choice"),
        (["show", "/nonexistent/file.nc"], "does not exist"),
    ],
)
def test_bad_input_exit_2_one_line_no_traceback(args, message):
    res = rgflow(*args)
    assert res.returncode == 2, (res.stdout, res.stderr)
    err = res.stderr.strip()
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    assert re.search(message, err), err


def test_bad_config_files(tmp_path):
    cases = {
        "unknown.toml": ('eps = [0.01]\ncolour = "red"\n', "unknown key 'colour'"),
        "type.toml": ('generations = "many"\n', "generations: expected 'auto' or an integer"),
        "list.toml": ("replicas = [2, 3]\n", "takes a single value"),
        "syntax.toml": ("eps = [0.01\n", "not valid TOML"),
        "range.toml": ("eps = [2.0]\n", r"eps: must be in \[0, 1\]"),
    }
    for name, (text, message) in cases.items():
        path = tmp_path / name
        path.write_text(text)
        res = rgflow("scan", "--config", str(path), "--out", str(tmp_path / "o"))
        assert res.returncode == 2, (name, res.stderr)
        assert re.search(message, res.stderr), (name, res.stderr)
        assert "Traceback" not in res.stderr


def test_config_file_is_used(tmp_path):
    path = tmp_path / "scan.toml"
    path.write_text(
        'dims = [2]\nensembles = ["near_fpa"]\neps = [0.001]\nn = [1024]\n'
        "generations = 3\nreplicas = 2\n"
    )
    out = tmp_path / "cfg"
    res = rgflow(
        "scan",
        "--config",
        str(path),
        "--out",
        str(out),
        "--workers",
        "1",
        "--quiet",
        "--no-figures",
    )
    assert res.returncode == 0, res.stderr
    ds = scan_store.open_scan(out / "results.nc")
    assert list(ds.label.values) == [
        "d=2 near_fpa eps=0.001 N=1024",
        "d=2 near_fpa eps=0.001 offset=0.01 N=1024",
    ]
    assert ds.sizes["generation"] == 4 and list(ds.offset.values) == [0.0, 0.01]


def test_unwritable_output_and_foreign_results(tmp_path, small_scan):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    res = rgflow("scan", *SMALL, "--out", str(blocker / "sub"))
    assert res.returncode == 2 and "out: cannot write" in res.stderr
    # the folder of another scan is never reused
    res = rgflow("scan", *SMALL[:-1], "--seed", "9", "--no-figures", "--out", str(small_scan))
    assert res.returncode == 2 and "different scan" in res.stderr


def test_truncated_or_foreign_results_file(tmp_path, small_scan):
    data = (small_scan / "results.nc").read_bytes()
    cut = tmp_path / "cut.nc"
    cut.write_bytes(data[: len(data) // 3])
    res = rgflow("show", str(cut))
    assert res.returncode == 2 and "truncated or not an rgflow scan result" in res.stderr
    other = tmp_path / "other.nc"
    xr.Dataset({"x": ("t", np.arange(3.0))}).to_netcdf(other, engine="h5netcdf")
    res = rgflow("show", str(other))
    assert res.returncode == 2 and "not an rgflow scan result" in res.stderr


def test_default_scan_parameters_cover_the_papers_questions():
    spec = scan_spec.validate_spec(scan_spec.ScanSpec())
    points = scan_spec.grid_points(spec)
    assert {p.dim for p in points} == {2, 3}
    assert {p.fixed_point_class for p in points} == {"pressureless", "fpa"}
    assert len({p.eps for p in points}) >= 3 and spec.replicas >= 3


def test_task_seeds_depend_on_physics_not_on_grid_order():
    a = scan_tasks.tasks_of(
        scan_spec.ScanSpec(dims=(2,), ensembles=("near_fpa", "near_pressureless"))
    )
    b = scan_tasks.tasks_of(scan_spec.ScanSpec(dims=(2,), ensembles=("near_pressureless",)))
    seeds_a = {t.key(): t.seed for t in a}
    assert all(seeds_a[t.key()] == t.seed for t in b)
    assert len({t.seed for t in a}) == len(a)


def test_verdict_classification_rules():
    assert scan_fit.classify(0.69, 0.72, 1.0) == "stable"
    assert scan_fit.classify(0.97, 1.03, 1.0) == "neutral"
    assert scan_fit.classify(1.1, 1.2, 1.0) == "unstable"
    assert scan_fit.classify(0.9, 1.02, 1.0) == "undecided"
    assert scan_fit.classify(float("nan"), 1.0, 1.0) == "undecided"


def test_environment_has_no_fastmath_kernels():
    # a guard on the project rule: fastmath silently breaks NaN checks
    for path in (REPO / "rgflow").rglob("*.py"):
        assert "fastmath=True" not in path.read_text(), path
    assert os.environ.get("NUMBA_FASTMATH") in (None, "0")
