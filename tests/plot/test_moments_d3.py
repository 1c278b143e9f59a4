"""d = 3 moment-flow diagram: the plotted moments are those of the file's samples (recomputed by
an independent route), the drift Hessians agree with finite differences of the compiled block
map, and seeded pool Monte Carlo follows the second-order recursion within its replica
standard errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from scipy import stats

import rgflow as rg
from rgflow import ensembles as ens
from rgflow import moments
from rgflow import representation as rep
from rgflow.plot.figures import kind_figures
from rgflow.plot.moments import plot_moment_flow
from rgflow.pool.history import population_history
from symbolic.stability import CentredChart

ISO = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]) / math.sqrt(3.0)
D3_POINT = 3  # the d = 3 near_fpa point of the scan fixture (eps 0.05, isotropic 0.05)


def _coords_by_projector(rows: np.ndarray, base: np.ndarray, comp: np.ndarray) -> np.ndarray:
    """Chart coordinates by another route: project the base rows into the member's row space
    (QR projector), then read off ``xi`` in the gauge where the base part is the identity."""
    proj = rep.projector_from_rows(rows.reshape(-1, 3, 6))
    x = base @ proj
    return np.linalg.solve(x @ base.T, x @ comp.T).reshape(-1, 9)


def _gk_moments(xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Median and Gnanadesikan-Kettenring covariance with IQR scales, written out plainly."""

    def v(u):
        return ((np.percentile(u, 75) - np.percentile(u, 25)) / 1.3489795003921634) ** 2

    k = xi.shape[1]
    cov = np.array(
        [
            [
                v(xi[:, i]) if i == j else (v(xi[:, i] + xi[:, j]) - v(xi[:, i] - xi[:, j])) / 4
                for j in range(k)
            ]
            for i in range(k)
        ]
    )
    return np.array([np.median(xi[:, i]) for i in range(k)]), cov


def test_d3_charts_are_orthonormal_frames_at_the_ensemble_bases():
    fpa = moments.chart_d3("fpa")
    np.testing.assert_array_equal(fpa.base, ens.fpa_base(3))
    pl = moments.chart_d3("pressureless")
    np.testing.assert_allclose(pl.base, ens.pressureless_base(3), atol=1e-16)
    for chart, first in ((fpa, ISO), (pl, ens.pressureless_offset_direction(3))):
        frame = np.vstack([chart.base, chart.complement])
        np.testing.assert_allclose(frame @ frame.T, np.eye(6), atol=1e-14)
        np.testing.assert_allclose(chart.complement[0], first, atol=1e-15)
    # the offset of each ensemble is its coordinate xi[0, 0], exactly its parameter
    rows = ens.fpa_base(3).copy()
    rows[0] += 0.03 * ISO
    np.testing.assert_allclose(
        moments.coordinates_d3(rows[None], fpa)[0], [0.03] + [0] * 8, atol=1e-15
    )
    rows = ens.pressureless_base(3).copy()
    rows[0] += -0.02 * ens.pressureless_offset_direction(3)
    xi = moments.coordinates_d3(rows[None], pl)[0]
    np.testing.assert_allclose(xi, [-0.02] + [0] * 8, atol=1e-15)


