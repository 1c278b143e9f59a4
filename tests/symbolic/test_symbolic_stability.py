"""Second-order ensemble stability: exact structure, and the drift coefficients against a direct
Monte Carlo of many random pairs joined by an independent numpy null-space join."""

from __future__ import annotations

import json

import numpy as np
import pytest
import sympy as sp
from scipy import stats

from symbolic.stability import (
    accumulated_drift,
    cycle_drift,
    drift_tensor_from_chart,
    expand_join,
    rotation_directions,
    stability_summary,
    standard_charts,
    symbolic_covariance,
    type_covariance,
)

MANDEL = {2: ((0, 0), (1, 1), (0, 1)), 3: ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))}


# ------------------------------------------------------------- independent numeric join
def join_null_space(q1: np.ndarray, q2: np.ndarray, normal: int, dim: int) -> np.ndarray:
    """Composite projectors (N, m, m) from first principles, batched.

    Unknowns (s, D) as Mandel vectors; equations D_{i,normal} = 0, Q'(s+D) = 0, Q''(s-D) = 0.
    The admissible average stresses are the s-part of the null space; the composite constraint
    space is their orthogonal complement.
    """
    n, c, m = q1.shape
    force = np.zeros((dim, 2 * m))
    for r, i in enumerate(range(dim)):
        force[r, m + MANDEL[dim].index((min(i, normal), max(i, normal)))] = 1.0
    system = np.concatenate([
        np.broadcast_to(force, (n, dim, 2 * m)),
        np.concatenate([q1, q1], axis=2),
        np.concatenate([q2, -q2], axis=2)], axis=1)
    _, _, vt = np.linalg.svd(system)
    null = vt[:, dim + 2 * c:, :m]  # (N, m - c, m): admissible average stresses
    basis, _ = np.linalg.qr(np.swapaxes(null, 1, 2))
    return np.eye(m) - basis @ np.swapaxes(basis, 1, 2)


def chart_coords(proj: np.ndarray, base: np.ndarray, comp: np.ndarray) -> np.ndarray:
    """Centred-chart coordinates of constraints given by projectors (N, m, m)."""
    rows = base @ proj  # base rows projected into the composite row space
    bplus = base.T @ np.linalg.inv(base @ base.T)
    cplus = comp.T @ np.linalg.inv(comp @ comp.T)
    xi = np.linalg.solve(rows @ bplus, rows @ cplus)
    return xi.reshape(len(proj), -1)


def _floats(matrix: sp.Matrix) -> np.ndarray:
    return np.array(matrix.evalf(30).tolist(), dtype=float)


def _random_cov(n: int, rng: np.random.Generator) -> np.ndarray:
    a = rng.normal(size=(n, n))
    return a @ a.T / n + 0.2 * np.eye(n)


CHARTS_NUMERIC = {
    "d2_pressureless": standard_charts()["d2_pressureless"],
    "d2_fpa": standard_charts()["d2_fpa"],
    "d3_fpa": standard_charts()["d3_fpa"],
    "d3_pressureless": standard_charts()["d3_pressureless"],
}
FPA_D2_POINT = {sp.Symbol("a", real=True): sp.Rational(3, 4), sp.Symbol("b", real=True): 1}


def _numeric_setup(name: str):
    ch = CHARTS_NUMERIC[name]
    base, comp = ch.base, ch.complement
    if name == "d2_fpa":
        base, comp = base.subs(FPA_D2_POINT), comp.subs(FPA_D2_POINT)
    return ch, _floats(base), _floats(comp)


def _theory_drift(name: str, normal: int, cov: np.ndarray) -> np.ndarray:
    ch = CHARTS_NUMERIC[name]
    sym = symbolic_covariance(ch.n_coords)
    expr = expand_join(ch, normal).drift(sym)
    values = {sym[i, j]: cov[i, j] for i in range(ch.n_coords) for j in range(ch.n_coords)}
    if name == "d2_fpa":
        values.update({k: float(v) for k, v in FPA_D2_POINT.items()})
    return np.array([float(e.subs(values)) for e in expr])


MC_CASES = [("d2_pressureless", 0), ("d2_pressureless", 1), ("d2_fpa", 0), ("d2_fpa", 1),
            ("d3_fpa", 0), ("d3_fpa", 2), ("d3_pressureless", 1)]


