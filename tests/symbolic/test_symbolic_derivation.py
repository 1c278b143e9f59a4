"""The block map derived from force balance equals the published formula (d = 2, 3; all normals)."""

from __future__ import annotations

import random

import pytest
import sympy as sp

from symbolic import block_map
from symbolic.conventions import tangential_indices
from symbolic.derivation import (
    alternative_form_residual,
    first_principles_rows,
    generic_pair,
    identity_residual,
    paper_form_residual,
    same_row_space,
    tangential_block,
)

CASES = [(2, 0), (2, 1), (3, 0), (3, 1), (3, 2)]


@pytest.mark.parametrize(("dim", "normal"), CASES)
def test_force_balance_leaves_exactly_the_tangential_jump(dim: int, normal: int) -> None:
    bm = block_map(dim, normal)
    # every jump component carrying the normal index is forced to zero, nothing else
    assert all(value == 0 for value in bm.force_balance.values())
    assert {str(s) for s in bm.force_balance} == {
        f"D_{{{'xyz'[min(i, normal)]}{'xyz'[max(i, normal)]}}}" for i in range(dim)}
    expected = {"xyz"[i] + "xyz"[j] for i in range(dim) for j in range(i, dim)
                if normal not in (i, j)}
    assert set(bm.tangential) == expected
    assert len(bm.jump_unknowns) == len(tangential_indices(dim, normal))


@pytest.mark.parametrize(("dim", "normal"), CASES)
def test_derived_equals_published_formula_up_to_gauge(dim: int, normal: int) -> None:
    """adj(Q''_tt) R = det S * [det'' adj(Q'_tt) Q' + det' adj(Q''_tt) Q''] identically."""
    assert identity_residual(dim, normal).is_zero_matrix
    assert alternative_form_residual(dim, normal).is_zero_matrix
    bm = block_map(dim, normal)
    assert bm.derived != bm.composite or dim == 2  # in d = 3 the raw gauge really differs
    # the gauge relating them is invertible: det adj(Q''_tt) = det(Q''_tt)^(c-1) != 0
    assert (bm.gauge * bm.derived - bm.composite).applyfunc(sp.expand).is_zero_matrix


@pytest.mark.parametrize(("dim", "normal"), [(2, 0), (2, 1)])
def test_paper_form_with_inverses_d2(dim: int, normal: int) -> None:
    assert paper_form_residual(dim, normal).is_zero_matrix


def test_d2_division_free_form_is_the_primer_formula() -> None:
    bm = block_map(2, 0)
    q1, q2 = bm.rows1, bm.rows2
    # normal x: tangential component yy (Mandel index 1)
    assert (bm.composite - (q2[0, 1] * q1 + q1[0, 1] * q2)).applyfunc(sp.expand).is_zero_matrix
    bm_y = block_map(2, 1)
    q1, q2 = bm_y.rows1, bm_y.rows2
    assert (bm_y.composite - (q2[0, 0] * q1 + q1[0, 0] * q2)).applyfunc(sp.expand).is_zero_matrix


@pytest.mark.parametrize(("dim", "normal"), CASES)
def test_rank_statement_against_null_space_route(dim: int, normal: int) -> None:
    """Exact rational points: composite rows span the first-principles composite space."""
    rng = random.Random(1234 + 10 * dim + normal)
    bm = block_map(dim, normal)
    for _ in range(4):
        r1, r2 = generic_pair(dim, normal, rng)
        formula = bm.evaluate(r1, r2)
        reference = first_principles_rows(r1, r2, dim, normal)
        assert reference.rows == formula.rank() == r1.rows
        assert same_row_space(formula, reference)


@pytest.mark.parametrize(("dim", "normal"), [(3, 0), (3, 2)])
def test_paper_form_at_rational_points_d3(dim: int, normal: int) -> None:
    rng = random.Random(99 + normal)
    bm = block_map(dim, normal)
    for _ in range(3):
        r1, r2 = generic_pair(dim, normal, rng)
        t1, t2 = tangential_block(r1, dim, normal), tangential_block(r2, dim, normal)
        paper = t1.inv() * r1 + t2.inv() * r2
        assert same_row_space(paper, bm.evaluate(r1, r2))


def test_wrong_formula_is_rejected() -> None:
    """Sanity of the checks: swapping the weights (q'_tt q' + q''_tt q'') is not the map."""
    rng = random.Random(5)
    r1, r2 = generic_pair(2, 0, rng)
    wrong = r1[0, 1] * r1 + r2[0, 1] * r2
    assert not same_row_space(wrong, first_principles_rows(r1, r2, 2, 0))


def test_doubly_degenerate_join_d2_has_two_constraints() -> None:
    """Both q_tt = 0: the formula vanishes and first principles give two constraints."""
    r1 = sp.Matrix([[sp.Rational(7, 2), 0, -2]])
    r2 = sp.Matrix([[4, 0, sp.Rational(-7, 3)]])
    assert block_map(2, 0).evaluate(r1, r2).is_zero_matrix
    assert first_principles_rows(r1, r2, 2, 0).rank() == 2


def test_singly_degenerate_join_d2_returns_that_block() -> None:
    r1 = sp.Matrix([[3, 0, 1]])  # q'_yy = 0: does not fix the jump
    r2 = sp.Matrix([[1, 2, 5]])
    assert same_row_space(block_map(2, 0).evaluate(r1, r2), r1)
    assert same_row_space(first_principles_rows(r1, r2, 2, 0), r1)


def test_block_map_is_inspectable() -> None:
    bm = block_map(3, 1)
    assert block_map(3, 1) is bm  # cached
    assert bm.rows1.shape == (3, 6) and bm.composite.shape == (3, 6)
    assert len(bm.symbols1) == len(set(bm.symbols1)) == 18
    assert not set(bm.symbols1) & set(bm.symbols2)
    assert bm.composite.free_symbols <= set(bm.symbols1) | set(bm.symbols2)
    assert bm.latex().startswith("q^{(y)} = ")
    value = bm.subs(bm.substitution(sp.eye(3, 6), sp.eye(3, 6)))
    assert value.free_symbols == set()
    with pytest.raises(ValueError):
        block_map(2, 2)