def test_d3_moment_points_equal_the_file_samples(scan_ds):
    (traj,) = moments.trajectories_from_scan(scan_ds, [D3_POINT])
    assert traj.dim == 3 and traj.cls == "fpa" and traj.normals == [0, 1, 2, 0, 1]
    raw = np.asarray(scan_ds["sample_rows"].isel(point=D3_POINT).values)
    chart = traj.chart
    sym = CentredChart(
        3,
        sp.Matrix(chart.base),
        sp.Matrix(chart.complement),
        ("iso", "dev_a", "dev_b"),
        "fpa",
        (0, 3, 6),
    )
    for k, g in enumerate(traj.generations):
        rows = raw[g][np.all(np.isfinite(raw[g]), axis=(1, 2))]
        xi = _coords_by_projector(rows, chart.base, chart.complement)
        for member in (0, 7):  # the sympy chart of symbolic.stability at the same frame
            exact = np.array(sym.coords(sp.Matrix(rows[member])).tolist(), dtype=float)[:, 0]
            np.testing.assert_allclose(xi[member], exact, rtol=1e-9, atol=1e-12)
        med, cov = _gk_moments(xi)
        np.testing.assert_allclose(traj.mean[k], med, rtol=1e-9, atol=1e-13)
        np.testing.assert_allclose(traj.cov[k], cov, rtol=1e-8, atol=1e-13)
    # physics of generation 0: GOE noise eps G gives C = eps^2 I_9 (sigma = 3 eps), and the
    # off-set mean is the isotropic parameter (SE of a median of 1024 members: 1.25 eps / 32)
    assert traj.spread[0] == pytest.approx(3 * 0.05, rel=0.06)
    np.testing.assert_allclose(np.diag(traj.cov[0]), 0.05**2, rtol=0.2)
    assert traj.offset[0] == pytest.approx(0.05, abs=4 * 1.25 * 0.05 / 32)
    fig, ax = plot_moment_flow([traj])
    line = next(ln for ln in ax.get_lines() if ln.get_gid() == f"mc:{traj.label}")
    np.testing.assert_allclose(line.get_xdata(), np.sqrt(np.trace(traj.cov, axis1=1, axis2=2)))
    medians = np.array(
        [
            _gk_moments(
                _coords_by_projector(
                    raw[g][np.all(np.isfinite(raw[g]), axis=(1, 2))], chart.base, chart.complement
                )
            )[0]
            for g in traj.generations
        ]
    )
    np.testing.assert_allclose(
        line.get_ydata(), np.linalg.norm(medians[:, [0, 3, 6]], axis=1), rtol=1e-9
    )
    assert r"\sqrt{\chi}" in ax.get_ylabel() and ax.get_title().endswith("(d = 3)")
    pm, _ = moments.predicted_moments(traj)
    analytic = next(ln for ln in ax.get_lines() if ln.get_gid() == f"analytic:{traj.label}")
    np.testing.assert_allclose(analytic.get_ydata(), np.linalg.norm(pm[:, [0, 3, 6]], axis=1))


def _fd_derivatives(chart: moments.ChartD3, normal: int, h: float = 1e-4):
    """Jacobian and Hessians of the composite's coordinates ``Phi(h delta, 0)`` by central
    differences of ``rgflow.combine`` (compiled block map), block 2 at the base."""
    eye = np.eye(9)
    pairs = [(i, j) for i in range(9) for j in range(i, 9)]
    dirs = np.concatenate(
        [eye, [eye[i] + eye[j] for i, j in pairs], [eye[i] - eye[j] for i, j in pairs]]
    )
    deltas = np.concatenate([h * dirs, -h * dirs])
    q1 = chart.base + deltas.reshape(-1, 3, 3) @ chart.complement
    q2 = np.broadcast_to(chart.base, q1.shape)
    out = rg.combine(rep.rows_to_p(rep.canonical_rows(q1)), rep.rows_to_p(q2), normal)
    phi = _coords_by_projector(rep.p_to_rows(out), chart.base, chart.complement)
    plus, minus = phi[: len(dirs)], phi[len(dirs) :]
    jac = ((plus - minus)[:9] / (2 * h)).T
    even = (plus + minus) / 2  # = h^2 delta^T H delta / 2 + O(h^4)
    npair = len(pairs)
    hess = np.empty((9, 9, 9))
    for n, (i, j) in enumerate(pairs):
        hij = (even[9 + n] - even[9 + npair + n]) / (2 * h * h)
        hess[:, i, j] = hess[:, j, i] = hij
    return jac, hess


