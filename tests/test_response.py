"""Point-load response (rgflow.response): exact solutions, sum rules, typed refusals.

Exact solutions derived from force balance ``d_z t + d_x (A t) = 0``, ``t = (s_xz, s_zz)``,
``A = [[-2 q_xz/q_xx, -q_zz/q_xx], [1, 0]]``: ``A`` has eigenvectors ``(s, 1)`` for the slopes
``s`` (roots of ``q_xx s^2 + 2 q_xz s + q_zz = 0``), so a load ``(F_x, F_z)`` splits into rays
of ``s_zz`` weights ``w_+ = (F_x - s_- F_z)/(s_+ - s_-)``, ``w_- = F_z - w_+``, carried along
``x0 + s z``; on a ray ``s_xx = s^2 w``, hence ``sum s_xx = s_+^2 w_+ + s_-^2 w_-``
(``-(q_zz/q_xx) F_z`` for ``F_x = 0``).  Crossing into a layer of slopes ``(r_-, r_+)`` a ray of
slope ``s`` splits as ``(s, 1) = c_+ (r_+, 1) + c_- (r_-, 1)``,
``c_+ = (s - r_-)/(r_+ - r_-)``.
"""

from __future__ import annotations

import numpy as np
import pytest

from rgflow import ensembles as ens
from rgflow import representation as rep
from rgflow.errors import InputError, MixedTypeFieldError, NearHorizontalCharacteristicError
from rgflow.homogenize import homogenize, refine_field
from rgflow.response import elliptic, functionals, march, point_load, surface_load
from rgflow.response.fields import validate_field


def constant_field(q, n_cols, n_rows):
    return np.broadcast_to(rep.q_to_p(np.asarray(q, float)[None]), (n_cols, n_rows, 2, 2, 2, 2))


def q_with_slopes(s_minus, s_plus):
    """``q`` (``q_xx = 1``) whose characteristic slopes are ``s_minus``, ``s_plus``."""
    return np.array([[1.0, -(s_plus + s_minus) / 2], [-(s_plus + s_minus) / 2, s_plus * s_minus]])


def window(x, centre, half=12):
    return np.abs(x - centre) <= half


def lorentzian(n_cols, x0, z, a, b, force=1.0, images=60):
    """Periodised half-space response (F/pi) b z / ((x - a z)^2 + b^2 z^2)."""
    x = np.arange(n_cols)[:, None] - x0 + n_cols * np.arange(-images, images + 1)[None]
    return (force / np.pi * b * z / ((x - a * z) ** 2 + (b * z) ** 2)).sum(1)


def disordered(ensemble, n_cols, n_rows, seed, **params):
    rows = ens.draw_ensemble(2, ensemble, n_cols * n_rows, seed, **params)
    return rep.rows_to_p(rows).reshape(n_cols, n_rows, 2, 2, 2, 2)


# ------------------------------------------------------------------------- hyperbolic, exact
def test_constant_fpa_gives_two_exact_rays():
    """q = diag(1, -1): slopes +-1, Courant number 1, so the march is the exact shift."""
    n_cols, n_rows, x0 = 64, 24, 30
    r = point_load(constant_field([[1, 0], [0, -1]], n_cols, n_rows), x0)
    assert r.method == "march"
    assert np.all(r.substeps == 1)
    for z in range(1, n_rows + 1):
        expected = np.zeros(n_cols)
        expected[[x0 - z, x0 + z]] = 0.5
        np.testing.assert_allclose(r.stress[z, :, 1, 1], expected, atol=1e-12)
        # the right-going ray carries s_xz = +F/2, the left-going -F/2
        assert r.stress[z, x0 + z, 0, 1] == pytest.approx(0.5, abs=1e-12)
        assert r.stress[z, x0 - z, 0, 1] == pytest.approx(-0.5, abs=1e-12)
    np.testing.assert_allclose(r.row_sums[:, 2], 1.0, atol=1e-10)
    np.testing.assert_allclose(r.row_sums[:, 1], 0.0, atol=1e-10)


