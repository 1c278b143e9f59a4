"""Sign dilemma: anticorrelation, decay of the spatial average, 'even grain' frustration."""

from __future__ import annotations

import numpy as np
import pytest

from rgflow.grains import (
    even_grain_signs,
    fit_power_law,
    frustration,
    grain_constraints,
    neighbour_correlation,
    spatial_average_decay,
    voronoi_packing,
)


def test_lattice_perfect_anticorrelation_and_even_grains(lattice):
    q = grain_constraints(lattice).q
    f = frustration(lattice, q)
    assert f.n_odd_loops == 0 and f.n_frustrated == 0
    assert f.nn_correlation_raw == pytest.approx(-1.0, abs=1e-12)
    assert f.nn_correlation_signed == pytest.approx(1.0, abs=1e-12)
    assert f.raw_average < 1e-13
    assert f.signed_average == pytest.approx(1.0, abs=1e-12)
    # the even grains are one sublattice
    sub = np.where(np.arange(lattice.n_grains) % 2 == 0, 1, -1)
    assert abs(np.sum(f.signs * sub)) == lattice.n_grains


def test_perturbed_lattice_unfrustrated_and_anticorrelated(perturbed):
    q = grain_constraints(perturbed).q
    f = frustration(perturbed, q)
    assert f.odd_loop_fraction == 0.0
    assert f.frustrated_fraction == 0.0 and f.frustrated_fraction_lower_bound == 0.0
    assert f.nn_correlation_raw < -0.5  # strongly anticorrelated neighbours
    assert f.signed_average > 0.5  # the sign choice restores a coherent average
    assert f.raw_average < 1e-12


def test_voronoi_frustrated(voronoi):
    q = grain_constraints(voronoi).q
    f = frustration(voronoi, q)
    assert f.odd_loop_fraction > 0.3
    assert f.frustrated_fraction_lower_bound > 0
    assert f.frustrated_fraction >= f.frustrated_fraction_lower_bound
    assert f.nn_correlation_raw < -0.05
    # frustration leaves only a small coherent part after the best sign choice
    assert f.signed_average < 0.3


@pytest.mark.parametrize("seed", range(3))
def test_sign_choice_is_a_local_optimum_and_respects_the_bound(seed):
    pk = voronoi_packing(80, seed=seed)
    sigma = even_grain_signs(pk)
    a, b = pk.contact_grains.T
    n_frus = int(np.sum(sigma[a] == sigma[b]))
    n_odd = int(np.sum(pk.loop_sizes % 2))
    assert n_odd % 2 == 0  # sum of loop sizes is 2 C: odd loops come in pairs
    assert n_frus >= n_odd // 2
    # every odd loop has a frustrated contact on its boundary
    frus = sigma[a] == sigma[b]
    for lp in pk.loops:
        if lp.size % 2:
            assert frus[lp].any()
    # no single flip improves
    for g in range(pk.n_grains):
        nbrs = np.concatenate([b[a == g], a[b == g]])
        assert 2 * np.sum(sigma[nbrs] == sigma[g]) <= nbrs.size


def test_fit_power_law_recovers_exponent():
    rng = np.random.default_rng(1)
    x = np.geomspace(1, 30, 9)
    y = 2.0 * x**-1.5 * (1 + 0.01 * rng.normal(size=x.size))
    fit = fit_power_law(x, y, 0.01 * y)
    assert abs(fit.exponent + 1.5) < 4 * fit.exponent_error
    assert fit.exponent_error < 0.02


@pytest.fixture(scope="module")
def decay_packings():
    pks = [voronoi_packing(900, seed=100 + s) for s in range(3)]
    return pks, [grain_constraints(pk).q for pk in pks]


def test_spatial_average_decays_faster_than_independent_grains(decay_packings):
    """Box averages of raw q: the bulk sum cancels (a boundary term is left), so the decay
    exponent is about -3/2, significantly steeper than the -1 of independent grains, which a
    shuffled control reproduces."""
    pks, qs = decay_packings
    sizes = np.geomspace(2.5, 13.0, 6)
    fit = spatial_average_decay(pks, qs, sizes, n_windows=150, seed=0)
    rng = np.random.default_rng(0)
    shuffled = [q[rng.permutation(q.shape[0])] for q in qs]
    ctrl = spatial_average_decay(pks, shuffled, sizes, n_windows=150, seed=0)
    assert fit.exponent < -1.3
    assert abs(fit.exponent + 1.5) < 0.15
    assert abs(ctrl.exponent + 1.0) < 0.15
    gap = ctrl.exponent - fit.exponent
    assert gap > 4 * np.hypot(fit.exponent_error, ctrl.exponent_error)


def test_neighbour_correlation_of_independent_field_is_small(voronoi):
    rng = np.random.default_rng(2)
    noise = rng.normal(size=(voronoi.n_grains, 2, 2))
    noise = noise + np.swapaxes(noise, 1, 2)
    assert abs(neighbour_correlation(voronoi, noise)) < 0.1
