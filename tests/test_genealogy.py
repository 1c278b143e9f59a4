"""The pool's genealogy (rgflow.pool.genealogy) against direct measurements on small pools."""

from __future__ import annotations

import numpy as np
import pytest

from rgflow.errors import InputError
from rgflow.pool import genealogy as gn


def test_traced_ancestry_equals_the_brute_force_family_matrix():
    # backward tracing of a few members must reproduce the rows of the dense forward product
    n, seed = 256, 5
    forward = gn.forward_weights(n, seed, 12)
    members = np.arange(0, n, 16)
    for g in (0, 1, 3, 8, 12):
        traced = gn.ancestor_weights(n, seed, g, members)
        np.testing.assert_allclose(traced, forward[g][members], rtol=0, atol=1e-15)
        np.testing.assert_allclose(traced.sum(axis=1), 1.0, atol=1e-12)


def test_ancestry_moments_match_the_measured_overlaps_of_small_pools():
    # expectations of the recursion against brute-force overlaps of every member pair,
    # averaged over 24 independent pools of 256: agreement within 4 standard errors
    n, generations, seeds = 256, 14, range(24)
    t, s, effective = gn.ancestry_moments(n, generations)
    measured_t, measured_s = [], []
    off = ~np.eye(n, dtype=bool)
    for seed in seeds:
        forward = gn.forward_weights(n, seed, generations)
        gram = [w @ w.T for w in forward]
        measured_t.append([np.mean(np.diag(m)) for m in gram])
        measured_s.append([np.mean(m[off]) for m in gram])
    for measured, expected in ((np.array(measured_t), t), (np.array(measured_s), s)):
        mean = measured.mean(axis=0)
        se = measured.std(axis=0, ddof=1) / np.sqrt(len(seeds))
        ok = se > 0  # generation 0 is exact
        assert np.all(np.abs(mean[ok] - expected[ok]) < 4 * se[ok] + 1e-12)
        assert np.all(mean[~ok] == expected[~ok])
    # the design effect: N_eff ~ N / 2^(g+1) before the trees saturate, one draw after
    assert effective[0] == n
    assert effective[3] == pytest.approx(n / 2**4, rel=0.15)
    assert effective[-1] < 1.5


def test_unshared_fraction_falls_when_the_trees_fill_the_pool():
    # with 2^g << N two members share almost nothing, with 2^g >> N almost everything; the
    # tracked measurement agrees with the dense one on the same members
    n, seed = 1024, 2
    tracked = gn.tracked_ancestry(n, seed, 20, members=16)
    forward = gn.forward_weights(n, seed, 20)
    members = np.arange(16) * (n // 16)
    for g in (4, 10, 16):
        direct = gn.ancestry_statistics(forward[g][members])
        assert tracked["unshared_fraction"][g] == pytest.approx(direct.unshared_fraction)
        assert tracked["effective_ancestors"][g] == pytest.approx(direct.effective_ancestors)
    assert tracked["unshared_fraction"][4] > 0.97  # 16 leaves among 1024 originals
    assert tracked["unshared_fraction"][20] < 0.1  # 2^20 leaves: the trees coincide
    # distinct ancestors, as the recursion says: 1 / T ~ 1 / (2^-g + 2 / N), 2^g early on
    t, _, _ = gn.ancestry_moments(n, 20)
    assert tracked["effective_ancestors"][6] == pytest.approx(1 / t[6], rel=0.15)
    assert 1 / t[6] == pytest.approx(1 / (2.0**-6 + 2.0 / n), rel=0.03)


def test_tracking_stops_below_the_threshold():
    out = gn.tracked_ancestry(512, 1, 30, members=8, stop_below=0.5)
    stop = int(np.flatnonzero(out["unshared_fraction"] < 0.5)[0])
    assert np.all(np.isnan(out["unshared_fraction"][stop + 1 :]))


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: gn.ancestry_moments(1, 3), "n:"),
        (lambda: gn.ancestry_moments(8, -1), "generations:"),
        (lambda: gn.ancestor_weights(8, 0, 2, np.array([9])), "members:"),
        (lambda: gn.forward_weights(8192, 0, 1), "n:"),
        (lambda: gn.tracked_ancestry(8, 0, 2, members=1), "members:"),
    ],
)
def test_bad_input_names_the_argument(call, message):
    with pytest.raises(InputError, match=message):
        call()
