"""Fast exact drift Hessians at numeric d = 3 base points (used by the d = 3 moment-flow
diagram): equal to the force-balance expansion ``expand_join``, and exact rational bases that
keep the class property of the float ensemble bases."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from rgflow import ensembles as ens
from symbolic.conventions import isotropic_mandel
from symbolic.drift import drift_hessians, exact_fpa_base_d3, exact_pressureless_base_d3
from symbolic.stability import (
    expand_join,
    fpa_chart_d2,
    fpa_chart_d3,
    pressureless_chart_d3,
    standard_charts,
)


def _floats(matrix: sp.Matrix) -> np.ndarray:
    return np.array(matrix.tolist(), dtype=float)


@pytest.mark.parametrize("name", ["d3_fpa", "d3_pressureless"])
@pytest.mark.parametrize("normal", [0, 1, 2])
def test_fast_hessians_equal_expand_join_at_the_standard_points(name: str, normal: int) -> None:
    chart = standard_charts()[name]
    fast = drift_hessians(chart, normal)
    slow = expand_join(chart, normal).hessians
    assert len(fast) == chart.n_coords
    assert all((f - s).is_zero_matrix for f, s in zip(fast, slow, strict=True))


def test_exact_bases_keep_the_class_property_and_the_float_values() -> None:
    fpa = ens.fpa_base(3)
    exact = exact_fpa_base_d3(fpa)
    assert (exact * isotropic_mandel(3).T).is_zero_matrix  # exactly traceless rows
    assert np.max(np.abs(_floats(exact) - fpa)) < 1e-15
    pl = ens.pressureless_base(3)
    exact = exact_pressureless_base_d3(pl)
    assert exact.row(0) == isotropic_mandel(3)  # exactly the identity
    gauge = np.diag([np.sqrt(3.0), 1.0, 1.0])
    assert np.max(np.abs(_floats(exact) - gauge @ pl)) < 1e-15


@pytest.mark.parametrize(("cls", "normal"), [("fpa", 2), ("pressureless", 1)])
def test_fast_hessians_equal_expand_join_at_the_ensemble_bases(cls: str, normal: int) -> None:
    """At the irrational ensemble bases (as exact binary rationals): the same exact numbers
    as the full expansion from force balance, whose linear part is I / 2."""
    if cls == "fpa":
        chart = fpa_chart_d3(exact_fpa_base_d3(ens.fpa_base(3)))
    else:
        chart = pressureless_chart_d3(exact_pressureless_base_d3(ens.pressureless_base(3)))
    slow = expand_join(chart, normal)
    assert (slow.linear - sp.eye(9) / 2).is_zero_matrix
    fast = drift_hessians(chart, normal)
    assert all((f - s).is_zero_matrix for f, s in zip(fast, slow.hessians, strict=True))


def test_bad_bases() -> None:
    rows = ens.fpa_base(3).copy()
    rows[1, 0] += 1e-6
    with pytest.raises(ValueError, match="not traceless"):
        exact_fpa_base_d3(rows)
    with pytest.raises(ValueError, match="identity"):
        exact_pressureless_base_d3(ens.fpa_base(3))
    with pytest.raises(ValueError, match="3 x 6"):
        exact_fpa_base_d3(np.zeros((1, 3)))
    with pytest.raises(ValueError, match="numeric base"):
        drift_hessians(fpa_chart_d2(), 0)