@pytest.mark.parametrize("limiter", ["vanleer", "none"])
def test_constant_hyperbolic_ray_weights_centres_and_sigma_xx(limiter):
    s_minus, s_plus = -0.5, 0.8
    q = q_with_slopes(s_minus, s_plus)
    n_cols, n_rows, x0 = 256, 64, 100
    r = point_load(constant_field(q, n_cols, n_rows), x0, limiter=limiter)
    x = np.arange(n_cols)
    szz = r.stress[n_rows, :, 1, 1]
    w_plus, w_minus = -s_minus / (s_plus - s_minus), s_plus / (s_plus - s_minus)
    for weight, slope in ((w_plus, s_plus), (w_minus, s_minus)):
        centre = x0 + slope * n_rows
        near = window(x, centre)
        assert szz[near].sum() == pytest.approx(weight, abs=1e-3)
        assert abs((x[near] * szz[near]).sum() / szz[near].sum() - centre) < 1.0
    # every plane: sum s_xx = -(q_zz/q_xx) F exactly (sum s_xz = 0 is conserved)
    np.testing.assert_allclose(r.row_sums[:, 0], -q[1, 1] / q[0, 0], atol=1e-8)
    rays = r.rays
    np.testing.assert_allclose(rays["weight"][1:], [[w_minus, w_plus]] * n_rows, atol=1e-10)
    np.testing.assert_allclose(rays["centre"][n_rows], x0 + n_rows * np.array([s_minus, s_plus]),
                               atol=1.0)  # fmt: skip


def test_negative_ray_when_slopes_have_one_sign():
    """s_- = 0.3, s_+ = 0.9: w_+ = -s_-/(s_+ - s_-) = -0.5 < 0, w_- = 1.5."""
    q = q_with_slopes(0.3, 0.9)
    n_cols, n_rows, x0 = 256, 100, 40
    r = point_load(constant_field(q, n_cols, n_rows), x0)
    x = np.arange(n_cols)
    szz = r.stress[n_rows, :, 1, 1]
    assert szz[window(x, x0 + 0.9 * n_rows)].sum() == pytest.approx(-0.5, abs=1e-3)
    assert szz[window(x, x0 + 0.3 * n_rows)].sum() == pytest.approx(1.5, abs=1e-3)
    assert r.negative_mass[n_rows] == pytest.approx(0.5, abs=1e-3)
    assert r.negative_mass[0] == 0.0


def test_laminate_ray_splitting_recursion():
    """Two layers (q depends on z only): each ray of the top layer splits in two at the
    interface; the four bottom rays have the recursion's weights and positions."""
    top, bottom = (-0.5, 0.8), (-0.9, 0.6)
    n_cols, h_top, h_bottom, x0 = 256, 60, 30, 128
    field = np.concatenate(
        [constant_field(q_with_slopes(*top), n_cols, h_top),
         constant_field(q_with_slopes(*bottom), n_cols, h_bottom)], axis=1)  # fmt: skip
    r = point_load(field, x0)
    lo, hi = bottom
    expected = []
    for s, w in ((top[1], -top[0] / (top[1] - top[0])), (top[0], top[1] / (top[1] - top[0]))):
        c_plus = (s - lo) / (hi - lo)
        for slope, share in ((hi, c_plus), (lo, 1 - c_plus)):
            expected.append((x0 + s * h_top + slope * h_bottom, w * share))
    x = np.arange(n_cols)
    szz = r.stress[h_top + h_bottom, :, 1, 1]
    centres = sorted(c for c, _ in expected)
    assert min(np.diff(centres)) > 30  # the four rays are resolved
    for centre, weight in expected:
        near = window(x, centre)
        assert szz[near].sum() == pytest.approx(weight, abs=2e-3)
        assert abs((x[near] * szz[near]).sum() / szz[near].sum() - centre) < 1.0


# ------------------------------------------------------------------------- sum rules
def test_sum_rules_on_a_disordered_hyperbolic_field():
    """sum s_zz = F_z and sum s_xz = F_x on every plane: the march is conservative."""
    field = disordered("near_fpa", 96, 48, seed=5, eps=0.1)
    r = point_load(field, 40, force=(0.3, 1.0))
    np.testing.assert_allclose(r.row_sums[:, 2], 1.0, atol=1e-10)
    np.testing.assert_allclose(r.row_sums[:, 1], 0.3, atol=1e-10)
    assert np.all(r.substeps >= 1)


