"""Exact best 'even grain' sign choice: minimum T-join on the dual graph, against enumeration."""

from __future__ import annotations

import numpy as np
import pytest

from rgflow.grains import (
    PackingError,
    brute_force_signs,
    count_frustrated,
    even_grain_signs,
    exact_signs,
    frustration,
    grain_constraints,
    honeycomb_packing,
    open_patch,
    perturb_packing,
    voronoi_packing,
)


def _small_patches(max_grains: int = 16, n: int = 24):
    """Open (planar) trivalent-ish patches of Voronoi packings with at most ``max_grains``."""
    out = []
    rng = np.random.default_rng(7)
    seed = 0
    while len(out) < n:
        pk = voronoi_packing(64, seed=seed)
        seed += 1
        for _ in range(6):
            try:
                patch = open_patch(pk, rng.uniform(0, 8, size=2), rng.uniform(1.4, 1.9))
            except (ValueError, PackingError):
                continue
            if 4 <= patch.n_grains <= max_grains:
                out.append(patch)
    return out


def _small_tori(n: int = 16):
    out, seed = [], 0
    while len(out) < n:
        try:
            out.append(voronoi_packing(8, seed=seed))  # 16 grains on a torus
        except PackingError:
            pass
        seed += 1
    return out


@pytest.mark.parametrize(
    "pk",
    [
        honeycomb_packing(4, 5),
        perturb_packing(honeycomb_packing(8, 8), 0.15, seed=3),
        open_patch(honeycomb_packing(10, 10), (5.0, 5.0), 4.0),
    ],
    ids=["lattice", "perturbed", "lattice-patch"],
)
def test_zero_frustration_on_all_even_networks(pk):
    assert np.all(pk.loop_sizes % 2 == 0)
    gs = exact_signs(pk)
    assert gs.n_frustrated == gs.lower_bound == gs.odd_loop_bound == 0
    assert gs.exact and gs.method == "bipartite"
    assert count_frustrated(pk, gs.signs) == 0


def test_planar_patches_equal_enumeration():
    patches = _small_patches()
    frustrated = 0
    for pk in patches:
        gs = exact_signs(pk, brute_force_max=0)  # no enumeration fallback
        _, best = brute_force_signs(pk)
        assert gs.exact and gs.method in ("T-join", "bipartite")
        assert gs.n_frustrated == gs.lower_bound == best
        assert count_frustrated(pk, gs.signs) == best
        frustrated += best > 0
    assert frustrated >= len(patches) // 3  # the sample does contain frustrated networks


def test_small_tori_bracket_enumeration_and_fallback_is_exact():
    certified = 0
    for pk in _small_tori():
        _, best = brute_force_signs(pk)
        gs = exact_signs(pk, brute_force_max=0)
        assert gs.odd_loop_bound <= gs.lower_bound <= best <= gs.n_frustrated
        assert count_frustrated(pk, gs.signs) == gs.n_frustrated
        if gs.exact:
            certified += 1
            assert gs.n_frustrated == best
        full = exact_signs(pk)  # enumeration fallback for G <= 20
        assert full.exact and full.n_frustrated == best
    assert certified >= 8


@pytest.mark.parametrize("seed", range(3))
def test_exact_lies_within_the_old_bounds(seed):
    pk = voronoi_packing(300, seed=seed)
    gs = exact_signs(pk)
    heuristic = count_frustrated(pk, even_grain_signs(pk))
    assert gs.odd_loop_bound <= gs.lower_bound <= gs.n_frustrated <= heuristic
    assert gs.n_frustrated < heuristic  # the heuristic is far from the optimum
    assert count_frustrated(pk, gs.signs) == gs.n_frustrated
    # a local minimum: no single flip improves it
    a, b = pk.contact_grains.T
    for g in range(pk.n_grains):
        nbrs = np.concatenate([b[a == g], a[b == g]])
        assert 2 * np.sum(gs.signs[nbrs] == gs.signs[g]) <= nbrs.size
    # every odd loop has a frustrated contact on its boundary
    frus = gs.signs[a] == gs.signs[b]
    assert all(frus[lp].any() for lp in pk.loops if lp.size % 2)


def test_large_open_patch_is_exact_and_beats_heuristic():
    pk = open_patch(voronoi_packing(900, seed=4), (15.0, 15.0), 12.0)
    gs = exact_signs(pk, brute_force_max=0)
    assert gs.exact and gs.method == "T-join"
    assert gs.n_frustrated < count_frustrated(pk, even_grain_signs(pk))


def test_frustration_reports_exact_and_heuristic(voronoi):
    q = grain_constraints(voronoi).q
    ex = frustration(voronoi, q)
    he = frustration(voronoi, q, method="heuristic")
    assert he.method == "heuristic"
    assert ex.frustrated_fraction_lower_bound == he.frustrated_fraction_lower_bound
    assert ex.odd_loop_bound_fraction <= ex.frustrated_fraction_lower_bound
    assert ex.frustrated_fraction <= he.frustrated_fraction
    assert ex.exact == (ex.frustrated_fraction == ex.frustrated_fraction_lower_bound) or (
        ex.method == "enumeration"
    )
    with pytest.raises(ValueError, match="method"):
        frustration(voronoi, q, method="greedy")


def test_brute_force_refuses_large_networks(voronoi):
    with pytest.raises(ValueError, match="too many to enumerate"):
        brute_force_signs(voronoi)
