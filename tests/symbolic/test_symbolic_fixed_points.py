"""Fixed points and invariant sets of the derived map (exact identities + rational points)."""

from __future__ import annotations

import random

import pytest
import sympy as sp

from symbolic import block_map
from symbolic.conventions import isotropic_fraction, isotropic_mandel
from symbolic.derivation import generic_pair, same_row_space
from symbolic.fixed_points import (
    admissible_stress_residual,
    chart_mean_residual,
    constant_fixed_point_residual,
    constant_gauge_inverse_residual,
    elliptic_cone_residual,
    exchange_symmetry_residual,
    fpa_invariance_residual,
    hyperbolic_counterexample,
    implied_constraint_residual,
    line_pair_counterexample,
    pressureless_invariance_residual,
    quadric_midpoint_identity,
    sign_gauge_residual,
    tangential_block_residual,
)

CASES = [(2, 0), (2, 1), (3, 0), (3, 1), (3, 2)]


@pytest.mark.parametrize(("dim", "normal"), CASES)
def test_constant_fixed_point(dim: int, normal: int) -> None:
    assert constant_fixed_point_residual(dim, normal).is_zero_matrix
    assert constant_gauge_inverse_residual(dim, normal).is_zero_matrix
    assert sign_gauge_residual(dim, normal).is_zero_matrix
    assert exchange_symmetry_residual(dim, normal).is_zero_matrix


@pytest.mark.parametrize(("dim", "normal"), CASES)
def test_fpa_and_pressureless_invariance(dim: int, normal: int) -> None:
    assert fpa_invariance_residual(dim, normal).is_zero_matrix
    assert pressureless_invariance_residual(dim, normal).is_zero_matrix
    # the general families of which they are the isotropic members
    assert admissible_stress_residual(dim, normal).is_zero_matrix
    assert implied_constraint_residual(dim, normal).is_zero_matrix


@pytest.mark.parametrize(("dim", "normal"), CASES)
def test_join_is_arithmetic_mean_in_chart(dim: int, normal: int) -> None:
    assert tangential_block_residual(dim, normal).is_zero_matrix
    assert chart_mean_residual(dim, normal).is_zero_matrix


def _traceless(rows: sp.Matrix, dim: int) -> sp.Matrix:
    iso = isotropic_mandel(dim)
    return rows - rows * iso.T * iso / dim


@pytest.mark.parametrize(("dim", "normal"), [(2, 0), (3, 0), (3, 2)])
def test_chi_at_rational_points(dim: int, normal: int) -> None:
    """chi = 0 stays 0 (FPA) and chi = 1 stays 1 (pressureless); generic chi is not preserved."""
    rng = random.Random(7)
    bm = block_map(dim, normal)
    r1, r2 = generic_pair(dim, normal, rng)
    f1, f2 = _traceless(r1, dim), _traceless(r2, dim)
    assert isotropic_fraction(bm.evaluate(f1, f2), dim) == 0
    iso = isotropic_mandel(dim)
    p1, p2 = r1.copy(), r2.copy()
    p1[0, :], p2[0, :] = iso, iso
    if dim == 2:
        p1, p2 = iso, iso + 0 * r2
    comp = bm.evaluate(p1, p2)
    assert isotropic_fraction(comp, dim) == 1
    assert same_row_space(comp.col_join(iso), comp)
    generic = bm.evaluate(r1, r2)
    assert isotropic_fraction(generic, dim) not in (0, 1)


def test_d2_quadric_search_only_lines() -> None:
    assert quadric_midpoint_identity() == 0
    assert line_pair_counterexample()["f_at_midpoint"] != 0


@pytest.mark.parametrize("normal", [0, 1])
def test_d2_elliptic_cone_invariant_hyperbolic_not(normal: int) -> None:
    assert elliptic_cone_residual(normal) == 0
    ex = hyperbolic_counterexample(normal)
    assert ex["det_q1"] < 0 and ex["det_q2"] < 0 and ex["det_composite"] > 0
    rng = random.Random(3 + normal)
    bm = block_map(2, normal)
    for _ in range(20):  # positive-definite blocks stay positive definite
        a, b = [sp.Rational(rng.randint(1, 9), rng.randint(1, 5)) for _ in range(2)]
        c = sp.Rational(rng.randint(-9, 9), 7)
        if 2 * a * b <= c**2:
            continue
        q1 = sp.Matrix([[a, b, c]])
        q2 = sp.Matrix([[b, a, -c / 2]])
        comp = bm.evaluate(q1, q2)
        assert comp[0, 0] * comp[0, 1] - comp[0, 2] ** 2 / 2 > 0 and comp[0, 0] > 0
