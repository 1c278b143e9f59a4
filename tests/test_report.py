"""The plain-text reports (``rgflow.report``) against the Datasets they describe."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rgflow.homogenize.batch import homogenize_ensemble
from rgflow.numbers import plus_minus
from rgflow.report import homogenize_report, verdict_table
from rgflow.scan import run_scan
from tests.helpers import table_blocks as blocks
from tests.helpers import table_field as field


@pytest.fixture(scope="module")
def scan():
    return run_scan(dims=[2], ensembles=["near_fpa", "gaussian"], eps=[0.01], offset=[0.0],
                    n=256, generations=4, replicas=2)  # fmt: skip


def _rows(table: str, n_points: int) -> list[str]:
    """The format-1 table's rows (a header, a rule, one line per point)."""
    lines = table.splitlines()
    assert set(lines[1]) == {"-"}
    return lines[2 : 2 + n_points]


def test_every_point_has_its_verdict_reason_and_the_number_that_decided_it(scan):
    table = verdict_table(scan)
    found = blocks(table)
    assert len(found) == scan.sizes["point"]
    for i, block in enumerate(found):
        p = scan.isel(point=i)
        head = block[0].split()
        assert head[0] == str(i + 1) and head[-1] == str(p.verdict.values)
        assert str(p.label.values) in block[0]  # the full label
        assert field(block, "reason") == str(p.reason.values) != ""
        decided = field(block, "decided by")
        assert decided.startswith(str(p.decided_by.values))
        # an uncertainty on every row: the contraction's standard error, as stored
        contraction = plus_minus(float(p.contraction), float(p.contraction_se))
        if np.isfinite(p.contraction_se):
            assert f"contraction {contraction}" in field(block, "numbers")
        if float(p.trusted_generations) > 0:  # a point trusted for no generation has no fit
            assert "±" in " ".join(block)


def test_small_numbers_keep_their_size_and_missing_ones_show_as_dash(scan):
    changed = scan.copy(deep=True)
    changed["slope_late"].values[0] = 3.17e-09
    changed["slope_late_se"].values[0] = 4.9e-09
    changed["window_start"].values[0], changed["window_end"].values[0] = 1.0, 4.0
    table = verdict_table(changed)
    assert "late slope +3.17e-09 ± 4.9e-09/gen" in field(blocks(table)[0], "numbers")
    assert "0.0000" not in table and "nan" not in table.lower()


def test_labels_are_never_cut_and_points_have_physical_names(scan):
    changed = scan.copy(deep=True)
    long = "d=2 near_pressureless eps=0.001 offset=0.01 N=32768 schedule=random_direction"
    changed = changed.assign_coords(label=("point", [long] + list(scan.label.values[1:])))
    changed["landmark_nearest"].values[0] = "diagonal_fpa"
    table = verdict_table(changed)
    block = blocks(table)[0]
    assert long in block[0]
    assert "nearest named point: FPA at 45 deg" in field(block, "numbers")
    assert "diagonal_fpa" not in table and "lab_fpa" not in table


def test_verdict_table_follows_the_data(scan):
    changed = scan.copy(deep=True)
    changed["verdict"].values[0] = "unstable"
    changed["reason"].values[0] = "a reason of its own"
    block = blocks(verdict_table(changed))[0]
    assert block[0].split()[-1] == "unstable"
    assert field(block, "reason") == "a reason of its own"
    assert blocks(verdict_table(scan))[0][0].split()[-1] == str(scan.verdict.values[0])


def test_verdict_table_of_a_file_before_reasons_shows_its_detail(scan):
    old = scan.drop_vars(["reason", "decided_by", "decided_value", "decided_se",
                          "decided_lo", "decided_hi", "decided_rule"])
    for block, detail in zip(blocks(verdict_table(old)), old.detail.values, strict=True):
        assert field(block, "reason") == str(detail)
        assert field(block, "decided by") == "-"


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