@pytest.mark.parametrize("limiter,tol", [("none", 1e-9), ("unlimited", 1e-9), ("vanleer", 0.03)])
def test_second_moment_curvature_is_twice_sum_sigma_xx(limiter, tol):
    """d^2 M2/dz^2 = 2 sum s_xx (constant field, before wrap-around).  The linear schemes add a
    numerical variance linear in z, invisible to the second difference: exact to rounding.
    The limiter is nonlinear: its extra variance is stated at 3 % of 2 sum s_xx (measured
    1.4 %)."""
    q = q_with_slopes(-0.5, 0.8)
    n_cols, n_rows, x0 = 256, 80, 128
    r = point_load(constant_field(q, n_cols, n_rows), x0, limiter=limiter)
    m2 = r.m2
    curvature = m2[2:] - 2 * m2[1:-1] + m2[:-2]
    twice = 2 * r.row_sums[1:-1, 0]
    assert np.max(np.abs(curvature - twice)[4:]) <= tol * np.max(np.abs(twice))
    # first moment: dM1/dz = sum s_xz = 0 here, so the centre stays at the load (the linear
    # schemes move each ray's centroid exactly; the limiter's bias, measured 0.06, within 0.1)
    np.testing.assert_allclose(r.centre, x0, atol=1e-9 if limiter != "vanleer" else 0.1)


@pytest.mark.parametrize("slopes", [(-0.5, 0.8), (0.3, 0.9), (-0.9, -0.2), (-0.1, 0.1)])
def test_first_moment_rule_is_exact_in_the_linear_modes_and_bounded_with_the_limiters(slopes):
    """M1(z) = F_x z: to rounding with "none" and "unlimited" on a constant field; with the
    limiters within the stated FIRST_MOMENT_OFFSET (of sum |s_zz|), and not to rounding (the
    offset is real, measured 0.06-0.2); on a disordered field "unlimited" keeps it exactly."""
    bound = march.FIRST_MOMENT_OFFSET["constant field"]
    assert set(bound) == set(march.LIMITERS)
    n_cols, n_rows, x0 = 512, 96, 256
    field = constant_field(q_with_slopes(*slopes), n_cols, n_rows)
    worst = dict.fromkeys(march.LIMITERS, 0.0)
    for limiter in march.LIMITERS:
        for force in ((0.0, 1.0), (1.0, 0.0), (-0.7, 0.4)):
            r = point_load(field, x0, force=force, limiter=limiter)
            m1 = functionals.moments(r.stress, x0)[1]
            mass = np.abs(r.stress[..., 1, 1]).sum(-1)
            # plane 0 of a tangential load carries no s_zz: from plane 1
            offset = np.abs(m1 - force[0] * np.arange(n_rows + 1))[1:] / mass[1:]
            assert np.all(np.isfinite(offset))
            worst[limiter] = max(worst[limiter], float(offset.max()))
    for limiter, value in worst.items():
        assert value <= max(bound[limiter], 1e-12), (limiter, value)
    assert min(worst["vanleer"], worst["mc"]) > 0.03
    field = disordered("near_fpa", 256, 48, seed=3, eps=0.1)
    r = point_load(field, 128, force=(0.3, 1.0), limiter="unlimited")
    m1 = functionals.moments(r.stress, 128)[1]
    np.testing.assert_allclose(m1, 0.3 * np.arange(49), atol=1e-10)


def test_response_is_local_before_the_rays_wrap():
    """Changing cells outside the discrete cone of dependence changes nothing inside it."""
    n_cols, n_rows, x0 = 256, 20, 128
    field = disordered("near_fpa", n_cols, n_rows, seed=11, eps=0.05).copy()
    base = point_load(field, x0)
    # a sub-step updates a cell from its neighbours up to 2 cells away (limiter's upwind wave)
    reach = int(2 * base.substeps.sum()) + 2
    far = np.abs(np.arange(n_cols) - x0) > reach
    assert far.any()
    field[far] = disordered("near_fpa", n_cols, n_rows, seed=12, eps=0.05)[far]
    other = point_load(field, x0)
    near = ~far
    np.testing.assert_array_equal(other.stress[:, near], base.stress[:, near])


# ------------------------------------------------------------------------- elliptic
@pytest.mark.parametrize("q", [[[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.3], [0.3, 0.5]],
                               [[0.5, -0.2], [-0.2, 2.0]]])  # fmt: skip
