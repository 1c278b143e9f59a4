"""``rgflow homogenize``, the batch API and its results file, against ``homogenize`` directly."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr
from numpy.testing import assert_allclose

from rgflow import cli
from rgflow import ensembles as ens
from rgflow import representation as rep
from rgflow.errors import InputError
from rgflow.homogenize.batch import homogenize_ensemble
from rgflow.homogenize.dataset import rule_error_summary
from rgflow.homogenize.files import RESULTS_NAME, load_field, read_results
from rgflow.homogenize.solve import hierarchical_rule, homogenize
from rgflow.scan import spec as scan_spec

NUMBER = r"[-+]?(?:\d+\.?\d*(?:e[-+]?\d+)?|nan|inf)"


def _field(dim, ensemble, side, seed, **params):
    """The direct route: the lattice mode's draw of this seed, as full p."""
    rows = ens.draw_ensemble(dim, ensemble, side**dim, seed, grid_shape=(side,) * dim, **params)
    return rep.rows_to_p(rows.reshape((-1,) + rows.shape[-2:])).reshape((side,) * dim + (dim,) * 4)


def _seed(dim, ensemble, side, seed, replica, **params):
    name = ens.ensemble(ensemble).offset_parameter or ""
    eps, offset = params.get("eps", 0.0), params.get(name, 0.0)
    point = scan_spec.GridPoint(dim, ensemble, eps, offset, side**dim, "alternating", "lattice")
    return scan_spec.Task(point, 0, replica, 0, seed).seed


def _run(argv, capsys):
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def _value(out: str, pattern: str) -> float:
    m = re.search(pattern + r"\s*(" + NUMBER + ")", out)
    assert m, f"{pattern!r} not in output:\n{out}"
    return float(m.group(1))


def _rows_after(out: str, title: str) -> np.ndarray:
    lines = out.splitlines()
    k = lines.index(title) + 1
    rows = []
    while k < len(lines) and lines[k].strip().startswith("["):
        rows.append([float(x) for x in lines[k].strip().strip("[]").split(",")])
        k += 1
    return np.array(rows)


def test_one_ensemble_field_prints_the_direct_solve(capsys):
    seed = _seed(2, "near_fpa", 8, 3, 0, eps=0.05)
    field = _field(2, "near_fpa", 8, seed, eps=0.05)
    exact, rule = homogenize(field), hierarchical_rule(field)
    code, out, _ = _run(
        ["homogenize", "--ensemble", "near_fpa", "--eps", "0.05", "--side", "8", "--seed", "3"],
        capsys,
    )
    assert code == 0
    assert _value(out, r"effective constraints:") == exact.n_effective == 1
    assert _value(out, r"\|P_eff - P_rule\| =") == pytest.approx(exact.distance_to(rule), 1e-9)
    assert _value(out, r"singular values:") == pytest.approx(exact.singular_values[0], 1e-6)
    assert _value(out, r"nullity") == exact.nullity
    p_rows = _rows_after(out, "p_eff (Mandel rows):")
    assert_allclose(p_rows, rep.canonical_rows(rep.p_to_rows(exact.p)[None])[0], atol=1e-9)
    rule_rows = _rows_after(out, "rule p (Mandel rows):")
    assert_allclose(rule_rows, rep.canonical_rows(rep.p_to_rows(rule)[None])[0], atol=1e-9)
    assert _value(out, r"chi: exact") == pytest.approx(float(rep.isotropic_fraction(exact.p)), 1e-8)


def test_batch_table_and_mean_standard_error(capsys, tmp_path):
    params = {"isotropic": 0.02, "eps": 0.1}
    distances = []
    for r in range(3):
        field = _field(2, "fpa_random_axes", 4, _seed(2, "fpa_random_axes", 4, 5, r, **params),
                       **params)  # fmt: skip
        distances.append(homogenize(field).distance_to(hierarchical_rule(field)))
    argv = ["homogenize", "--ensemble", "fpa_random_axes", "--side", "4", "--replicas", "3",
            "--seed", "5", "--eps", "0.1", "--isotropic", "0.02", "--out", str(tmp_path),
            "--no-figures"]  # fmt: skip
    code, out, _ = _run(argv, capsys)
    assert code == 0
    table = [line.split() for line in out.splitlines() if re.match(r"^\s+\d+\s+\d+\s", line)]
    assert_allclose([float(row[4]) for row in table], distances, rtol=1e-9)
    m = re.search(rf"mean ({NUMBER}) \+- ({NUMBER}) \(standard error\) over 3 replicas", out)
    assert m, out
    assert float(m.group(1)) == pytest.approx(np.mean(distances), 1e-9)
    assert float(m.group(2)) == pytest.approx(np.std(distances, ddof=1) / math.sqrt(3), 1e-9)
    ds = read_results(tmp_path / RESULTS_NAME)
    assert ds.attrs["homogenize_format"] == "rgflow-homogenize-1"
    assert ds.attrs["seed"] == 5
    provenance = json.loads(ds.attrs["provenance"])
    assert provenance["ensemble"] == "fpa_random_axes" and provenance["side"] == 4
    assert provenance["ensemble_params"] == {"isotropic": 0.02, "eps": 0.1}
    assert ds.attrs["rgflow_version"] and ds.attrs["start_time"] and ds.attrs["workers"] == 1
    for name in ds.data_vars:
        assert ds[name].attrs["description"] and "units" in ds[name].attrs, name
    assert_allclose(ds.rule_distance.values, distances, rtol=1e-12)
    assert ds.replica_seed.values.tolist() == [
        _seed(2, "fpa_random_axes", 4, 5, r, **params) for r in range(3)
    ]


