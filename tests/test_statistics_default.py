"""``run_pool``'s default statistics: quantiles of a stride subsample, with the sample size and
the standard error of each quantile's level stated in the Dataset; ``statistics="exact"``
keeps every member.  The verdicts of a default-scan subset do not change beyond their stated
uncertainties when its statistics come from a subsample (here 4x smaller than the pool, a
harsher test than the default's 65536 members, which cover the default scan's whole pool)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rgflow.errors import InputError
from rgflow.pool import result as pool_result
from rgflow.pool import run_pool
from rgflow.pool import setup as pool_setup
from rgflow.pool import statistics as pst
from rgflow.pool import statistics as st
from rgflow.pool import step as pl
from rgflow.scan import run as scan_run
from rgflow.scan import spec as scan_spec
from rgflow.scan import tasks as scan_tasks


def test_subsample_statistics_are_those_of_the_stride_subsample(monkeypatch):
    monkeypatch.setattr(st, "SUBSAMPLE_MEMBERS", 1000)
    n = 4099
    for dim in (2, 3):
        sub = run_pool(dim, "gaussian", n, 2, seed=4)
        kept = {}
        exact = run_pool(
            dim, "gaussian", n, 2, seed=4, statistics="exact",
            on_generation=lambda g, rows, kept=kept: kept.setdefault(g, rows.copy()),
        )  # fmt: skip
        assert np.array_equal(sub.rows, exact.rows)  # the population does not depend on it
        step = st.subsample_stride(n, 1000)
        assert sub.stats.attrs["statistics"] == "subsample"
        assert sub.stats.attrs["statistics_members"] == len(range(0, n, step)) <= 1000
        errors = json.loads(sub.stats.attrs["quantile_level_error"])
        levels = pst.QUANTILES
        assert np.allclose(errors, np.sqrt(levels * (1 - levels) * (1 - 820 / n) / 820))
        assert exact.stats.attrs["statistics_members"] == n
        assert json.loads(exact.stats.attrs["quantile_level_error"]) == [0.0] * 7
        for g in (1, 2):
            normal = pl.schedule_normal("alternating", dim, g, 4)
            nxt = pl.schedule_normal("alternating", dim, g + 1, 4)
            want = pst.population_statistics(
                np.ascontiguousarray(kept[g][::step]), dim, normal, nxt
            )
            for name in pool_result.QUANTILE_VARIABLES:
                assert np.array_equal(sub.stats[name].values[g], want[name]), name
            got = exact.stats["chi"].values[g]
            assert np.array_equal(got, pst.population_statistics(kept[g], dim, normal, nxt)["chi"])


def test_statistics_option_is_checked():
    with pytest.raises(InputError, match="statistics"):
        run_pool(2, "gaussian", 64, 1, seed=0, statistics="approximate")


def test_default_is_exact_up_to_the_subsample_size():
    res = run_pool(2, "gaussian", 4096, 2, seed=1)
    assert res.stats.attrs["statistics_members"] == 4096
    exact = run_pool(2, "gaussian", 4096, 2, seed=1, statistics="exact")
    for name in pool_result.QUANTILE_VARIABLES:
        assert np.array_equal(res.stats[name].values, exact.stats[name].values)


def _scan(monkeypatch, statistics: str, members: int):
    monkeypatch.setattr(pool_setup, "DEFAULT_STATISTICS", statistics)
    monkeypatch.setattr(st, "SUBSAMPLE_MEMBERS", members)
    return scan_run.run_scan(
        dims=[2], ensembles=["near_pressureless", "near_fpa", "fpa_random_axes"],
        eps=[0.01], offset=[0.0, 0.01], escalate=0,
    )  # fmt: skip


def test_default_scan_subset_verdicts_unchanged_by_subsample_statistics(monkeypatch):
    """Default-scan points (d = 2, eps = 0.01, both offsets, N = 32768, auto generations,
    4 replicas, the same seeds): statistics of 8192 members of the N pool against every
    member.  The verdicts agree and the fitted rates within their stated uncertainties."""
    exact = _scan(monkeypatch, "exact", st.SUBSAMPLE_MEMBERS)
    sub = _scan(monkeypatch, "subsample", 8192)
    _assert_same_verdicts(exact, sub)
    assert list(sub.verdict_fluctuations.values) == list(exact.verdict_fluctuations.values)


def _assert_same_verdicts(exact, sub) -> None:
    """Verdicts and rate classes equal; contraction and drift within the exact run's 95 %
    interval width."""
    assert list(sub.verdict.values) == list(exact.verdict.values)
    assert list(sub.verdict_class.values) == list(exact.verdict_class.values)
    for name in ("contraction", "drift_distance"):
        a, b = exact[name].values, sub[name].values
        width = exact[f"{name}_hi"].values - exact[f"{name}_lo"].values  # 95 % interval
        finite = np.isfinite(a) & np.isfinite(b)
        assert np.all(np.abs(a - b)[finite] <= width[finite]), name


def _scan_d3(monkeypatch, statistics: str, members: int):
    monkeypatch.setattr(pool_setup, "DEFAULT_STATISTICS", statistics)
    monkeypatch.setattr(st, "SUBSAMPLE_MEMBERS", members)
    return scan_run.run_scan(
        dims=[3], ensembles=["near_pressureless", "near_fpa", "fpa_random_axes"],
        eps=[0.01], offset=[0.0], escalate=0,
    )  # fmt: skip


def test_default_scan_d3_subset_verdicts_unchanged_by_subsample_statistics(monkeypatch):
    """The d = 3 counterpart (eps = 0.01, offset 0, N = 32768, auto generations: 120,
    4 replicas): statistics of 8192 members against every member.  In the default scan itself
    only escalated runs (4N = 131072 members) are subsampled, and by 2 only."""
    exact = _scan_d3(monkeypatch, "exact", st.SUBSAMPLE_MEMBERS)
    sub = _scan_d3(monkeypatch, "subsample", 8192)
    _assert_same_verdicts(exact, sub)


def test_default_scan_pools_are_within_the_exact_subsample():
    """The default scan's pools (N and N / 4) have every member in their statistics under the
    default: the subsample only acts above ``SUBSAMPLE_MEMBERS``."""
    spec = scan_spec.validate_spec(scan_spec.ScanSpec())
    sizes = {task.n for task in scan_tasks.tasks_of(spec)}
    assert max(sizes) <= st.SUBSAMPLE_MEMBERS
    res = run_pool(3, "gaussian", max(sizes), 1, seed=0)
    assert res.stats.attrs["statistics_members"] == max(sizes)
