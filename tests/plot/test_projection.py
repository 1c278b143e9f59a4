"""The equal-area disk of d = 2 constraints: landmarks, inverse, gauge, area faithfulness."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rgflow as rg
from rgflow.plot import projection as pj
from rgflow.pool.history import population_history

finite = st.floats(-10, 10, allow_nan=False)


def _mandel(q):
    return rg.to_mandel(np.asarray(q, dtype=float))


def test_landmarks():
    # pressureless point q = I at the centre
    x, y = pj.to_disk(_mandel(np.eye(2)))
    assert abs(x[0]) < 1e-12 and abs(y[0]) < 1e-12
    # traceless (FPA) constraints on the rim, at angle 2 theta
    for theta in np.linspace(0, math.pi, 7, endpoint=False):
        c, s = math.cos(theta), math.sin(theta)
        rot = np.array([[c, -s], [s, c]])
        q = rot @ np.diag([1.0, -1.0]) @ rot.T
        x, y = pj.to_disk(_mandel(q))
        assert math.hypot(x[0], y[0]) == pytest.approx(1.0)
        # the rim identifies theta with theta + 90 deg (q ~ -q)
        phi = math.atan2(y[0], x[0])
        assert np.isclose(np.mod(phi - 2 * theta, math.pi), 0.0, atol=1e-9) or np.isclose(
            np.mod(phi - 2 * theta, math.pi), math.pi, atol=1e-9
        )
    # parabolic boundary: det q = 0 (e.g. q = diag(1, 0)) on the circle chi = 1/2
    x, y = pj.to_disk(_mandel(np.diag([1.0, 0.0])))
    assert math.hypot(x[0], y[0]) == pytest.approx(pj.PARABOLIC_RADIUS)
    assert pj.radius_of_chi(0.0) == 1.0 and pj.radius_of_chi(1.0) == 0.0


@settings(max_examples=60, deadline=None)
@given(st.tuples(finite, finite, finite), st.floats(-5, 5).filter(lambda s: abs(s) > 1e-3))
def test_gauge_chi_det_and_inverse(v, scale):
    v = np.array(v)
    if np.linalg.norm(v) < 1e-6:
        return
    x1, y1 = pj.to_disk(v)
    x2, y2 = pj.to_disk(scale * v)
    assert np.allclose([x1, y1], [x2, y2], atol=1e-9) or math.hypot(x1[0], y1[0]) > 1 - 1e-9
    q = rg.from_mandel(v / np.linalg.norm(v))
    chi = np.trace(q) ** 2 / 2.0
    assert pj.chi_of_radius(math.hypot(x1[0], y1[0])) == pytest.approx(chi, abs=1e-9)
    # hyperbolic (det q < 0) iff outside the parabolic circle
    det = np.linalg.det(q)
    if abs(det) > 1e-6:
        assert (det < 0) == (math.hypot(x1[0], y1[0]) > pj.PARABOLIC_RADIUS)
    back = pj.from_disk(x1, y1)[0]
    assert abs(abs(back @ v / np.linalg.norm(v)) - 1.0) < 1e-9  # same point of RP^2


def test_principal_angle():
    for theta in (0.0, 0.3, 1.0, 2.0, 3.0):
        c, s = math.cos(theta), math.sin(theta)
        rot = np.array([[c, -s], [s, c]])
        q = rot @ np.diag([2.0, 0.5]) @ rot.T
        assert pj.principal_angle(_mandel(q))[0] == pytest.approx(theta % math.pi)
        assert pj.principal_angle(-_mandel(q))[0] == pytest.approx(theta % math.pi)


def test_equal_area_uniform_measure():
    """Rotation-invariant Gaussian constraints are uniform on RP^2: equal bins, equal counts."""
    rows = population_history(2, "gaussian", 40000, 0, seed=5)[0]
    counts = pj.disk_histogram(rows, 4, 8)
    assert counts.sum() == 40000
    expected = 40000 / counts.size
    chi2 = float(np.sum((counts - expected) ** 2 / expected))
    assert chi2 < 31 + 5 * math.sqrt(62)  # 31 degrees of freedom, generous
    # the elliptic cap (inside the parabolic circle) holds 1 - 1/sqrt2 of the measure
    x, y = pj.to_disk(rows)
    inside = np.mean(np.hypot(x, y) < pj.PARABOLIC_RADIUS)
    assert inside == pytest.approx(1 - 1 / math.sqrt(2), abs=0.01)


def test_bad_rows():
    with pytest.raises(ValueError, match="d = 2"):
        pj.to_disk(np.zeros((4, 3, 6)) + 1.0)
    with pytest.raises(ValueError, match="nonzero"):
        pj.to_disk(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="unit disk"):
        pj.from_disk(1.0, 1.0)