def test_constant_elliptic_field_gives_the_half_space_lorentzian(q):
    """(F/pi) b z / ((x - a z)^2 + b^2 z^2), a = -q_xz/q_xx, b = sqrt(det q)/|q_xx|, periodised:
    within 3 % (L1) at depths 8..32 (H = 128: the base's influence ~ exp(-2 pi b (2H - z)/L)
    < 2e-3; the discretisation error is second order, 1-3 % at z = 4, < 1 % from z = 8)."""
    q = np.asarray(q)
    n_cols, n_rows, x0 = 128, 128, 40
    r = point_load(constant_field(q, n_cols, n_rows), x0)
    assert r.method == "elliptic"
    a, b = -q[0, 1] / q[0, 0], np.sqrt(np.linalg.det(q)) / abs(q[0, 0])
    for z in (8, 16, 24, 32):
        exact = lorentzian(n_cols, x0, z, a, b)
        assert np.abs(r.stress[z, :, 1, 1] - exact).sum() / exact.sum() < 0.03
    np.testing.assert_allclose(r.row_sums[:, 2], 1.0, atol=1e-10)
    # the centre drifts like the (periodised) Lorentzian's
    exact = lorentzian(n_cols, x0, 16, a, b)
    dx = (np.arange(n_cols) - x0 + n_cols // 2) % n_cols - n_cols // 2
    assert r.centre[16] == pytest.approx(x0 + (dx * exact).sum() / exact.sum(), abs=0.2)


@pytest.mark.parametrize("q", [[[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.3], [0.3, 0.5]]])
@pytest.mark.parametrize("problem", sorted(elliptic.PROBLEMS))
@pytest.mark.parametrize("n_cols", [1, 2, 16])
def test_elliptic_matrix_stores_no_explicit_zeros(q, problem, n_cols):
    """q_xz = 0 (q = I) gives zero shear coefficients, and a period of 1 or 2 columns cancels
    duplicate entries; SuperLU factorises the stored pattern while the METIS ordering drops
    them (a 512 x 512 q = I solve took > 420 s; the timing is in benchmarks/bench_response.py).
    """
    cells = validate_field(constant_field(q, n_cols, 8))
    matrix = elliptic._slab_matrix(cells, problem)
    assert matrix.nnz > 0 and np.all(matrix.data != 0.0)


def half_space_point_force(n_cols, x0, z, q, force):
    """Periodised half-space traction ``(s_xz, s_zz)`` of a point force ``(F_x, F_z)`` on a
    constant elliptic ``q``: ``t = Re[(lam, 1) G(xi)]``, ``xi = x - lam z``,
    ``lam = a + i b`` (the eigenvector ``(lam, 1)`` of ``A``), ``G = -i (F_z + F_x/lam) / (pi
    xi)``; on the surface ``s_zz -> F_z delta + ...``, ``s_xz -> F_x delta + ...`` (the point
    parts; the rest are the conjugate ``1/x`` tails).  ``1/xi`` periodised as
    ``(pi/L) cot(pi xi / L)``.  ``F_z`` alone gives the Lorentzian of :func:`lorentzian`."""
    a, b = _lorentzian_ab(np.asarray(q, float))
    lam = a + 1j * b
    periodic = (np.pi / n_cols) / np.tan(np.pi * (np.arange(n_cols) - x0 - lam * z) / n_cols)
    g = -1j * (force[1] + force[0] / lam) / np.pi * periodic
    return np.real(lam * g), np.real(g)


@pytest.mark.parametrize("q", [[[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.3], [0.3, 0.5]],
                               [[0.5, -0.2], [-0.2, 2.0]]])  # fmt: skip
def test_constant_elliptic_field_under_a_tangential_load_is_the_half_space_solution(q):
    """F_x alone: s_xz is the Lorentzian (F_x/pi) b z / |xi|^2 and s_zz its conjugate
    F_x b (2 a z - x) / (pi |lam|^2 |xi|^2), periodised, within 3 % (L1) at depths 8..32
    (measured <= 0.8 %; against depth z - 1/2 instead 3.5-5.3 % at z = 8, so the test sees
    the plane's depth).  s_zz is compared with its row mean removed: a uniform s_zz is an
    exact solution without surface shear, which the half space fixes by decay (principal-value
    sum a F_x / |lam|^2) and the slab by its base (sum 0, the sum rule)."""
    q = np.asarray(q)
    n_cols, n_rows, x0 = 128, 128, 40
    r = point_load(constant_field(q, n_cols, n_rows), x0, force=(1.0, 0.0))
    assert r.method == "elliptic" and r.details["problems"] == ["tangential"]
    for z in (8, 16, 24, 32):
        sxz, szz = half_space_point_force(n_cols, x0, z, q, (1.0, 0.0))
        assert np.abs(r.stress[z, :, 0, 1] - sxz).sum() / np.abs(sxz).sum() < 0.03
        centred = szz - szz.mean()
        got = r.stress[z, :, 1, 1] - r.stress[z, :, 1, 1].mean()
        assert np.abs(got - centred).sum() / np.abs(centred).sum() < 0.03
    np.testing.assert_allclose(r.row_sums[:, 1], 1.0, atol=1e-10)
    np.testing.assert_allclose(r.row_sums[:, 2], 0.0, atol=1e-10)
    # the stress tensor closes with the constraint (s_xx from the local q)
    np.testing.assert_allclose(
        q[0, 0] * r.stress[1:, :, 0, 0] + 2 * q[0, 1] * r.stress[1:, :, 0, 1]
        + q[1, 1] * r.stress[1:, :, 1, 1], 0.0, atol=1e-12)


def test_elliptic_point_force_matches_the_half_space_and_is_linear_in_the_load():
    """(F_x, F_z) = (0.6, -1.0) on a constant anisotropic q: against the exact point force
    (an independent route: the superposition is done on the complex potential G) within 3 %
    L1 of s_xz and of the mean-free s_zz at z = 8, 24; and on a disordered elliptic field
    (eps 0.1) the response is F_x resp(1, 0) + F_z resp(0, 1) to rounding, with the row sums
    F_x, F_z on every plane (1e-10)."""
    q = np.array([[1.0, 0.3], [0.3, 0.5]])
    n_cols, n_rows, x0, force = 128, 96, 64, (0.6, -1.0)
    r = point_load(constant_field(q, n_cols, n_rows), x0, force=force)
    assert r.details["problems"] == ["normal", "tangential"]
    for z in (8, 24):
        sxz, szz = half_space_point_force(n_cols, x0, z, q, force)
        got_xz = r.stress[z, :, 0, 1] - r.stress[z, :, 0, 1].mean()
        got_zz = r.stress[z, :, 1, 1] - r.stress[z, :, 1, 1].mean()
        for got, exact in ((got_xz, sxz - sxz.mean()), (got_zz, szz - szz.mean())):
            assert np.abs(got - exact).sum() / np.abs(exact).sum() < 0.03
    field = disordered("near_pressureless", 48, 32, seed=4, eps=0.1)
    tangential, normal = point_load(field, 9, (1.0, 0.0)), point_load(field, 9, (0.0, 1.0))
    both = point_load(field, 9, force)
    assert both.method == "elliptic"
    np.testing.assert_allclose(both.stress, force[0] * tangential.stress
                               + force[1] * normal.stress, atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(both.row_sums[:, 1], force[0], atol=1e-10)
    np.testing.assert_allclose(both.row_sums[:, 2], force[1], atol=1e-10)
    # a distributed load of both components: the sum of its point loads
    traction = np.zeros((48, 2))
    traction[3], traction[30] = (0.4, 1.0), (-0.7, 0.2)
    parts = point_load(field, 3, (0.4, 1.0)).stress + point_load(field, 30, (-0.7, 0.2)).stress
    np.testing.assert_allclose(surface_load(field, traction).stress, parts, atol=1e-12)


# ------------------------------------------------------------------------- typed refusals
def test_mixed_type_field_is_refused_naming_cells_and_types():
    field = np.concatenate([constant_field([[1, 0], [0, -1]], 8, 3),
                            constant_field([[1, 0], [0, 1]], 8, 2)], axis=1)  # fmt: skip
    with pytest.raises(MixedTypeFieldError, match=r"hyperbolic.*\(0, 0\).*elliptic.*\(0, 3\)"):
        point_load(field, 2)


def test_parabolic_cells_are_refused():
    field = constant_field([[1, 0], [0, -1]], 8, 4).copy()
    field[3, 2] = rep.q_to_p(np.array([[[[1.0, 0.0], [0.0, 0.0]]]]))[0]
    with pytest.raises(MixedTypeFieldError, match=r"parabolic.*\(3, 2\)"):
        point_load(field, 2)


def test_near_horizontal_characteristics_are_refused_naming_cells():
    field = constant_field([[1, 0], [0, -1]], 8, 4).copy()
    field[5, 1] = rep.q_to_p(np.array([[[[1e-4, 0.0], [0.0, -1.0]]]]))[0]  # slope 100
    with pytest.raises(NearHorizontalCharacteristicError, match=r"\(5, 1\)"):
        point_load(field, 2)
    r = point_load(field, 2, max_substeps=128)  # allowed when the sub-steps are granted
    assert r.substeps[1] == 100
    np.testing.assert_allclose(r.row_sums[:, 2], 1.0, atol=1e-10)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"p_field": np.zeros((8, 4, 2, 2))}, "p_field: expected shape"),
        ({"p_field": np.zeros((8, 4, 3, 3, 3, 3))}, "p_field: expected shape"),
        ({"x0": 8}, "x0"),
        ({"x0": 1.5}, "x0"),
        ({"force": (0.0, np.nan)}, "force"),
        ({"force": (0.0, 0.0)}, "force"),
        ({"method": "elliptic"}, "method"),
        ({"method": "fourier"}, "method"),
        ({"limiter": "superbee"}, "limiter"),
        ({"max_substeps": 0}, "max_substeps"),
    ],
)
def test_bad_input_is_refused(kwargs, match):
    args = {"p_field": constant_field([[1, 0], [0, -1]], 8, 4), "x0": 2}
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        point_load(**args)


