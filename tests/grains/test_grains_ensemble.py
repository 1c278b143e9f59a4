"""Into the RG: grain ensembles, binned grids, flow reports."""

from __future__ import annotations

import numpy as np
import pytest

import rgflow
from rgflow.grains import (
    BRICK_BONDS,
    PackingError,
    classify_flow,
    flow_report,
    grain_constraints,
    grain_ensemble,
    grain_grid,
    honeycomb_packing,
    local_pool_iteration,
)


@pytest.fixture(scope="module")
def brick():
    return honeycomb_packing(8, 8, bonds=BRICK_BONDS)


def test_brick_cell_is_rectangular(brick):
    assert brick.cell[0, 1] == 0 and brick.cell[1, 0] == 0


def test_grain_ensemble_is_eq2_of_every_grain(voronoi):
    p = grain_ensemble(voronoi)
    assert p.shape == (voronoi.n_grains, 2, 2, 2, 2)
    np.testing.assert_array_equal(rgflow.p_to_q(p)[:, 0], grain_constraints(voronoi).q)


def test_grain_ensemble_refuses_vanishing_constraints():
    pk = honeycomb_packing(3, 3, contact_fraction=[0.5, 0.5, 0.5])
    with pytest.raises(PackingError, match=r"grain \d+: its constraint q vanishes"):
        grain_ensemble(pk)


def test_grid_conserves_the_total_and_has_engine_shape(voronoi):
    grid = grain_grid(voronoi, 2)
    assert grid.shape == (4, 4, 2, 2, 2, 2)
    q_cells = rgflow.p_to_q(grid)[..., 0, :, :]
    total = grain_constraints(voronoi).q.sum(axis=0)
    np.testing.assert_allclose(q_cells.sum(axis=(0, 1)), total, atol=1e-12)
    # raw signs: the cells' sum is zero on a torus; each cell keeps only a boundary term
    assert np.max(np.abs(q_cells.sum(axis=(0, 1)))) < 1e-12


def test_lattice_grid_raw_cancels_and_even_is_coherent(brick):
    """Cells of whole unit cells: raw q_A + q_B = 0 (sign dilemma); even signs add up."""
    with pytest.raises(PackingError, match=r"cell \(0, 0\): the raw q of its 8 grains sum to zero"):
        grain_grid(brick, 2)
    grid = grain_grid(brick, 2, signs="even")
    qa = grain_constraints(brick).q[0]
    expected = np.broadcast_to(8 * qa, (4, 4, 2, 2))  # 4 A grains and 4 B grains per cell
    np.testing.assert_allclose(rgflow.p_to_q(grid)[..., 0, :, :], expected, atol=1e-12)


def test_grid_with_empty_cells_is_refused(voronoi):
    with pytest.raises(PackingError, match=r"holds no grain; use a smaller k"):
        grain_grid(voronoi, 6)


def test_lattice_is_a_constant_fixed_point(brick):
    p = grain_ensemble(brick)
    chi0 = float(rgflow.isotropic_fraction(p[:1])[0])
    rep = flow_report(p, 6, label="brick", engine="local")
    assert rep.verdict == "narrow"
    np.testing.assert_allclose(rep.chi, chi0, atol=1e-12)
    assert np.all(rep.hyperbolic_fraction == 1.0)


def test_pool_flow_ignores_grain_signs(perturbed):
    """The 2x1 join is covariant under q -> -q of either block: signs cannot matter."""
    raw = flow_report(grain_ensemble(perturbed), 4, engine="local", seed=5)
    even = flow_report(grain_ensemble(perturbed, signs="even"), 4, engine="local", seed=5)
    np.testing.assert_allclose(raw.chi, even.chi, atol=1e-12)


def test_local_lattice_iteration_matches_core_lattice_mode(voronoi):
    grid = grain_grid(voronoi, 2)
    local = local_pool_iteration(grid, 3, mode="lattice")[-1]
    core = rgflow.run_pool(2, "from_array", 16, 3, seed=0, mode="lattice", population=grid)
    assert core.population.shape == local.shape
    np.testing.assert_allclose(rgflow.projector(core.population), rgflow.projector(local),
                               atol=1e-10)


