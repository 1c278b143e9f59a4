"""Code-generation bridge: the handwritten numeric kernel ``rgflow.combine`` agrees with the
sympy map at random rational points (projectors to relative 1e-12)."""

from __future__ import annotations

import random

import numpy as np
import pytest
import sympy as sp

from symbolic import block_map
from symbolic.conventions import mandel_to_tensor, projector
from symbolic.derivation import generic_pair

rgflow = pytest.importorskip("rgflow")

CASES = [(2, 0), (2, 1), (3, 0), (3, 1), (3, 2)]


def _q_tensors(rows: sp.Matrix, dim: int) -> np.ndarray:
    """Plain reduced rows q of shape (c, d, d) from exact Mandel rows."""
    return np.array(
        [np.array(mandel_to_tensor(rows.row(a), dim).evalf(20), dtype=float)
         for a in range(rows.rows)])


@pytest.mark.parametrize(("dim", "normal"), CASES)
def test_numeric_combine_matches_sympy_map(dim: int, normal: int) -> None:
    rng = random.Random(2024 + 10 * dim + normal)
    bm = block_map(dim, normal)
    for _ in range(8):
        r1, r2 = generic_pair(dim, normal, rng)
        exact = projector(bm.evaluate(r1, r2))
        exact_f = np.array(exact.evalf(20), dtype=float)
        p1 = rgflow.q_to_p(_q_tensors(r1, dim))
        p2 = rgflow.q_to_p(_q_tensors(r2, dim))
        numeric = rgflow.projector(rgflow.combine(p1, p2, normal))
        err = np.linalg.norm(numeric - exact_f) / np.linalg.norm(exact_f)
        assert err < 1e-12, (dim, normal, err)


def test_bridge_detects_a_wrong_normal() -> None:
    """The comparison has teeth: joining across the other normal disagrees."""
    rng = random.Random(11)
    bm = block_map(2, 0)
    r1, r2 = generic_pair(2, 0, rng)
    exact_f = np.array(projector(bm.evaluate(r1, r2)).evalf(20), dtype=float)
    p1 = rgflow.q_to_p(_q_tensors(r1, 2))
    p2 = rgflow.q_to_p(_q_tensors(r2, 2))
    numeric = rgflow.projector(rgflow.combine(p1, p2, 1))
    assert np.linalg.norm(numeric - exact_f) > 1e-3