@pytest.mark.parametrize(
    "p_field",
    [np.zeros((0, 4, 2, 2, 2, 2)), "field", np.zeros((8, 4, 3, 3, 3, 3)), [[1.0], [1.0, 2.0]],
     np.zeros((8, 0, 2, 2, 2, 2))],
)  # fmt: skip
def test_the_field_shape_is_checked_before_the_load_column(p_field):
    """An empty field, a string, a 6-dimensional d = 3 array, a ragged list: the message names
    the field's shape, not an x0 range such as "0..-1"."""
    with pytest.raises(InputError, match="p_field: ") as caught:
        point_load(p_field, 2)
    assert "x0" not in str(caught.value)


def test_d3_force_none_is_an_input_error():
    field = np.zeros((4, 4, 2, 3, 3, 3, 3))
    for force in (None, 1.0):
        with pytest.raises(InputError, match="force: expected three numbers"):
            point_load(field, (1, 1), force=force)


def test_non_finite_field_is_refused():
    field = constant_field([[1, 0], [0, -1]], 8, 4).copy()
    field[1, 1, 0, 1, 0, 0] = np.inf
    with pytest.raises(InputError, match="non-finite"):
        point_load(field, 2)


def test_march_on_an_elliptic_field_is_refused():
    field = constant_field([[1, 0], [0, 1]], 8, 4)
    with pytest.raises(MixedTypeFieldError, match="'march' is not well posed"):
        point_load(field, 2, method="march")