def test_local_pool_iteration_draws_the_core_pairs(perturbed):
    """Pool mode: the same counter-based pairs as ``run_pool``, so the same constraints
    (through ``rgflow.combine`` instead of the engine: equal up to rounding)."""
    pop = grain_ensemble(perturbed)
    local = local_pool_iteration(pop, 4, seed=11)[-1]
    core = rgflow.run_pool(2, "from_array", len(pop), 4, seed=11, population=pop)
    np.testing.assert_allclose(
        rgflow.projector(core.population), rgflow.projector(local), atol=1e-10
    )
    other = local_pool_iteration(pop, 4, seed=12)[-1]
    assert np.max(np.abs(rgflow.projector(other) - rgflow.projector(local))) > 1e-3


def test_classify_flow_thresholds():
    assert classify_flow(np.array([0.0, 0.01, 0.03])) == "FPA"
    assert classify_flow(np.array([0.97, 0.99, 1.0])) == "pressureless"
    assert classify_flow(np.array([0.40, 0.41, 0.415])) == "narrow"
    assert classify_flow(np.array([0.01, 0.2, 0.7])) == "broad"


def test_replicas_only_in_lattice_mode(voronoi):
    p = grain_ensemble(voronoi)
    with pytest.raises(ValueError, match="lattice mode"):
        flow_report([p, p], 2)


def test_replica_verdict_rule():
    from rgflow.grains import replica_verdict

    fpa = np.array([[0.0, 0.01, 0.02], [0.0, 0.01, 0.03], [0.0, 0.02, 0.025]])
    v, per, agree, firm = replica_verdict(fpa)
    assert v == "FPA" and per == ("FPA",) * 3 and agree == 1.0 and firm
    # the median is FPA but one replica is broad and the margin is within 2 SE: tentative
    mixed = np.array([[0.0, 0.01, 0.04], [0.0, 0.01, 0.045], [0.0, 0.2, 0.6]])
    v, per, agree, firm = replica_verdict(mixed)
    assert v == "FPA" and per[2] == "broad" and agree == pytest.approx(2 / 3) and not firm
    broad = np.array([[0.01, 0.2, 0.7], [0.02, 0.3, 0.8], [0.01, 0.25, 0.75]])
    assert replica_verdict(broad)[0] == "broad" and replica_verdict(broad)[3]
    identical = np.tile([0.4, 0.41, 0.415], (3, 1))  # zero spread: margins are infinite
    assert replica_verdict(identical)[0] == "narrow" and replica_verdict(identical)[3]
    with pytest.raises(ValueError, match="R >= 2"):
        replica_verdict(fpa[:1])


def test_replica_flow_report_small_mode():
    """The CI-sized mode: three small packings, pool and lattice, a few generations."""
    from rgflow.grains import replica_flow_report, voronoi_packing

    pks = [voronoi_packing(100, seed=20 + s) for s in range(3)]
    rep = replica_flow_report([grain_ensemble(pk) for pk in pks], 4, label="v", seed=1,
                              engine="local")
    assert rep.n_replicas == 3 and rep.chi.shape == (3, 5, 3)
    assert rep.chi_median.shape == rep.chi_error.shape == (5, 3)
    assert np.all(rep.chi_error >= 0) and len(rep.per_replica) == 3
    assert rep.verdict in ("FPA", "pressureless", "narrow", "broad")
    assert rep.trend in ("chi rising", "chi falling", "no drift")
    assert "=> " + rep.verdict in rep.summary()
    np.testing.assert_array_equal(rep.chi[0], flow_report(grain_ensemble(pks[0]), 4, seed=1,
                                                          engine="local").chi)
    grids = [grain_grid(pk, 2) for pk in pks]
    lat = replica_flow_report(grids, 2, mode="lattice")
    assert lat.chi.shape == (3, 3, 3) and np.all(lat.n_members == 16)
    with pytest.raises(ValueError, match="at least 2"):
        replica_flow_report(grids[:1], 2, mode="lattice")


def test_lattice_replicas_are_a_firm_narrow_fixed_point(brick):
    from rgflow.grains import replica_flow_report

    p = grain_ensemble(brick)
    rep = replica_flow_report([p, p, p], 4, engine="local")
    assert rep.verdict == "narrow" and rep.firm and rep.trend == "no drift"