@pytest.mark.parametrize(("name", "normal"), MC_CASES)
def test_one_step_drift_matches_monte_carlo(name: str, normal: int) -> None:
    ch, base, comp = _numeric_setup(name)
    rng = np.random.default_rng(20240 + normal + 7 * len(name))
    n_coords = ch.n_coords
    sigma = 0.01
    cov = sigma**2 * _random_cov(n_coords, rng)
    n = 200_000 if ch.dim == 2 else 80_000
    chol = np.linalg.cholesky(cov)
    xi1 = rng.normal(size=(n, n_coords)) @ chol.T
    xi2 = rng.normal(size=(n, n_coords)) @ chol.T
    c = base.shape[0]

    def rows(xi: np.ndarray) -> np.ndarray:
        return base + xi.reshape(n, c, -1) @ comp

    out = chart_coords(join_null_space(rows(xi1), rows(xi2), normal, ch.dim), base, comp)
    residual = out - 0.5 * (xi1 + xi2)  # control variate: the linear part has known mean 0
    estimate = residual.mean(axis=0)
    stderr = residual.std(axis=0, ddof=1) / np.sqrt(n)
    theory = _theory_drift(name, normal, cov)
    scale = np.max(np.abs(theory))
    assert scale > 1e-6  # the drift is not trivially zero here
    assert np.all(np.abs(estimate - theory) < 5 * stderr + 1e-3 * scale), (estimate, theory)
    # the linear contraction: variance of the composite is half the block variance
    var_ratio = np.var(out, axis=0) / np.diag(cov)
    assert np.allclose(var_ratio, 0.5, rtol=0.03)


def test_two_step_drift_matches_monte_carlo_d2() -> None:
    """Four blocks: join pairs along x, then the two composites along y."""
    name = "d2_fpa"
    ch, base, comp = _numeric_setup(name)
    rng = np.random.default_rng(77)
    cov = 0.01**2 * _random_cov(2, rng)
    n = 200_000
    chol = np.linalg.cholesky(cov)
    xis = [rng.normal(size=(n, 2)) @ chol.T for _ in range(4)]

    def rows(xi: np.ndarray) -> np.ndarray:
        return base + xi.reshape(n, 1, 2) @ comp

    def back_to_rows(xi: np.ndarray) -> np.ndarray:
        return rows(xi)

    a = chart_coords(join_null_space(rows(xis[0]), rows(xis[1]), 0, 2), base, comp)
    b = chart_coords(join_null_space(rows(xis[2]), rows(xis[3]), 0, 2), base, comp)
    out = chart_coords(join_null_space(back_to_rows(a), back_to_rows(b), 1, 2), base, comp)
    residual = out - sum(xis) / 4
    estimate = residual.mean(axis=0)
    stderr = residual.std(axis=0, ddof=1) / np.sqrt(n)
    sym = symbolic_covariance(2)
    expr = cycle_drift(ch, sym)
    values = {sym[i, j]: cov[i, j] for i in range(2) for j in range(2)}
    values.update({k: float(v) for k, v in FPA_D2_POINT.items()})
    theory = np.array([float(e.subs(values)) for e in expr])
    assert np.all(np.abs(estimate - theory) < 5 * stderr + 1e-3 * np.max(np.abs(theory)))
    assert np.allclose(np.var(out, axis=0) / np.diag(cov), 0.25, rtol=0.03)


# ------------------------------------------------------------------------- exact structure
@pytest.mark.parametrize("name", sorted(standard_charts()))
def test_linear_part_is_half_identity(name: str) -> None:
    ch = standard_charts()[name]
    for normal in range(ch.dim):
        assert (expand_join(ch, normal).linear - sp.eye(ch.n_coords) / 2).is_zero_matrix


@pytest.mark.parametrize("name", ["d2_fpa", "d2_pressureless"])
def test_two_routes_to_the_drift_agree_d2(name: str) -> None:
    ch = standard_charts()[name]
    cov = symbolic_covariance(ch.n_coords)
    for normal in range(2):
        diff = drift_tensor_from_chart(ch, normal, cov) - expand_join(ch, normal).drift(cov)
        assert diff.applyfunc(sp.simplify).is_zero_matrix