@pytest.mark.parametrize("cls", ["fpa", "pressureless"])
def test_d3_drift_hessians_agree_with_finite_differences_of_combine(cls):
    """Route under test: exact sympy Hessians at the rational point within rounding of the
    float base, carried to the orthonormal frame.  Independent route: the compiled join.
    Central differences with h = 1e-4 err by O(h^2 |Phi''''|) and by rounding ~1e-16 / h^2 =
    1e-8 (measured: at most 1e-6 of max |H|): the tolerance 1e-5 of max |H| leaves a margin
    of 10 and is far below any Monte Carlo resolution."""
    chart = moments.chart_d3(cls)
    hess = moments.drift_hessians_d3(chart)
    for normal in range(3):
        jac, fd = _fd_derivatives(chart, normal)
        # the linear part is I/2 (central differences err by O(h^2 Phi'''), <= 1.1e-7 here)
        np.testing.assert_allclose(jac, np.eye(9) / 2, rtol=0, atol=1e-6)
        scale = np.max(np.abs(hess[normal]))
        assert scale > 0.1  # a real second-order drift
        np.testing.assert_allclose(hess[normal], fd, atol=1e-5 * scale)
    # the transverse drift of a perturbation along the set vanishes (the set is invariant)
    along = np.zeros((9, 9))
    along[list(chart.along), list(chart.along)] = 1.0
    for normal in range(3):
        drift = np.einsum("kij,ij->k", hess[normal], along)
        assert np.max(np.abs(drift[list(chart.transverse)])) < 1e-12 * scale


# ------------------------------------------------------------ Monte Carlo vs the recursion
MC_REPLICAS = 16
MC_GENERATIONS = 4  # one full x, y, z cycle and one more step (the drift is mostly done)
#: Family-wise false-failure rate 1 % (Bonferroni) over both classes: 2 x 9 x 4 mean
#: components and 2 x 4 spread ratios; replica means over 16 replicas are Student t (15 dof).
T_MEAN = stats.t.ppf(1 - 0.01 / (2 * 2 * 9 * MC_GENERATIONS), MC_REPLICAS - 1)  # ~5.1
T_SPREAD = stats.t.ppf(1 - 0.01 / (2 * 2 * MC_GENERATIONS), MC_REPLICAS - 1)  # ~4.0


@pytest.mark.parametrize(
    ("ensemble", "cls", "eps", "n", "seed"),
    [
        ("near_fpa", "fpa", 0.005, 20_000, 100),
        ("near_pressureless", "pressureless", 0.0075, 40_000, 300),
    ],
)
def test_d3_mc_follows_the_second_order_recursion(ensemble, cls, eps, n, seed):
    """Pool runs (the engine the figures draw), 16 seeded replicas per class.

    Per replica: ``log(tr C_g / tr C_0) + g log 2`` (0 for the recursion ``C' = C / 2``) and
    ``(m_g - m_0) - (pm_g - pm_0)`` for all 9 mean coordinates (``pm`` the recursion from the
    replica's own generation-0 moments).  Their replica means must lie within ``T`` standard
    errors of 0, the SE estimated from the replica scatter (about one median SE,
    ``1.25 eps / sqrt N``, per replica).  eps is small enough that the neglected orders stay
    below a few SE: the relative correction to the variance grows like eps^2 (about 1 % at
    eps = 0.01 for FPA; a few 0.1 % here, SE ~0.15 %) and the O(eps^4) mean terms are not
    resolvable even at eps = 0.01.  Power: the second-order drift itself must exceed
    ``T_MEAN`` standard errors, so the test rejects the linear recursion ``m' = m``
    (pressureless needs the larger eps and N for that: its drift is weaker).
    """
    spread_dev, mean_res, drift = [], [], []
    for r in range(MC_REPLICAS):
        hist = population_history(3, ensemble, n, MC_GENERATIONS, seed=seed + r, eps=eps)
        traj = moments.moment_trajectory(hist, cls)
        pm, pc = moments.predicted_moments(traj)
        np.testing.assert_allclose(pc[-1], pc[0] / 2**MC_GENERATIONS)
        tr = np.trace(traj.cov, axis1=1, axis2=2)
        g = np.arange(1, MC_GENERATIONS + 1)
        spread_dev.append(np.log(tr[1:] / tr[0]) + g * math.log(2))
        mean_res.append(((traj.mean - traj.mean[0]) - (pm - pm[0]))[1:])
        drift.append((pm - pm[0])[1:])
    spread_dev, mean_res, drift = map(np.array, (spread_dev, mean_res, drift))

    def se(a):
        return a.std(axis=0, ddof=1) / math.sqrt(MC_REPLICAS)

    z_spread = spread_dev.mean(axis=0) / se(spread_dev)
    assert np.all(np.abs(z_spread) < T_SPREAD), z_spread
    assert np.all(np.abs(spread_dev.mean(axis=0)) < 0.01)  # sigma_g^2 = sigma_0^2 / 2^g to 1 %
    z_mean = mean_res.mean(axis=0) / se(mean_res)
    assert np.all(np.abs(z_mean) < T_MEAN), z_mean
    power = np.abs(drift.mean(axis=0)) / se(mean_res)
    assert power.max() > T_MEAN, power.max()
    if cls == "fpa":  # the transverse drift (the plotted y axis) itself is resolved
        assert power[:, list(moments.TRANSVERSE_D3[cls])].max() > T_MEAN