def test_replica_field_is_the_lattice_modes_field():
    from rgflow.pool import run_pool

    ds = homogenize_ensemble(2, "near_pressureless", 8, replicas=2, seed=11, eps=0.02)
    first = []

    def keep(generation, rows):
        if generation == 0:
            first.append(rows.copy())

    seed = int(ds.replica_seed[1])
    run_pool(2, "near_pressureless", 64, 1, seed=seed, mode="lattice", eps=0.02, on_generation=keep)
    field = _field(2, "near_pressureless", 8, int(ds.replica_seed[1]), eps=0.02)
    lattice = rep.rows_to_p(first[0].reshape(-1, 1, 3)).reshape(field.shape)
    assert_allclose(field, lattice, atol=1e-14)
    assert float(ds.rule_distance[1]) == pytest.approx(
        homogenize(field).distance_to(hierarchical_rule(field)), 1e-12
    )


def test_d3_field_file_results_and_figures(capsys, tmp_path):
    field = _field(3, "gaussian", 2, 7)
    path = tmp_path / "field.npy"
    np.save(path, field)
    exact, rule = homogenize(field), hierarchical_rule(field)
    code, out, _ = _run(["homogenize", "--field", str(path), "--out", str(tmp_path / "o")], capsys)
    assert code == 0
    assert _value(out, r"effective constraints:") == exact.n_effective == 3
    assert _value(out, r"\|P_eff - P_rule\| =") == pytest.approx(exact.distance_to(rule), 1e-9)
    with xr.open_dataset(tmp_path / "o" / RESULTS_NAME, engine="h5netcdf") as handle:
        ds = handle.load()
    assert ds.attrs["field_file"] == str(path.resolve())
    assert ds.attrs["method"] == "staggered" and ds.attrs["cells"] == 8
    assert_allclose(ds.projector_effective.values[0], exact.projector, atol=1e-12)
    assert_allclose(ds.projector_rule.values[0], rep.projector(rule), atol=1e-12)
    assert (tmp_path / "o" / "figures" / "solution_map.png").stat().st_size > 1000


def test_count_other_than_c_is_kept_and_the_distance_is_nan(capsys):
    ds = homogenize_ensemble(3, "gaussian", 2, replicas=2, seed=0, stencil="centred")
    exact = homogenize(_field(3, "gaussian", 2, int(ds.replica_seed[0])), stencil="centred")
    assert exact.n_effective != 3
    assert ds.n_effective.values.tolist()[0] == exact.n_effective
    assert np.isnan(ds.rule_distance.values).all() and np.isnan(ds.chi_exact.values).all()
    assert np.isfinite(ds.chi_rule.values).all()
    summary = rule_error_summary(ds)
    assert summary["n"] == 0 and summary["n_excluded"] == 2 and ds.attrs["n_excluded"] == 2
    argv = ["homogenize", "--dim", "3", "--ensemble", "gaussian", "--side", "2", "--stencil",
            "centred"]  # fmt: skip
    code, out, _ = _run(argv, capsys)
    assert code == 0 and "no block constraint" in out
    assert math.isnan(_value(out, r"\|P_eff - P_rule\| ="))


def test_grid_without_the_rule_still_solves(capsys, tmp_path):
    field = np.concatenate([_field(2, "gaussian", 4, 1), _field(2, "gaussian", 4, 2)[:2]])
    path = tmp_path / "f6x4.npy"
    np.save(path, field)  # 6 x 4 cells: no L^d grid of side 2^k
    code, out, _ = _run(["homogenize", "--field", str(path)], capsys)
    assert code == 0
    assert math.isnan(_value(out, r"\|P_eff - P_rule\| ="))
    assert "rule p (Mandel rows):\n  (none)" in out
    assert _value(out, r"effective constraints:") == homogenize(field).n_effective


