"""Exact symmetries of the block map: sympy identities, exact counterexamples, and the numeric
join ``rg.combine`` (an independent implementation) on random pairs."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

import rgflow as rg
from symbolic.derivation import block_map, same_row_space
from symbolic.symmetries import (
    _exact_counterexample,
    composite,
    gauge_lemma_holds,
    in_symmetry_algebra,
    lab_mandel_map,
    landmarks,
    perturbation_map,
    rotation_algebra,
    schedule_symmetries,
    symmetries,
    symmetry_algebra,
    trivial_comparisons,
    verify_directly,
)

FLIP_YY = sp.diag(1, -1, 1)
OBLIQUE2 = (1, 1)


def _numeric_commutator(r: np.ndarray, dim: int, normal, n: int = 2000, seed: int = 0
                        ) -> float:
    """max over random pairs of ||P(F(R p1, R p2)) - P(R F(p1, p2))|| with rg.combine."""
    rng = np.random.default_rng(seed)
    c, m = dim * (dim - 1) // 2, dim * (dim + 1) // 2
    rows1 = rng.standard_normal((n, c, m))
    rows2 = rng.standard_normal((n, c, m))
    p1, p2 = rg.rows_to_p(rows1), rg.rows_to_p(rows2)
    joined = rg.p_to_rows(rg.combine(p1, p2, normal))
    lhs = rg.combine(rg.rows_to_p(rows1 @ r.T), rg.rows_to_p(rows2 @ r.T), normal)
    rhs = rg.rows_to_p(joined @ r.T)
    return float(np.max(rg.projector_distance(lhs, rhs)))


def _float(r: sp.Matrix) -> np.ndarray:
    return np.array(r.evalf(), dtype=float)


# --------------------------------------------------------------------------- d = 2, exact
def test_d2_axis_normals_group_contains_the_mirror_and_is_the_diagonal_sign_group():
    g = symmetries(2, ["x", "y"])
    assert FLIP_YY in g
    assert g.name_of(FLIP_YY) == "q_yy -> -q_yy"
    # every element is diagonal (signed permutations that keep both tangential sets)
    assert len(g) == 4 and all(e.is_diagonal() for e in g)
    assert g.rejected == 24 - 4
    # q_yy -> -q_yy is no lab map; q_xy -> -q_xy is (the lab reflection y -> -y)
    assert FLIP_YY in g.non_lab()
    assert sp.diag(1, 1, -1) not in g.non_lab()
    assert g.rotations == ()


def test_d2_every_element_commutes_with_the_derived_join_exactly():
    g = symmetries(2, [0, 1])
    for e in g:
        assert verify_directly(e, 2, 0) and verify_directly(e, 2, 1)
    # the exact gauge of q_yy -> -q_yy: -1 for the x join (q_tt = q_yy flips), +1 for y
    i = g.elements.index(sp.ImmutableMatrix(FLIP_YY))
    assert g.gauges[i] == (sp.ImmutableMatrix([[-1]]), sp.ImmutableMatrix([[1]]))
    assert gauge_lemma_holds(1) and gauge_lemma_holds(3)


def test_an_oblique_normal_removes_the_mirror_with_an_exact_counterexample():
    g = symmetries(2, ["x", "y", OBLIQUE2])
    assert FLIP_YY not in g
    assert [e for e in g] == [sp.ImmutableMatrix(sp.eye(3))]
    assert not verify_directly(FLIP_YY, 2, OBLIQUE2)
    assert _exact_counterexample(FLIP_YY, 2, OBLIQUE2)


def test_mirror_maps_pressureless_onto_lab_aligned_fpa():
    pressureless = sp.Matrix([[1, 1, 0]])
    image = pressureless * FLIP_YY.T
    assert image == sp.Matrix([[1, -1, 0]])
    assert (image * sp.Matrix([1, 1, 0])).is_zero_matrix  # traceless: FPA
    # and numerically: chi 1 -> 0
    p = rg.rows_to_p(np.array([[1.0, 1.0, 0.0]]) @ _float(FLIP_YY).T)
    assert rg.isotropic_fraction(p) == pytest.approx(0.0, abs=1e-15)


def test_oblique_composite_is_the_rotated_axis_join_exactly():
    # normal n = O e_x with an exact rational rotation O
    o = sp.Matrix([[sp.Rational(3, 5), -sp.Rational(4, 5)], [sp.Rational(4, 5), sp.Rational(3, 5)]])
    mm = lab_mandel_map(o)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q1 = sp.Matrix(1, 3, [int(x) for x in rng.integers(-5, 6, 3)])
        q2 = sp.Matrix(1, 3, [int(x) for x in rng.integers(-5, 6, 3)])
        direct = composite(q1, q2, 2, (sp.Rational(3, 5), sp.Rational(4, 5)))
        rotated = block_map(2, 0).evaluate(q1 * mm, q2 * mm) * mm.T
        if not direct.is_zero_matrix:
            assert same_row_space(direct, rotated)
    # axis normals: the general form is the derived block map itself
    assert (composite(block_map(2, 1).rows1, block_map(2, 1).rows2, 2, 1)
            - block_map(2, 1).composite).is_zero_matrix


def test_maps_outside_the_algebra_are_not_symmetries():
    # necessity, beyond signed permutations: a rotation by atan(4/3) is no symmetry of the x join
    o = sp.Matrix([[sp.Rational(3, 5), -sp.Rational(4, 5)], [sp.Rational(4, 5), sp.Rational(3, 5)]])
    r = lab_mandel_map(o)
    assert not in_symmetry_algebra(r, 2, [0])
    assert _exact_counterexample(r, 2, 0)


def test_d2_continuous_algebra_shear_is_a_symmetry():
    # q_xy -> q_xy + u q_xx + v q_yy keeps both tangential rows: an element of the algebra
    shear = sp.Matrix([[1, 0, 0], [0, 1, 0], [2, -3, 1]])
    assert in_symmetry_algebra(shear, 2, [0, 1])
    assert verify_directly(shear, 2, 0) and verify_directly(shear, 2, 1)
    assert len(symmetry_algebra(2, [0, 1])) == 5


# -------------------------------------------------------------------------- d = 2, numeric
def test_d2_numeric_mirror_commutes_with_combine_for_axis_normals():
    r = _float(FLIP_YY)
    for normal in (0, 1):
        assert _numeric_commutator(r, 2, normal) < 1e-12


def test_d2_numeric_mirror_fails_for_an_oblique_normal():
    # O(1) failure (the issue measured 1.41): far beyond rounding
    n = np.array([1.0, 1.0]) / math.sqrt(2.0)
    assert _numeric_commutator(_float(FLIP_YY), 2, n) > 0.5


def test_d2_algebra_element_of_an_oblique_normal_commutes_numerically():
    # the algebra with x, y and (1, 1) is 3-dimensional; a random invertible element commutes
    basis = symmetry_algebra(2, ["x", "y", OBLIQUE2])
    assert len(basis) == 3
    r = sum((w * b for w, b in zip((2, -1, 3), basis, strict=True)), sp.zeros(3, 3))
    assert r.det() != 0
    n = np.array([1.0, 1.0]) / math.sqrt(2.0)
    for normal in (0, 1, n):
        assert _numeric_commutator(_float(r), 2, normal) < 1e-10


# ---------------------------------------------------------------------------------- d = 3
def test_d3_axis_normals_group_is_the_diagonal_sign_group():
    g = symmetries(3, [0, 1, 2])
    assert len(g) == 32 and all(e.is_diagonal() for e in g)
    assert sum(g.lab) == 4  # lab sign flips of axes modulo -I
    assert g.rejected == 23040 - 32
    flip = sp.diag(1, -1, 1, 1, 1, 1)
    assert flip in g and flip in g.non_lab()
    assert all(verify_directly(flip, 3, a) for a in range(3))
    for e in (flip, sp.diag(1, 1, 1, -1, 1, -1)):
        for a in range(3):
            assert _numeric_commutator(_float(e), 3, a, n=300) < 1e-10
    assert g.rotations == ()


def test_d3_single_normal_allows_rotations_about_it():
    gens = rotation_algebra(3, [0])
    assert len(gens) == 1
    w = sp.Matrix(gens[0])
    assert w[0, :].is_zero_matrix and w[:, 0].is_zero_matrix  # rotation about x
    theta = 0.7
    rot = np.array([[1, 0, 0], [0, math.cos(theta), -math.sin(theta)],
                    [0, math.sin(theta), math.cos(theta)]])
    r = _float(lab_mandel_map(sp.Matrix(rot.tolist())))
    assert _numeric_commutator(r, 3, 0, n=500) < 1e-10
    assert _numeric_commutator(r, 3, 1, n=500) > 0.1
    assert rotation_algebra(3, [0, 1, 2]) == ()


def test_d3_mirror_fails_for_an_oblique_normal_numerically():
    flip = _float(sp.diag(1, -1, 1, 1, 1, 1))
    n = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
    assert _numeric_commutator(flip, 3, n, n=500) > 0.1


# ------------------------------------------------------------------ trivial comparisons
def _pairs(dim, schedule):
    return {(e["a"], e["b"]): e for e in trivial_comparisons(dim, schedule)}


def test_d2_alternating_makes_pressureless_and_lab_fpa_one_measurement():
    for schedule in ("alternating", "random_axis", "fixed"):
        entry = _pairs(2, schedule)[("pressureless", "fpa_lab")]
        assert entry["map"] == "q_yy -> -q_yy" and entry["orthogonal"]
        # deviatoric normal-stress kick of pressureless <-> isotropic kick of FPA; shear <->
        # axis rotation (charts: pressureless (1, -1, 0), (0, 0, 1); FPA (1, 1, 0), (0, 0, 2))
        assert entry["perturbation_labels"] == (("dev_n", "dev_s"), ("iso", "rot"))
        assert entry["perturbation_map"] == [["1", "0"], ["0", "1/2"]]


def test_d2_random_direction_separates_pressureless_from_fpa():
    pairs = _pairs(2, "random_direction")
    assert ("pressureless", "fpa_lab") not in pairs
    assert ("pressureless", "fpa_rotated") not in pairs
    assert pairs[("fpa_lab", "fpa_rotated")]["orthogonal"]
    assert pairs[("fpa_lab", "fpa_diagonal")]["orthogonal"]


def test_perturbation_map_matches_the_chart_by_hand():
    pts = landmarks(2)
    m, _, _ = perturbation_map(FLIP_YY, sp.Matrix(pts["pressureless"]),
                               sp.Matrix(pts["fpa_lab"]))
    # (1, 1, 0) + e (1, -1, 0) -> (1, -1, 0) + e (1, 1, 0); (1, 1, 0) + e (0, 0, 1) -> the
    # rotation direction (0, 0, 2) with coordinate 1/2
    assert m == sp.Matrix([[1, 0], [0, sp.Rational(1, 2)]])


def test_d3_axis_algebra_maps_lab_pressureless_onto_lab_fpa():
    # not a signed permutation (no sign pattern makes tr I vanish) but a diagonal scaling of
    # the Mandel components, an element of the continuous algebra: I -> diag(1, 1, -2)
    pts = landmarks(3)
    r = sp.diag(1, 1, -2, 1, 1, 1)
    assert in_symmetry_algebra(r, 3, [0, 1, 2])
    assert same_row_space(sp.Matrix(pts["pressureless_lab"]) * r.T, sp.Matrix(pts["fpa_lab"]))
    assert all(verify_directly(r, 3, a) for a in range(3))
    assert _numeric_commutator(_float(r), 3, 1, n=300) < 1e-10
    # no element of the finite group does it
    g = symmetries(3, [0, 1, 2])
    assert not any(same_row_space(sp.Matrix(pts["pressureless_lab"]) * e.T,
                                  sp.Matrix(pts["fpa_lab"])) for e in g)


@pytest.mark.slow
def test_d3_trivial_comparisons_per_schedule():
    # axis-aligned joining: the exact symmetry algebra relates the lab pressureless point to
    # the lab FPA point (as the mirror does in d = 2), so their rates are one measurement;
    # oblique joining (random_direction) keeps only lab rotations, which relate each point to
    # its rotated copy and never pressureless to FPA
    axis = schedule_symmetries(3, "alternating")
    pairs = {frozenset((c["a"], c["b"])) for c in axis["trivial_comparisons"]}
    assert frozenset(("pressureless_lab", "fpa_lab")) in pairs
    oblique = schedule_symmetries(3, "random_direction")
    pairs = {frozenset((c["a"], c["b"])) for c in oblique["trivial_comparisons"]}
    assert frozenset(("pressureless_lab", "pressureless_rotated")) in pairs
    assert frozenset(("fpa_lab", "fpa_rotated")) in pairs
    assert not any({"pressureless_lab", "fpa_lab"} <= set(p) for p in pairs)
    assert all(c["orthogonal"] for c in oblique["trivial_comparisons"])
