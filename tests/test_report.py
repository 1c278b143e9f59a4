"""The plain-text reports (``rgflow.report``) against the Datasets they describe."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rgflow.homogenize.batch import homogenize_ensemble
from rgflow.report import homogenize_report, verdict_table
from rgflow.scan import run_scan


@pytest.fixture(scope="module")
def scan():
    return run_scan(dims=[2], ensembles=["near_fpa", "gaussian"], eps=[0.01], offset=[0.0],
                    n=256, generations=4, replicas=2)  # fmt: skip


def _rows(table: str, n_points: int) -> list[str]:
    lines = table.splitlines()
    assert set(lines[1]) == {"-"}
    return lines[2 : 2 + n_points]


def test_verdict_table_has_one_row_per_point_with_its_verdict_and_numbers(scan):
    rows = _rows(verdict_table(scan), scan.sizes["point"])
    for row, label, verdict, contraction in zip(
        rows, scan.label.values, scan.verdict.values, scan.contraction.values, strict=True
    ):
        assert row.startswith(str(label)[:50])
        assert row.split()[-1] == str(verdict)
        # a point trusted for no generation (a heavy-tailed law at N = 256: rgflow.trust) has
        # no contraction, shown as '-'
        shown = f"{float(contraction):11.3f}".strip() if np.isfinite(contraction) else "-"
        assert shown in row.split()


def test_verdict_table_marks_missing_numbers_and_follows_the_data(scan):
    # a point without a turnover or invariant set shows '-', never 'nan'
    table = verdict_table(scan)
    assert "nan" not in table.lower()
    changed = scan.copy(deep=True)
    changed["verdict"].values[0] = "unstable"
    assert _rows(verdict_table(changed), 1)[0].split()[-1] == "unstable"
    assert _rows(table, 1)[0].split()[-1] == str(scan.verdict.values[0])


def test_verdict_table_of_a_format_1_file_shows_the_fixed_window_fits(scan):
    old = scan.drop_vars(["slope_late"])
    rows = _rows(verdict_table(old), old.sizes["point"])
    limited = old.pool_limited.values
    for row, lim in zip(rows, limited, strict=True):
        assert ("LIM" if lim else "ok") in row.split()


def test_results_carry_the_rules_of_the_verdict_modules(scan):
    from rgflow import verdicts
    from rgflow.scan import fit

    assert scan.attrs["verdict_rules"] == verdicts.RULES
    assert scan.attrs["fixed_window_rules"] == fit.FIXED_WINDOW_RULES
    assert "Trusted horizon" in verdicts.RULES
    assert set(scan.verdict.values) <= set(verdicts.VERDICTS)


def test_homogenize_report_one_field_and_a_batch():
    one = homogenize_ensemble(2, "near_fpa", 4, replicas=1, seed=0, eps=0.05)
    text = homogenize_report(one)
    r = one.isel(replica=0)
    assert f"effective constraints: {int(r.n_effective)}" in text
    assert f"{float(r.rule_distance):.10g}" in text
    batch = homogenize_ensemble(2, "near_fpa", 4, replicas=3, seed=0, eps=0.05)
    lines = homogenize_report(batch).splitlines()
    table = [line for line in lines if line.split() and line.split()[0].isdigit()]
    assert len(table) == 3
    values = batch.rule_distance.values
    mean = float(np.nanmean(values))
    se = float(np.nanstd(values, ddof=1) / math.sqrt(np.isfinite(values).sum()))
    assert f"mean {mean:.10g} +- {se:.10g}" in lines[-1]