def test_workers_give_the_same_dataset():
    one = homogenize_ensemble(2, "gaussian", 4, replicas=2, seed=2)
    two = homogenize_ensemble(2, "gaussian", 4, replicas=2, seed=2, workers=2)
    assert two.attrs["workers"] == 2
    for name in ("rule_distance", "projector_effective", "n_effective", "chi_exact"):
        assert_allclose(one[name].values, two[name].values, rtol=0, atol=0)


def _bad_field(tmp_path, kind):
    path = tmp_path / f"{kind}.npy"
    if kind == "shape":
        np.save(path, np.zeros((4, 4, 2, 2, 2)))
    elif kind == "nan":
        f = _field(2, "gaussian", 4, 0)
        f[1, 2] = np.nan
        np.save(path, f)
    elif kind == "text":
        path.write_text("not an array")
    return path


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--ensemble", "near_fpa", "--side", "6"], "power of 2"),
        (["--ensemble", "nope"], "ensemble"),
        (["--ensemble", "near_fpa", "--offset", "0.1"], "offset"),
        (["--ensemble", "gaussian", "--replicas", "0"], "replicas"),
        ([], "--ensemble NAME or --field"),
        (["--ensemble", "gaussian", "--field", "x.npy"], "not both"),
        (["--field", "missing.npy"], "missing.npy"),
        (["--ensemble", "gaussian", "--method", "airy", "--dim", "3", "--side", "2"], "airy"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys):
    code, out, err = _run(["homogenize", *argv], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and message in err, err


@pytest.mark.parametrize("kind", ["shape", "nan", "text"])
def test_bad_field_files_name_the_file(kind, tmp_path, capsys):
    path = _bad_field(tmp_path, kind)
    with pytest.raises(InputError, match=re.escape(str(path))):
        load_field(path)
    code, _, err = _run(["homogenize", "--field", str(path)], capsys)
    assert code == 2 and str(path) in err and len(err.strip().splitlines()) == 1


def test_real_entry_point_exit_codes(tmp_path):
    ok = subprocess.run(
        [sys.executable, "-m", "rgflow.cli", "homogenize", "--ensemble", "gaussian", "--side", "4"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert ok.returncode == 0 and "|P_eff - P_rule|" in ok.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "rgflow.cli", "homogenize", "--side", "4"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert bad.returncode == 2 and bad.stderr.startswith("rgflow: error:")


def test_dask_scheduler_gives_the_same_dataset():
    distributed = pytest.importorskip("dask.distributed")
    one = homogenize_ensemble(2, "gaussian", 4, replicas=2, seed=2)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        remote = homogenize_ensemble(
            2, "gaussian", 4, replicas=2, seed=2, scheduler=cluster.scheduler_address
        )
    assert remote.attrs["scheduler"] == cluster.scheduler_address
    for name in ("rule_distance", "projector_effective", "n_effective", "chi_exact"):
        assert_allclose(one[name].values, remote[name].values, rtol=0, atol=0)


def test_several_sides_one_file_and_the_error_figure(capsys, tmp_path):
    argv = ["homogenize", "--ensemble", "near_fpa", "--eps", "0.1", "--side", "4", "8",
            "--replicas", "2", "--seed", "1", "--out", str(tmp_path)]  # fmt: skip
    code, out, _ = _run(argv, capsys)
    assert code == 0
    ds = read_results(tmp_path / RESULTS_NAME)
    assert ds.side.values.tolist() == [4, 8] and ds.attrs["sides"].tolist() == [4, 8]
    means = re.findall(rf"mean ({NUMBER}) \+-", out)
    for k, side in enumerate((4, 8)):
        alone = homogenize_ensemble(2, "near_fpa", side, replicas=2, seed=1, eps=0.1)
        assert_allclose(ds.rule_distance.values[k], alone.rule_distance.values, rtol=1e-12)
        assert_allclose(ds.replica_seed.values[k], alone.replica_seed.values)
        assert float(means[k]) == pytest.approx(float(alone.rule_distance.mean()), 1e-9)
    from rgflow.homogenize.dataset import split_sides

    parts = split_sides(ds)
    assert [p.attrs["side"] for p in parts] == [4, 8]
    assert json.loads(parts[1].attrs["provenance"])["side"] == 8
    assert (tmp_path / "figures" / "rule_error.png").stat().st_size > 1000
