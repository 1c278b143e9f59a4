"""homogenize with a stated accuracy: the one-step error estimate against the refined limit,
the refinement ladder to a tolerance with Richardson extrapolation, and no convergence (no
periodic truth) for a hyperbolic field."""

from __future__ import annotations

import numpy as np
import pytest

import rgflow
from rgflow.errors import InputError
from rgflow.homogenize.batch import draw_field


@pytest.fixture(scope="module")
def elliptic():
    field = draw_field(2, "near_pressureless", 16, 1, eps=0.1)
    reference = rgflow.homogenize(field, tol=1e-6, max_factor=32)
    return field, reference


def test_one_step_estimate_brackets_the_error_of_the_unrefined_solve(elliptic):
    field, reference = elliptic
    plain = rgflow.homogenize(field)
    actual = float(np.linalg.norm(plain.projector - reference.projector))
    # the limit itself is known to ~4e-5 (its own estimate), far below the 6e-3 error here
    assert reference.error_estimate < 0.02 * actual
    assert 0.7 * actual <= plain.error_estimate <= 3.0 * actual
    assert plain.refinement == 1 and plain.converged is None


def test_tolerance_is_met_with_richardson_extrapolation(elliptic):
    field, reference = elliptic
    result = rgflow.homogenize(field, tol=1e-3)
    assert result.converged
    assert result.error_estimate < 1e-3
    assert 0.5 <= result.order <= 4.0  # an established order: the Richardson route
    actual = float(np.linalg.norm(result.projector - reference.projector))
    assert actual < 1e-3
    # extrapolation beats the finest level it was built from
    finest = rgflow.homogenize(rgflow.homogenize.refine_field(field, result.refinement))
    assert actual < float(np.linalg.norm(finest.projector - reference.projector))
    assert result.p is not None and result.is_block_constraint


def test_constant_field_converges_at_once():
    q = np.array([1.0, 0.3, 0.2])
    p = rgflow.rows_to_p(np.tile(q / np.linalg.norm(q), (64, 1)).reshape(-1, 1, 3))
    result = rgflow.homogenize(p.reshape(8, 8, 2, 2, 2, 2), tol=1e-8)
    assert result.converged and result.refinement == 2
    assert result.distance_to(p[0]) < 1e-10


def test_hyperbolic_field_does_not_converge():
    # near-FPA: the periodic problem of a hyperbolic operator has no refined limit
    field = draw_field(2, "near_fpa", 16, 1, eps=0.01)
    result = rgflow.homogenize(field, tol=1e-4, max_factor=8)
    assert result.converged is False
    assert result.error_estimate > 1e-4


def test_bad_tolerances_name_the_argument():
    field = draw_field(2, "near_pressureless", 4, 1, eps=0.1)
    with pytest.raises(InputError, match="tol"):
        rgflow.homogenize(field, tol=0.0)
    with pytest.raises(InputError, match="max_factor"):
        rgflow.homogenize(field, tol=1e-3, max_factor=3)
