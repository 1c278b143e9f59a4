"""The stability table (rgflow.stability.stability_table), its command line and its figure:
verdicts are rate_verdict of the numbers shown, the tree route takes over exactly where the
pool's horizon is the genealogy bound, a resumed table equals an uninterrupted one."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import sympy

from rgflow import verdicts as vd
from rgflow.cli import main
from rgflow.errors import InputError
from rgflow.files.netcdf import read_netcdf
from rgflow.plot import plot_stability_table
from rgflow.stability.table import EXACT_RATES, Case, row_key, stability_table

WIDTH_RATE = math.log(1.0 / math.sqrt(2.0))
CASES = (
    Case(2, "fpa_lab", "near_fpa", "width", None, (1e-6, 1e-3)),
    Case(2, "fpa_lab", "near_fpa", "distance", "isotropic", (1e-5, 1e-2), {"eps": 1e-8}),
    Case(2, "fpa_random_axes", "fpa_random_axes", "distance", None, (1e-6, 1e-3)),
)
SMALL = {"n": 4096, "generations": 12, "replicas": 3, "seed": 4, "tree_generations": 10,
         "tree_members": 128, "schedules": ("alternating", "random_direction")}


@pytest.fixture(scope="module")
def table():
    return stability_table(dims=(2,), cases=CASES, **SMALL)


def test_verdicts_are_rate_verdict_of_the_rates_and_routes_follow_the_horizon(table):
    assert table.sizes["row"] == 6
    for i in range(table.sizes["row"]):
        r = table.isel(row=i)
        # the tree route exactly where the pool's measured horizon ends before the window
        # (distance rows); its error is the jackknife over 16 groups of members (one run)
        tree = (str(r.observable.values) == "distance"
                and int(r.horizon) < int(table.attrs["generations"]))
        assert (str(r.route.values) == "tree") == tree
        assert int(r.verdict_replicas) == (16 if tree else 3)
        assert str(r.verdict.values) == vd.rate_verdict(float(r.rate), float(r.rate_error),
                                                         replicas=int(r.verdict_replicas))
    width = table.where(table.perturbation == "width", drop=True)
    np.testing.assert_allclose(width.rate.values, WIDTH_RATE, atol=0.01)
    assert set(width.verdict.values) == {"stable"}
    # a mean isotropic offset off FPA is neutral (exactly conserved by the join)
    iso = table.where(table.perturbation == "isotropic offset", drop=True)
    assert set(iso.verdict.values) == {"neutral"}
    cauchy = table.where(table.fixed_point == "fpa_random_axes", drop=True)
    assert set(cauchy.route.values) == {"tree"}


def test_exact_rates_are_symbolic_and_the_measured_rates_meet_them(table):
    from symbolic.stability import stability_summary

    summary = stability_summary()
    for name in ("d2_fpa", "d2_pressureless", "d3_fpa", "d3_pressureless"):
        factor = float(sympy.sympify(summary[name]["spread_factor_per_step"]))
        assert math.log(factor) == pytest.approx(EXACT_RATES[("fpa_lab", "width")], abs=1e-15)
    for i in range(table.sizes["row"]):
        r = table.isel(row=i)
        exact = float(r.exact_rate)
        if math.isfinite(exact):
            assert abs(float(r.rate) - exact) < 5 * float(r.rate_error) + 2e-3, (
                str(r.fixed_point.values), str(r.perturbation.values))


def test_a_resumed_table_equals_an_uninterrupted_one(table):
    done = {}
    first = stability_table(dims=(2,), cases=CASES[:1], on_row=done.__setitem__, **SMALL)
    assert set(done) == {row_key(CASES[0], s) for s in SMALL["schedules"]}
    resumed = stability_table(dims=(2,), cases=CASES, completed=done, **SMALL)
    for name in ("rate", "rate_error", "verdict", "route", "window_stop"):
        np.testing.assert_array_equal(resumed[name].values, table[name].values)
    np.testing.assert_array_equal(first.rate.values, table.rate.values[:2])


def test_figure_colours_are_the_rates_and_marks_the_verdicts(table):
    fig, ax = plot_stability_table(table)
    assert ax.figure is fig
    image = ax.images[0].get_array()
    rates = {(str(table.fixed_point[i].values), str(table.perturbation[i].values),
              str(table.schedule[i].values)): float(table.rate[i])
             for i in range(table.sizes["row"])}
    labels = [t.get_text() for t in ax.get_yticklabels()]
    columns = [t.get_text().replace(" ", "_") for t in ax.get_xticklabels()]
    for (point, perturbation, schedule), rate in rates.items():
        r = labels.index(f"d=2 {point}: {perturbation}")
        assert float(image[r, columns.index(schedule)]) == pytest.approx(rate)
    # one mark per row, drawn as a line of one point
    assert sum(1 for line in ax.lines if len(line.get_xdata()) == 1) == table.sizes["row"]


def test_bad_input_names_the_argument():
    with pytest.raises(InputError, match="dims"):
        stability_table(dims=(4,))
    with pytest.raises(InputError, match="schedules"):
        stability_table(schedules=("fixed",))
    with pytest.raises(InputError, match="tree_members"):
        stability_table(tree_members=8)


def test_cli_writes_the_table_with_provenance_and_resumes(tmp_path, capsys):
    out = tmp_path / "st"
    argv = ["stability", "--dims", "2", "--n", "256", "--generations", "6", "--replicas", "2",
            "--tree-generations", "8", "--tree-members", "64", "--out", str(out)]
    assert main(argv) == 0
    ds = read_netcdf(out / "stability.nc", "a stability table")
    assert (out / "stability_table.png").exists()
    assert ds.attrs["kind"] == "table"
    assert "rgflow_version" in ds.attrs and "git_commit" in ds.attrs
    assert json.loads(ds.attrs["parameters"])["n"] == 256
    for i in range(ds.sizes["row"]):
        # Student-t over the 2 replicas, or over the 16 jackknife groups of a tree row
        replicas = 16 if str(ds.route[i].values) == "tree" else 2
        assert int(ds.verdict_replicas[i]) == replicas
        assert str(ds.verdict[i].values) == vd.rate_verdict(float(ds.rate[i]),
                                                            float(ds.rate_error[i]),
                                                            replicas=replicas)
    # drop rows from the checkpoint, as a kill would: the rerun recomputes only those
    checkpoint = json.loads((out / "rows.json").read_text())
    kept = dict(list(checkpoint["rows"].items())[:5])
    (out / "rows.json").write_text(json.dumps({**checkpoint, "rows": kept}))
    capsys.readouterr()
    assert main(argv + ["--no-figures"]) == 0
    assert "resuming: 5 rows" in capsys.readouterr().out
    again = read_netcdf(out / "stability.nc", "a stability table")
    np.testing.assert_array_equal(again.rate.values, ds.rate.values)
    # other parameters in the same folder: a one-line error, exit 2
    assert main(argv[:-2] + ["--seed", "5", "--out", str(out)]) == 2
    assert "other parameters" in capsys.readouterr().err


def test_cli_bad_input_exits_2(tmp_path, capsys):
    assert main(["stability", "--n", "3", "--out", str(tmp_path)]) == 2
    assert "--n" in capsys.readouterr().err


def test_every_row_has_its_reason_and_the_report_asks_for_more_replicas(table):
    from rgflow.report import stability_report

    for i in range(table.sizes["row"]):
        r = table.isel(row=i)
        assert str(r.reason.values) == vd.rate_verdict_reason(
            float(r.rate), float(r.rate_error), replicas=int(r.verdict_replicas))
    # a row that two replicas leave neutral (README example 6 before its fix)
    few = table.isel(row=[0]).copy(deep=True)
    few["rate"][0], few["rate_error"][0] = -0.344, 0.008
    few["verdict"][0] = vd.rate_verdict(-0.344, 0.008, replicas=2)
    few["reason"] = ("row", np.array([vd.rate_verdict_reason(-0.344, 0.008, replicas=2)]))
    text = stability_report(few)
    assert "neutral" in text and "-> more replicas needed to decide" in text
    assert "3 replicas (threshold 9.92) would give stable" in text
    assert "more replicas needed" not in stability_report(table)  # 3 replicas decide these


def test_rows_of_a_checkpoint_without_reasons_get_theirs(table):
    """A checkpoint written before rows carried a reason resumes, each row with its reason."""
    done = {}
    stability_table(dims=(2,), cases=CASES[:1], on_row=done.__setitem__, **SMALL)
    old = {key: {k: v for k, v in rec.items() if k != "reason"} for key, rec in done.items()}
    resumed = stability_table(dims=(2,), cases=CASES[:1], completed=old, **SMALL)
    for i in range(resumed.sizes["row"]):
        r = resumed.isel(row=i)
        assert str(r.reason.values) == vd.rate_verdict_reason(
            float(r.rate), float(r.rate_error), replicas=int(r.verdict_replicas))