def test_d3_moment_figure_and_bad_input(scan_ds, tmp_path):
    (path,) = kind_figures(scan_ds, "moments", tmp_path, points=[D3_POINT])
    assert path.name == "moment_flow_fpa_d3.png" and path.read_bytes()[:4] == b"\x89PNG"
    # a rotated near_fpa is not near the default base: a clear error, and fine with its base
    kw = {"eps": 0.01, "isotropic": 0.02, "angle": 0.5}
    hist = population_history(3, "near_fpa", 2000, 1, seed=1, **kw)
    with pytest.raises(ValueError, match="far from the chart base") as err:
        moments.moment_trajectory(hist, "fpa")
    assert "\n" not in str(err.value)
    rotated = ens.draw_ensemble(3, "near_fpa", 1, seed=0, eps=0.0, angle=0.5)[0]
    traj = moments.moment_trajectory(hist, "fpa", base=rotated)
    assert traj.offset[0] == pytest.approx(0.02, abs=4 * 1.25 * 0.01 / math.sqrt(2000))
    with pytest.raises(ValueError, match="traceless"):
        moments.chart_d3("fpa", ens.pressureless_base(3))
    with pytest.raises(ValueError, match="identity"):
        moments.chart_d3("pressureless", ens.fpa_base(3))
    with pytest.raises(ValueError, match="class: expected"):
        moments.moment_trajectory(hist, "gaussian")
    d2 = moments.trajectories_from_scan(scan_ds, [0])
    with pytest.raises(ValueError, match="one class and dimension per diagram"):
        plot_moment_flow(d2 + [traj])


def test_d3_log_axes_for_decades_of_eps():
    """A scan over decades of eps is drawn on log axes (d = 3: both, the drift ~ eps^2); the
    analytic drift curve leaves out generation 0 (drift 0) instead of diving off the axes."""
    trajs = []
    for eps in (0.001, 0.03):
        hist = population_history(3, "near_pressureless", 2000, 3, seed=2, eps=eps)
        trajs.append(moments.moment_trajectory(hist, "pressureless", f"eps {eps}"))
    fig, ax = plot_moment_flow(trajs, relative=True)
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    line = next(ln for ln in ax.get_lines() if ln.get_gid() == "analytic:eps 0.03")
    y = np.asarray(line.get_ydata(), dtype=float)
    assert np.isnan(y[0]) and np.all(y[1:] > 0)
    fig, ax = plot_moment_flow(trajs, scale="linear")
    assert ax.get_xscale() == "linear" and ax.get_yscale() == "linear"
    with pytest.raises(ValueError, match="scale: expected"):
        plot_moment_flow(trajs, scale="cubic")
