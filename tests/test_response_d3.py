"""d = 3 depth march (rgflow.response.march3): exact solutions, sum rules, refusals.

The frame-fixed FPA constraint ``s_xx = s_yy = s_zz``, ``s_xy = 0`` (rows ``xx - yy``,
``xx + yy - 2 zz``, ``xy``) makes ``s_zz`` obey the 2 + 1 wave equation
``d_z^2 s_zz = (d_x^2 + d_y^2) s_zz``; for any field force balance gives
``d^2 M2/dz^2 = 2 sum (s_xx + s_yy)``, ``M2 = sum ((x - x0)^2 + (y - y0)^2) s_zz``, so here
``M2 = 2 F z^2``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rgflow import ensembles as ens
from rgflow import representation as rep
from rgflow.errors import InputError, MixedTypeFieldError, NearHorizontalCharacteristicError
from rgflow.response import point_load
from rgflow.response.march3 import Response3, march_d3

S2, S6 = 1 / math.sqrt(2), 1 / math.sqrt(6)
FRAME_FPA = np.array([[S2, -S2, 0, 0, 0, 0], [S6, S6, -2 * S6, 0, 0, 0], [0, 0, 0, 0, 0, 1.0]])


def constant3(rows, nx, ny, nz):
    return np.broadcast_to(rep.rows_to_p(np.asarray(rows)[None])[0], (nx, ny, nz) + (3,) * 4)


def noisy_frame_fpa(nx, ny, nz, eps, seed):
    rng = np.random.default_rng(seed)
    rows = FRAME_FPA + eps * rng.standard_normal((nx, ny, nz, 3, 6))
    return rep.rows_to_p(rows)


@pytest.mark.parametrize("limiter,courant", [("none", 0.9), ("unlimited", 0.9), ("none", 1.0)])
def test_frame_fpa_second_moment_is_two_z_squared_curvature(limiter, courant):
    """Linear schemes: d^2 M2/dz^2 = 2 sum (s_xx + s_yy) = 4 F to rounding (their numerical
    variance is linear in z); at Courant number 1 the shift is exact and M2 = 2 z^2 itself."""
    r = march_d3(constant3(FRAME_FPA, 96, 96, 12), (48, 48), limiter=limiter, courant=courant)
    m2 = r.m2
    curvature = m2[2:] - 2 * m2[1:-1] + m2[:-2]
    np.testing.assert_allclose(curvature, 2 * r.row_sums[1:-1, 3], atol=1e-9)
    np.testing.assert_allclose(r.row_sums[:, 3], 2.0, atol=1e-12)  # s_xx + s_yy = 2 s_zz
    if courant == 1.0:
        np.testing.assert_allclose(m2, 2 * np.arange(13) ** 2, atol=1e-9)


def test_frame_fpa_response_is_symmetric_and_inside_the_cone():
    n, h, x0 = 64, 20, 32
    r = march_d3(constant3(FRAME_FPA, n, n, h), (x0, x0))
    x = np.arange(n) - x0
    mirror = (x0 - x) % n  # the column of -x
    szz = r.stress[h, :, :, 2, 2]
    np.testing.assert_allclose(szz, szz[mirror], atol=1e-12)  # x -> -x: exact
    # x <-> y: the split sweeps (x then y, then y then x) are not exactly symmetric; the L1
    # asymmetry is an O(1/z) splitting error near the load (measured 3.0 %, 2.0 %, 1.3 % at
    # z = 10, 20, 40 with the limiter; 1.2 %, 0.5 %, 0.2 % first order)
    for z, bound in ((10, 0.04), (20, 0.03)):
        s = r.stress[z, :, :, 2, 2]
        assert np.abs(s - s.T).sum() / np.abs(s).sum() < bound
    outside = np.maximum(np.abs(x)[:, None], np.abs(x)[None, :]) > h + 6
    # the split scheme's cone is |x|, |y| <= z; the limited scheme's tails beyond it carry
    # < 1e-3 of the load (measured 1.5e-4 beyond 6 cells)
    assert np.abs(szz[outside]).sum() < 1e-3
    # the 2 + 1 wave equation's Green function is negative inside its front
    assert szz[x0, x0] < 0


def test_sum_rules_on_a_disordered_d3_field():
    field = noisy_frame_fpa(24, 20, 12, eps=0.05, seed=3)
    r = point_load(field, (10, 7), force=(0.2, -0.1, 1.0))
    assert isinstance(r, Response3)
    np.testing.assert_allclose(r.row_sums[:, :3], [[0.2, -0.1, 1.0]] * 13, atol=1e-10)


@pytest.mark.parametrize("courant", [1.0])
def test_quasi_two_dimensional_field_reproduces_the_d2_march(courant):
    """A d = 3 field with the d = 2 constraint in the x-z plane, s_yy = 0.3 s_zz and s_xy = 0,
    one cell thick in y (a line load): s_yz stays 0 and (s_xz, s_zz, s_xx) are the d = 2
    march's to rounding."""
    q2 = np.array([[1.0, -0.15], [-0.15, -0.4]])
    rows = [[q2[0, 0], 0, q2[1, 1], 0, math.sqrt(2) * q2[0, 1], 0], [0, 1, -0.3, 0, 0, 0],
            [0, 0, 0, 0, 0, 1.0]]  # fmt: skip
    r3 = march_d3(constant3(rows, 128, 1, 40), (60, 0), courant=courant)
    r2 = point_load(np.broadcast_to(rep.q_to_p(q2[None, None])[0], (128, 40, 2, 2, 2, 2)), 60)
    np.testing.assert_allclose(r3.stress[:, :, 0, 2, 2], r2.stress[:, :, 1, 1], atol=1e-13)
    np.testing.assert_allclose(r3.stress[:, :, 0, 0, 2], r2.stress[:, :, 0, 1], atol=1e-13)
    np.testing.assert_allclose(r3.stress[:, :, 0, 0, 0], r2.stress[:, :, 0, 0], atol=1e-13)
    np.testing.assert_allclose(r3.stress[:, :, 0, 1, 2], 0.0, atol=1e-15)