# ------------------------------------------------------------------------- elliptic vs homogenize
def _lorentzian_ab(q):
    return -q[0, 1] / q[0, 0], np.sqrt(np.linalg.det(q)) / abs(q[0, 0])


def _translation_mean(field, x0, period):
    """Mean response over the load positions of one period (the ensemble of translations)."""
    return np.mean([np.roll(point_load(field, x0 + x).stress[:, :, 1, 1], -x, axis=1)
                    for x in range(period)], axis=0)  # fmt: skip


@pytest.mark.parametrize("axis", [0, 1])
def test_laminate_far_field_is_the_lorentzian_of_the_homogenized_constraint(axis):
    """A periodic laminate of two contrasting elliptic layers: far from the load the mean
    response is the Lorentzian of homogenize's effective constraint (for laminates the exact
    mean of q / q_tt), within 2 % L1 at z = 16, 32 (measured 0.25-0.5 %); the naive mean of
    the unit-normalised q is 12-25 % off, so the test separates the two."""
    layer = [np.array([[1.0, 0.4], [0.4, 0.5]])] * 2 + [np.array([[0.3, -0.1], [-0.1, 2.0]])] * 2
    period, n_cols, n_rows, x0 = 4, 128, 128, 64
    tile = np.zeros((period, period, 2, 2, 2, 2))
    for k, q in enumerate(layer):
        p = rep.q_to_p(q[None, None])[0]
        if axis == 1:
            tile[:, k] = p
        else:
            tile[k, :] = p
    effective = rep.p_to_q(homogenize(tile).p)[0]
    naive = np.mean([q / np.linalg.norm(q) for q in layer], axis=0)
    field = np.tile(tile, (n_cols // period, n_rows // period, 1, 1, 1, 1))
    profile = _translation_mean(field, x0, period if axis == 0 else 1)
    for z in (16, 32):
        for q, bound in ((effective, 0.02), (naive, None)):
            exact = lorentzian(n_cols, x0, z, *_lorentzian_ab(q))
            distance = np.abs(profile[z] - exact).sum()
            if bound is None:
                assert distance > 0.1
            else:
                assert distance < bound


def test_random_elliptic_tile_response_approaches_refined_homogenize():
    """A random 4 x 4 tile of positive-definite q, tiled: the far-field mean response is
    closest to the Lorentzian of homogenize's constraint refined 8 x 8 per cell (homogenize's
    own stencil is first order), measured L1 0.004 at z = 32 against 0.061 unrefined."""
    rng = np.random.default_rng(3)
    rng.standard_normal((16, 2, 2))  # the measured draw is the second of this stream
    cells = []
    for _ in range(16):
        a = rng.standard_normal((2, 2))
        cells.append(a @ a.T + 0.2 * np.eye(2))
    tile = rep.q_to_p(np.array(cells)[:, None]).reshape(4, 4, 2, 2, 2, 2)
    field = np.tile(tile, (32, 32, 1, 1, 1, 1))
    profile = _translation_mean(field, 64, 4)
    distances = []
    for s in (1, 8):
        q = rep.p_to_q(homogenize(refine_field(tile, s)).p)[0]
        distances.append(np.abs(profile[32] - lorentzian(128, 64, 32, *_lorentzian_ab(q))).sum())
    assert distances[1] < 0.02
    assert distances[1] < 0.5 * distances[0]


@pytest.mark.parametrize("ensemble", ["near_fpa", "near_pressureless"])
def test_surface_load_is_the_superposition_of_point_loads(ensemble):
    """Both problems are linear in the load: a distributed load is the sum of point loads (for
    the march with a linear scheme: the wave limiter makes the second-order march nonlinear)."""
    field = disordered(ensemble, 32, 16, seed=2, eps=0.1)
    opts = {"limiter": "unlimited"} if ensemble == "near_fpa" else {}
    fx = 0.2 if ensemble == "near_fpa" else 0.0
    traction = np.zeros((32, 2))
    traction[5] = (fx, 1.0)
    traction[20] = (0.0, -0.5)
    total = surface_load(field, traction, **opts)
    parts = (point_load(field, 5, (fx, 1.0), **opts).stress
             + point_load(field, 20, (0.0, -0.5), **opts).stress)  # fmt: skip
    np.testing.assert_allclose(total.stress, parts, atol=1e-12)
    assert total.force == pytest.approx((fx, 0.5))
    with pytest.raises(InputError, match="traction"):
        surface_load(field, np.zeros((31, 2)))


# ------------------------------------------------------------------------- linearity of the march
def _superposition_defect(field, limiter, loads):
    """max over planes of |resp(sum) - sum resp|_1 / |sum resp|_1 for s_zz."""
    traction = np.zeros((field.shape[0], 2))
    parts = 0.0
    for x, force in loads:
        traction[x] += force
        parts = parts + point_load(field, x, force, limiter=limiter).stress[:, :, 1, 1]
    total = surface_load(field, traction, limiter=limiter).stress[:, :, 1, 1]
    return float(np.max(np.abs(total - parts).sum(1) / np.abs(parts).sum(1)))


@pytest.mark.parametrize("eps,low,high", [(0.01, 2e-3, 3e-2), (0.1, 1e-2, 0.1)])
def test_limited_march_superposition_defect_is_pinned_and_linear_modes_are_exact(eps, low, high):
    """The van Leer march is not additive: two unit normal loads 40 columns apart on a near-FPA
    field (128 x 64) give a defect of measured 0.9 % (eps 0.01) and 3.8 % (eps 0.1), pinned
    here to its order of magnitude (the bounds of SUPERPOSITION_DEFECT widened ~3x).  It is
    positively homogeneous (a doubled load doubles the response to rounding).  The linear
    modes are additive to rounding; Lax-Wendroff ("unlimited") is stable (the row L2 norm of
    the traction never exceeds plane 1's) but oscillatory (its negative mass at the bottom is
    more than twice the limited march's: measured 0.4-0.6 against 0.02-0.15)."""
    from rgflow.response.march import SUPERPOSITION_DEFECT

    measured = SUPERPOSITION_DEFECT[f"near_fpa eps={eps}"]["vanleer"]
    assert low < measured[0] <= measured[1] < high
    field = disordered("near_fpa", 128, 64, seed=1, eps=eps)
    loads = [(44, (0.0, 1.0)), (84, (0.0, 1.0))]
    assert low < _superposition_defect(field, "vanleer", loads) < high
    for limiter in ("unlimited", "none"):
        assert _superposition_defect(field, limiter, loads + [(50, (0.3, -0.5))]) < 1e-13
    once = point_load(field, 64, (0.2, 1.0)).stress
    np.testing.assert_allclose(point_load(field, 64, (0.4, 2.0)).stress, 2 * once, atol=1e-13)
    lw, vl = point_load(field, 64, limiter="unlimited"), point_load(field, 64)
    norms = np.sqrt((lw.stress[1:, :, :, 1] ** 2).sum(axis=(1, 2)))
    assert np.all(norms <= norms[0] * (1 + 1e-12))
    assert lw.negative_mass[-1] > 2 * vl.negative_mass[-1]


# ------------------------------------------------------------------------- negative mass, refined
def _negative_mass_refined(field, x0, depth, factors, **opts):
    """Negative mass at fixed physical depth with every cell split s x s (unit load on the
    fine column s x0)."""
    return np.array([point_load(refine_field(field, s) if s > 1 else field, s * x0,
                                **opts).negative_mass[s * depth] for s in factors])  # fmt: skip


def test_negative_mass_converges_to_the_negative_ray_weight_for_a_constant_field():
    """Slopes 0.3, 0.9: exact negative mass |w_+| = 0.5 at every depth > 0 (the rays of a point
    load separate at once).  At Z = 2 the numerical rays still overlap: the van Leer error
    falls from 0.18 (s = 1) to 0.065, 3.3e-3 (s = 2, 4), by more than 2x per halving, and is
    within 5e-3 at s = 4; the upwind march converges too, slower (0.23, 0.15, 0.036: within
    0.05).  At Z = 16 (16 cells per unit of depth at s = 1) every level is exact to 1e-5.  The
    Lax-Wendroff mode does not converge: its negative mass at Z = 8 grows with s (measured
    1.02, 1.07, 1.14), the oscillations' share (an oscillation-free scheme cannot exceed 0.5)."""
    field = constant_field(q_with_slopes(0.3, 0.9), 48, 16)
    factors = (1, 2, 4)
    for limiter, ratio, bound in (("vanleer", 0.5, 5e-3), ("none", 0.9, 0.05)):
        error = np.abs(_negative_mass_refined(field, 12, 2, factors, limiter=limiter) - 0.5)
        assert np.all(error[1:] < ratio * error[:-1])
        assert error[-1] < bound
    exact_depth = _negative_mass_refined(field, 12, 16, factors)
    np.testing.assert_allclose(exact_depth, 0.5, atol=1e-5)
    lw = _negative_mass_refined(field, 12, 8, factors, limiter="unlimited")
    assert np.all(lw > 0.9) and np.all(np.diff(lw) > 0.02)


def test_negative_mass_of_a_disordered_near_fpa_field_does_not_converge():
    """Pins the docstring's statement: near-FPA eps 0.1 (64 x 32), Z = 16: the negative mass
    grows under refinement (measured 0.055, 0.28, 0.57 for s = 1, 2, 4), by more than 1.5x
    per halving, while the row sums stay exact (the growth is tension balanced by compression,
    not a loss of force)."""
    field = disordered("near_fpa", 64, 32, seed=1, eps=0.1)
    mass = _negative_mass_refined(field, 32, 16, (1, 2, 4))
    assert np.all(mass[1:] > 1.5 * mass[:-1])
    fine = point_load(refine_field(field, 4), 128)
    np.testing.assert_allclose(fine.row_sums[:, 2], 1.0, atol=1e-10)