def test_two_routes_to_the_drift_agree_d3_one_normal() -> None:
    ch = standard_charts()["d3_pressureless"]
    rng = np.random.default_rng(3)
    a = sp.Matrix(rng.integers(-2, 3, size=(9, 9)).tolist())
    cov = a * a.T
    diff = drift_tensor_from_chart(ch, 2, cov) - expand_join(ch, 2).drift(cov)
    assert diff.is_zero_matrix


def test_d2_exact_drift_coefficients() -> None:
    cov = symbolic_covariance(2)
    c00, c01, c11 = cov[0, 0], cov[0, 1], cov[1, 1]
    p = standard_charts()["d2_pressureless"]
    assert expand_join(p, 0).drift(cov) == sp.Matrix([c00 / 2, c01 / 2])
    assert expand_join(p, 1).drift(cov) == sp.Matrix([-c00 / 2, -c01 / 2])
    assert (accumulated_drift(p, cov) - sp.Matrix([c00 / 3, c01 / 3])).is_zero_matrix
    f = standard_charts()["d2_fpa"]
    a, b = sp.Symbol("a", real=True), sp.Symbol("b", real=True)
    dx = expand_join(f, 0).drift(cov)
    dy = expand_join(f, 1).drift(cov)
    assert sp.simplify(dx[0] - (c00 + b * c01) / (2 * a)) == 0
    assert sp.simplify(dy[0] - (-c00 + b * c01) / (2 * a)) == 0
    assert sp.simplify(dx[1] - (c01 + b * c11) / (2 * a)) == 0  # drift of the principal axes
    assert sp.simplify(accumulated_drift(f, cov)[0] - (c00 + 3 * b * c01) / (3 * a)) == 0
    # a perturbation along FPA (rotation of the principal axes) never drifts off FPA
    rot = type_covariance(f, "rotation")
    assert accumulated_drift(f, rot)[0] == 0


@pytest.mark.parametrize("name", ["d3_fpa", "d3_pressureless"])
def test_d3_perturbations_along_the_set_do_not_leave_it(name: str) -> None:
    ch = standard_charts()[name]
    along = type_covariance(ch, "along_set")
    rot = type_covariance(ch, "rotation")
    for normal in range(3):
        for cov in (along, rot):
            drift = expand_join(ch, normal).drift(cov)
            assert all(drift[k] == 0 for k in ch.transverse)
    trans = type_covariance(ch, "transverse")
    assert any(accumulated_drift(ch, trans)[k] != 0 for k in ch.transverse)
    assert rotation_directions(ch)


def test_summary_is_json_serialisable() -> None:
    summary = stability_summary(["d2_fpa", "d2_pressureless"])
    text = json.dumps(summary)
    assert set(json.loads(text)) == {"d2_fpa", "d2_pressureless"}  # numbers only, no prose
    assert summary["d2_pressureless"]["types"]["isotropic"]["covariance"] is None


# ------------------------------------------------------------- d = 2 Cauchy fixed laws
def _acg_rows(rng: np.random.Generator, n: int, sigma: np.ndarray) -> np.ndarray:
    return (rng.normal(size=(n, 3)) @ np.linalg.cholesky(sigma).T)[:, None, :]


def _chart_x(rows: np.ndarray) -> np.ndarray:
    return rows[:, 0, 0] / rows[:, 0, 1]  # q_xx / q_yy


@pytest.mark.parametrize("normal", [0, 1])
def test_angular_central_gaussian_is_a_fixed_law_d2(normal: int) -> None:
    rng = np.random.default_rng(5 + normal)
    sigma = _random_cov(3, rng)
    n = 60_000
    before = _acg_rows(rng, n, sigma)
    q1, q2 = _acg_rows(rng, n, sigma), _acg_rows(rng, n, sigma)
    proj = join_null_space(q1, q2, normal, 2)
    after = np.linalg.eigh(proj)[1][:, :, -1][:, None, :]  # unit row spanning the composite
    assert stats.ks_2samp(_chart_x(before), _chart_x(after)).pvalue > 1e-3
    # negative control: a light-tailed law is not fixed (its spread contracts)
    light = np.array([1.0, 0.5, 0.2]) + 0.05 * rng.normal(size=(n, 1, 3))
    l1 = light[rng.permutation(n)]
    l2 = light[rng.permutation(n)]
    light_after = np.linalg.eigh(join_null_space(l1, l2, normal, 2))[1][:, :, -1][:, None, :]
    assert stats.ks_2samp(_chart_x(light), _chart_x(light_after)).pvalue < 1e-6