def test_d3_refusals():
    # the lab-frame FPA point (all shears zero) leaves the in-plane normal stresses free
    lab = [[0, 0, 0, 1.0, 0, 0], [0, 0, 0, 0, 1.0, 0], [0, 0, 0, 0, 0, 1.0]]
    with pytest.raises(NearHorizontalCharacteristicError, match=r"do not fix the in-plane"):
        march_d3(constant3(lab, 4, 4, 2), (1, 1))
    # the ensembles' generic (rotated) FPA base has complex slopes dy/dz (measured
    # -1.27 +- 1.53i along y): not hyperbolic, refused before any march
    with pytest.raises(MixedTypeFieldError, match="not hyperbolic"):
        march_d3(constant3(ens.fpa_base(3), 4, 4, 2), (1, 1))
    good = constant3(FRAME_FPA, 4, 4, 2)
    for kwargs, match in [({"x0": (4, 0)}, "x0"), ({"x0": 1}, "x0"),
                          ({"force": (0.0, 1.0)}, "force"), ({"courant": 1.5}, "courant"),
                          ({"limiter": "x"}, "limiter")]:  # fmt: skip
        args = {"x0": (1, 1)} | kwargs
        with pytest.raises(InputError, match=match):
            march_d3(good, **args)
    with pytest.raises(InputError, match="expected shape"):
        march_d3(np.zeros((4, 4, 2, 2, 2, 2, 2)), (1, 1))
    with pytest.raises(InputError, match="d = 3 has the depth march only"):
        point_load(good, (1, 1), method="elliptic")


def test_hyperbolic_cells_map():
    from rgflow.response.march3 import hyperbolic_cells

    field = np.array(constant3(FRAME_FPA, 2, 2, 2))
    field[1, 0, 1] = rep.rows_to_p(ens.fpa_base(3)[None])[0]  # complex slopes along y
    lab = [[0, 0, 0, 1.0, 0, 0], [0, 0, 0, 0, 1.0, 0], [0, 0, 0, 0, 0, 1.0]]
    field[0, 1, 0] = rep.rows_to_p(np.array(lab)[None])[0]  # in-plane stresses not fixed
    expected = np.ones((2, 2, 2), bool)
    expected[1, 0, 1] = expected[0, 1, 0] = False
    np.testing.assert_array_equal(hyperbolic_cells(field), expected)
