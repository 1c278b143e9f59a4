"""The direct solve (``rgflow.homogenize``) against exact limits and independent routes.

Tolerances: the solves are direct (sparse LU / dense least squares), so agreement is to
rounding amplified by the conditioning of the field; 1e-12 for constant fields (the issue's
figure), 1e-10 for laminates and route comparisons of random fields (condition numbers of the
random operators at these sizes are below 1e4).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

import rgflow
from rgflow import blockmap as bm
from rgflow import ensembles as ens
from rgflow import representation as rep
from rgflow.errors import InputError
from rgflow.homogenize.solve import hierarchical_rule, homogenize, refine_field

CASES = [
    ("gaussian", {}),
    ("near_pressureless", {"eps": 0.1}),
    ("near_fpa", {"eps": 0.1, "isotropic": 0.05}),
    ("fpa_random_axes", {}),
]


def random_field(dim, ensemble, side, seed, **params):
    rows = ens.draw_ensemble(dim, ensemble, side**dim, seed, **params)
    return rep.rows_to_p(rows).reshape((side,) * dim + (dim,) * 4)


def methods(dim):
    return ("airy", "staggered", "residual") if dim == 2 else ("staggered", "residual")


def laminate(layers, dim, axis):
    """A field that varies along ``axis`` only: layer ``i`` carries ``layers[i]``."""
    n = layers.shape[0]
    shape = [n if a == axis else 3 for a in range(dim)]
    view = [1] * dim
    view[axis] = n
    field = layers.reshape(tuple(view) + (dim,) * 4)
    return np.ascontiguousarray(np.broadcast_to(field, tuple(shape) + (dim,) * 4))


def rule_of_layers(layers, axis):
    """The 2x1 rule for any number of layers, from its chart form ``sum_i Q_tt,i^-1 q_i``."""
    dim = layers.shape[-1]
    rows = rep.canonical_rows(rep.p_to_rows(layers))
    tangential = bm.tangential_basis(axis, dim)  # (m, c)
    total = sum(np.linalg.solve(r @ tangential, r) for r in rows)
    return rep.rows_to_p(total[None])[0]


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("ensemble,params", CASES)
def test_constant_field_returns_its_own_constraint(dim, ensemble, params):
    p = random_field(dim, ensemble, 1, seed=11, **params)[(0,) * dim]
    field = np.ascontiguousarray(np.broadcast_to(p, (4,) * dim + p.shape))
    for method in methods(dim):
        result = homogenize(field, method=method)
        assert result.n_effective == rep.n_constraints(dim), method
        assert result.distance_to(p) < 1e-12, method


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("n_layers", [2, 3, 5, 8])
def test_laminate_gives_the_2x1_rule_exactly(dim, n_layers):
    for axis in range(dim):
        layers = rep.rows_to_p(ens.draw_ensemble(dim, "gaussian", n_layers, 100 + axis))
        field = laminate(layers, dim, axis)
        expected = rule_of_layers(layers, axis)
        for method in methods(dim):
            result = homogenize(field, method=method)
            assert result.n_effective == rep.n_constraints(dim)
            assert result.distance_to(expected) < 1e-10, (axis, method)


def test_laminate_agrees_with_the_hierarchical_rule_of_the_lattice_mode():
    # an independent route to the rule: pairwise joins through rgflow.combine
    for dim in (2, 3):
        layers = rep.rows_to_p(ens.draw_ensemble(dim, "fpa_random_axes", 8, 5, isotropic=0.2))
        field = np.ascontiguousarray(
            np.broadcast_to(layers.reshape((8,) + (1,) * (dim - 1) + (dim,) * 4),
                            (8,) * dim + (dim,) * 4)
        )  # fmt: skip
        result = homogenize(field)
        assert result.distance_to(hierarchical_rule(field)) < 1e-10


def test_airy_weights_of_a_laminate_are_the_inverse_tangential_coefficients():
    layers = rep.rows_to_p(ens.draw_ensemble(2, "near_pressureless", 6, 3, eps=0.3))
    field = laminate(layers, 2, axis=0)
    result = homogenize(field, method="airy")
    q_tt = rep.canonical_rows(rep.p_to_rows(layers))[:, 0, 1]  # q_yy: tangent of x layers
    expected = (1.0 / q_tt)[:, None] * np.ones((1, 3))
    assert_allclose(result.weights, expected / expected.mean(), rtol=1e-10)


@pytest.mark.parametrize("dim,side", [(2, 8), (3, 4)])
@pytest.mark.parametrize("ensemble,params", CASES)
def test_routes_agree_on_random_fields(dim, side, ensemble, params):
    field = random_field(dim, ensemble, side, seed=7, **params)
    results = [homogenize(field, method=method) for method in methods(dim)]
    counts = {r.n_effective for r in results}
    assert counts == {rep.n_constraints(dim)}
    for other in results[1:]:
        assert np.linalg.norm(results[0].projector - other.projector) < 1e-10, other.method


def test_airy_effective_constraint_is_the_weighted_sum_of_local_ones():
    field = random_field(2, "gaussian", 16, seed=4)
    result = homogenize(field)
    rows = rep.canonical_rows(rep.p_to_rows(field)).reshape(-1, 3)
    weighted = result.weights.reshape(-1) @ rows
    assert_allclose(rep.projector(rep.rows_to_p(weighted[None, None])[0]), result.projector,
                    atol=1e-12)  # fmt: skip


@pytest.mark.parametrize("dim,side", [(2, 16), (3, 4)])
def test_fpa_fields_give_fpa_and_pressureless_give_pressureless(dim, side):
    fpa = random_field(dim, "fpa_random_axes", side, seed=2)  # every cell traceless
    assert np.max(rep.isotropic_fraction(fpa)) < 1e-14
    assert rep.isotropic_fraction(homogenize(fpa).p) < 1e-12
    # pressureless cells: the identity in every row space (d = 3: two random rows beside it)
    rows = ens.draw_ensemble(dim, "gaussian", side**dim, 9)
    rows[:, 0, :] = rep.isotropic_unit(dim)
    pressureless = rep.rows_to_p(rep.canonical_rows(rows)).reshape((side,) * dim + (dim,) * 4)
    assert abs(rep.isotropic_fraction(homogenize(pressureless).p) - 1.0) < 1e-12


def test_elliptic_field_converges_under_refinement():
    # every cell elliptic (det q > 0): near the pressureless point
    field = random_field(2, "near_pressureless", 4, seed=5, eps=0.2)
    assert np.all(rep.propagation_type(field) == rep.ELLIPTIC)
    results = [homogenize(refine_field(field, s)) for s in (1, 2, 4, 8)]
    pairs = zip(results, results[1:], strict=False)
    steps = [np.linalg.norm(a.projector - b.projector) for a, b in pairs]
    # first-order stencil: successive changes shrink by about 2 per halving of the cell
    assert steps[2] < steps[1] < steps[0]
    assert 1.5 < steps[1] / steps[2] < 3.0


def test_count_is_an_output_not_assumed():
    # the centred stencil has a checkerboard mode invisible to every traceless constraint:
    # for an FPA field with random axes it adds a spurious second effective constraint, which
    # the solver must report (and not silently drop) - both routes see it
    field = random_field(2, "fpa_random_axes", 8, seed=1)
    for method in ("airy", "residual"):
        result = homogenize(field, method=method, stencil="centred")
        assert result.n_effective == 2, method
        assert result.p is None and not result.is_block_constraint
        assert result.rows.shape == (2, 3)
        assert result.degenerate
    owned = homogenize(field)
    assert owned.n_effective == 1 and owned.p is not None
    assert not owned.degenerate and owned.nullity == owned.generic_nullity == 1
    staggered = homogenize(field, method="staggered")
    assert staggered.nullity == staggered.generic_nullity == 2 and not staggered.degenerate


def test_public_api_and_rule_on_a_lattice_field():
    field = random_field(2, "near_fpa", 8, seed=3, eps=0.05)
    result = rgflow.homogenize(field)
    rule = hierarchical_rule(field)
    # the rule is a constraint of the right kind, at a distance from the exact one
    assert result.distance_to(rule) == pytest.approx(
        float(rep.projector_distance(result.p, rule)), abs=1e-12
    )


P2 = rep.rows_to_p(ens.draw_ensemble(2, "gaussian", 1, 1))[0]
P3 = rep.rows_to_p(ens.draw_ensemble(3, "gaussian", 1, 1))[0]


@pytest.mark.parametrize(
    "field,message",
    [
        (np.broadcast_to(P2, (4,) + P2.shape), "p_field: a d = 2 field needs 2 grid axes"),
        (np.broadcast_to(P3, (2, 2) + P3.shape), "p_field: a d = 3 field needs 3 grid axes"),
        (np.full((2, 2, 2, 2, 2, 2), np.nan), "p_field: contains non-finite"),
        (np.zeros((2, 2, 2, 2, 2, 2)), "p_field: contains an all-zero constraint"),
        (np.ones((3, 3, 2, 2)), "p_field: expected shape"),
    ],
)
def test_bad_fields_are_refused_with_the_argument_named(field, message):
    with pytest.raises(InputError, match=message):
        homogenize(field)


def test_rank_lost_cell_is_refused():
    field = np.array(np.broadcast_to(P3, (2, 2, 2) + P3.shape))
    rows = rep.p_to_rows(field)
    rows[1, 0, 1, 2] = rows[1, 0, 1, 0]  # two equal rows: the cell lost a constraint
    with pytest.raises(InputError, match="p_field: constraint at flat index 5"):
        homogenize(rep.rows_to_p(rows))


def test_bad_options_are_refused():
    field = random_field(2, "gaussian", 4, seed=1)
    with pytest.raises(InputError, match="method"):
        homogenize(field, method="fft")
    with pytest.raises(InputError, match="stencil"):
        homogenize(field, stencil="five")
    with pytest.raises(InputError, match="rank_tol"):
        homogenize(field, rank_tol=0.0)
    with pytest.raises(InputError, match="airy"):
        homogenize(random_field(3, "gaussian", 2, seed=1), method="airy")
    with pytest.raises(InputError, match="residual"):
        homogenize(random_field(2, "gaussian", 64, seed=1), method="residual")
    with pytest.raises(InputError, match="power of 2"):
        hierarchical_rule(random_field(2, "gaussian", 3, seed=1))
