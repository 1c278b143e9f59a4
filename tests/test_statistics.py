"""Per-generation statistics: the fused pass equals the separate pass, every path is exact, and
the two-sided keys keep full relative precision near both invariant sets and the median."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import rgflow as rg
from rgflow import ensembles as ens
from rgflow import representation as rep
from rgflow.pool import statistics as pst
from rgflow.pool import statistics as rst
from rgflow.pool import step as pl
from tests.helpers import random_q


def _nearest_rank(values: np.ndarray) -> np.ndarray:
    k = np.floor(pst.QUANTILES * (len(values) - 1) + 0.5).astype(int)
    return np.sort(values)[k]


def _assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        assert_array_equal(np.asarray(a[key]), np.asarray(b[key]), err_msg=key)


CASES = [
    (2, "near_fpa", {"eps": 0.01}),
    (2, "near_pressureless", {"eps": 0.001, "offset": 0.0}),
    (2, "fpa_random_axes", {"isotropic": 0.1}),
    (2, "gaussian", {}),
]  # d = 3 has no fused kernel: pool_generation_with_statistics runs the two one after the other


@pytest.mark.parametrize(("dim", "ensemble", "params"), CASES)
@pytest.mark.parametrize("n", [3000, 20011])
def test_fused_statistics_equal_the_separate_pass(dim, ensemble, params, n):
    """Same rows as ``pool_generation``, statistics bit-identical to ``population_statistics``
    of the new rows (n = 3000: the flag sample is the population; 20011: a stride sample)."""
    rows = ens.draw_ensemble(dim, ensemble, n, 5, None, **params)
    for generation in (1, 2, 3):
        normal = pl.schedule_normal("alternating", dim, generation, 5)
        nxt = pl.schedule_normal("alternating", dim, generation + 1, 5)
        new, counts, fused = pl.pool_generation_with_statistics(
            rows, dim, generation, 5, normal, nxt
        )
        plain, _ = pl.pool_generation(rows, dim, generation, 5, normal)
        assert_array_equal(new, plain)
        _assert_same(fused, pst.population_statistics(new, dim, normal, nxt))
        rows = new


def test_large_d2_populations_take_the_separate_pass(monkeypatch):
    """Above ``FUSED_MAX_N_D2`` the join and the separate pass run one after the other: the
    same rows and statistics as the fused kernel."""
    rows = ens.draw_ensemble(2, "near_fpa", 10000, 3, None, eps=0.02)
    fused = pl.pool_generation_with_statistics(rows, 2, 1, 3, 0, 1)
    monkeypatch.setattr(pl, "FUSED_MAX_N_D2", 5000)
    split = pl.pool_generation_with_statistics(rows, 2, 1, 3, 0, 1)
    assert_array_equal(split[0], fused[0])
    _assert_same(split[2], fused[2])


def test_oblique_normals_fused_equals_separate():
    rows = ens.draw_ensemble(2, "gaussian", 9000, 1, None)
    normal = pl.schedule_normal("random_direction", 2, 1, 3)
    nxt = pl.schedule_normal("random_direction", 2, 2, 3)
    new, _, fused = pl.pool_generation_with_statistics(rows, 2, 1, 3, normal, nxt)
    _assert_same(fused, pst.population_statistics(new, 2, normal, nxt))


def test_missed_prediction_falls_back_to_an_exact_second_pass(monkeypatch):
    """With no bins predicted, both paths need the second pass and still give the same exact
    quantiles as with a good prediction."""
    real = rst._flags_from_sample

    def predict_nothing(keys, ranks, n):
        binning, flags = real(keys, ranks, n)  # the fitted window, no bin flagged
        return binning, np.zeros_like(flags)

    for dim in (2, 3):
        rows = ens.draw_ensemble(dim, "gaussian", 12000, 2, None)
        good = pl.pool_generation_with_statistics(rows, dim, 1, 2, 0, 1)[2]
        with monkeypatch.context() as m:
            m.setattr(rst, "_flags_from_sample", predict_nothing)
            _assert_same(pl.pool_generation_with_statistics(rows, dim, 1, 2, 0, 1)[2], good)
            new = pl.pool_generation(rows, dim, 1, 2, 0)[0]
            _assert_same(pst.population_statistics(new, dim, 0, 1), good)


def test_pairs_outside_the_closed_form_are_counted_after_they_are_resolved():
    """Half of the members have q_yy = 0 (degenerate for the x normal): doubly degenerate pairs
    are finished after the fused pass, so the statistics are those of the final rows."""
    g = np.random.default_rng(4)
    rows = rep.canonical_rows(g.normal(size=(6000, 1, 3)))
    rows[::2, 0, 1] = 0.0
    rows = rep.canonical_rows(rows)
    new, counts, fused = pl.pool_generation_with_statistics(rows, 2, 1, 8, 0, 1)
    assert counts.n_reference > 1000
    _assert_same(fused, pst.population_statistics(new, 2, 0, 1))


@pytest.mark.parametrize("dim", [2, 3])
def test_distance_to_the_median_against_projectors(dim):
    """Independent route: ``|P - P_med|_F`` from explicit projector matrices, ``P_med`` the
    rank-c eigenspace of the elementwise median projector of the reference sample."""
    g = np.random.default_rng(11)
    rows = rep.canonical_rows(rg.to_mandel(random_q(g, 30000, dim)))
    st = pst.population_statistics(rows, dim, 0, 1)
    proj = np.einsum("nak,nal->nkl", rows, rows)
    sample = proj[:: pst.reference_stride(len(rows), dim)]
    _, vecs = np.linalg.eigh(np.median(sample, axis=0))
    basis = vecs[:, -rep.n_constraints(dim) :]
    dist = np.linalg.norm(proj - basis @ basis.T, axis=(1, 2))
    assert_allclose(st["distance_median"], _nearest_rank(dist), rtol=1e-9)


def test_two_sided_keys_resolve_both_invariant_sets():
    """d = 2 rows within 1e-12 of the pressureless point (1 - chi ~ 1e-24) and of the FPA set
    (chi ~ 1e-24): both tails keep full relative precision (1 - chi is never 1 - chi)."""
    g = np.random.default_rng(5)
    n = 20000
    amp = 1e-12 * np.abs(g.standard_cauchy(n))
    near_p = np.stack([1 + amp, 1 - amp, amp * g.normal(size=n)], axis=1) / np.sqrt(2)
    near_f = np.stack([1 + amp, -1 + amp, g.normal(size=n)], axis=1)
    for rows, small in ((near_p, "one_minus_chi"), (near_f, "chi")):
        rows = rows / np.linalg.norm(rows, axis=1, keepdims=True)
        iso = (rows[:, 0] + rows[:, 1]) / np.sqrt(2)
        dev = (rows[:, 0] - rows[:, 1]) / np.sqrt(2)
        exact = dev**2 + rows[:, 2] ** 2 if small == "one_minus_chi" else iso**2
        st = pst.population_statistics(rep.canonical_rows(rows[:, None, :]), 2, 0, 1)
        assert np.all(st[small] < 1e-20)
        assert_allclose(st[small], _nearest_rank(exact), rtol=1e-12)


def test_distance_to_the_median_is_resolved_near_zero():
    """Members 1e-10 away from one constraint: the distance to the median constraint is a sum
    of squares of residuals, accurate where sqrt(2 - 2 cos^2) would be rounding noise."""
    g = np.random.default_rng(6)
    base = np.array([0.6, 0.0, 0.8])
    rows = base + 1e-10 * g.normal(size=(10000, 3))
    canonical = rep.canonical_rows(rows[:, None, :])
    st = pst.population_statistics(canonical, 2, 0, 1)
    charts = rst.chart_bases(2, 0, 1)
    median = rst._reference_points(rst.reference_sample(canonical), 2, *charts)[0][:, 0]
    unit = canonical[:, 0]
    resid = unit - (unit @ median)[:, None] * median
    # unit rows carry rounding of ~1e-16: that, not cancellation, bounds the accuracy
    expected = _nearest_rank(np.sqrt(2) * np.linalg.norm(resid, axis=1))
    assert_allclose(st["distance_median"], expected, rtol=1e-6, atol=1e-15)
    assert 1e-11 < st["distance_median"][3] < 1e-9


def test_values_outside_the_histogram_window_are_exact():
    """Chart spreads beyond 2^32 (squares beyond the window) and exact zeros land in the edge
    bins, which are sorted whole."""
    g = np.random.default_rng(7)
    n = 15000
    rows = rep.canonical_rows(g.normal(size=(n, 1, 3)))
    rows[: n // 3, 0, 1] = 1e-15 * g.normal(size=n // 3)  # q_yy ~ 0: chart coordinates ~ 1e15
    rows = rep.canonical_rows(rows)
    st = pst.population_statistics(rows, 2, 0, 1)
    tang = rg.tangential_basis(0, 2)
    comp = pst.complement_basis(tang)
    x = (rows[:, 0] @ comp) / (rows[:, 0] @ tang)
    ref = np.median(x[:: pst.reference_stride(n, 2)], axis=0)
    spread = np.linalg.norm(x - ref, axis=1)
    assert st["chart_spread"][-1] > 2.0**32
    assert_allclose(st["chart_spread"], _nearest_rank(spread), rtol=1e-9)


def test_layers_import_only_downwards():
    """One layer per concern: the block map does not depend on the pool's kernels, the
    physics observables not on the statistics' keys, and the statistics not on the engine."""
    import ast
    from pathlib import Path

    root = Path(rst.__file__).resolve().parents[1]  # the rgflow package

    def imported(relative: str) -> set[str]:
        tree = ast.parse((root / relative).read_text())
        names = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                names.add(node.module)
                names.update(f"{node.module}.{alias.name}" for alias in node.names)
            elif isinstance(node, ast.Import):
                names.update(alias.name for alias in node.names)
        return names

    forbidden = {
        "blockmap.py": {"rgflow.kernels.pool", "rgflow.pool", "rgflow.pool.statistics"},
        "pool/statistics.py": {
            "rgflow.pool.step", "rgflow.pool.run", "rgflow.kernels.pool", "rgflow.pool.setup"
        },
        "kernels/observables.py": {"rgflow.kernels.statistics", "rgflow.kernels.pool"},
        "kernels/statistics.py": {"rgflow.kernels.pool", "rgflow.kernels.tiles"},
        "kernels/tiles.py": {"rgflow.kernels.pool", "rgflow.kernels.statistics"},
    }
    for relative, bad in forbidden.items():
        assert not imported(relative) & bad, relative
