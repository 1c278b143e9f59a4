"""Figures 2 and 5: moment-flow points equal the file's sample moments; the MC follows the
second-order recursion of symbolic.stability; cobweb points and fixed points."""

from __future__ import annotations

import itertools
import math
import re
import types

import numpy as np
import pytest
from matplotlib.mathtext import MathTextParser
from scipy import stats

from rgflow import moments, results
from rgflow.plot import cobweb
from rgflow.plot.moments import plot_moment_flow
from rgflow.pool.history import population_history
from tests.plot.ticks import labels_apart, visible_tick_labels


def _independent_moments(rows, cls, base):
    """Centred-chart moments recomputed from scratch (symbolic chart definitions)."""
    v = rows.reshape(-1, 3)
    if cls == "fpa":
        a, b = base
        q_star = np.array([a, -a, b])
        xi = np.stack([(v @ [1, 1, 0]) / 2, (v @ [-b, b, 2 * a]) / (2 * b * b + 4 * a * a)], 1)
        xi = xi / ((v @ q_star) / (q_star @ q_star))[:, None]
    else:
        xi = np.stack([(v @ [1, -1, 0]) / 2, v[:, 2]], 1) / ((v @ [1, 1, 0]) / 2)[:, None]
    med = np.median(xi, axis=0)
    iqr = np.subtract(*np.quantile(xi, [0.75, 0.25], axis=0))
    return med, iqr / 1.3489795003921634


def test_moment_points_equal_file_samples(scan_ds):
    trajs = moments.trajectories_from_scan(scan_ds)
    assert [(t.extra["point"], t.dim) for t in trajs] == [(0, 2), (1, 2), (2, 2), (3, 3)]
    trajs = [t for t in trajs if t.dim == 2]  # d = 3: tests/plot/test_moments_d3.py
    fig, ax = plot_moment_flow([t for t in trajs if t.cls == "fpa"])
    for t in trajs:
        hist = results.sample_history(scan_ds, t.extra["point"])
        for k, g in enumerate(t.generations):
            med, sig = _independent_moments(hist[int(g)], t.cls, t.base)
            np.testing.assert_allclose(t.mean[k], med, rtol=1e-10, atol=1e-14)
            np.testing.assert_allclose(np.sqrt(np.diag(t.cov[k])), sig, rtol=1e-10)
        if t.cls == "fpa":
            line = next(ln for ln in ax.get_lines() if ln.get_gid() == f"mc:{t.label}")
            np.testing.assert_allclose(line.get_xdata(), t.spread)
            np.testing.assert_allclose(line.get_ydata(), t.offset)
    assert ax.get_xlabel().startswith("fluctuation spread") and ax.get_legend() is not None


def test_spread_halves_like_the_file_contraction(scan_ds):
    """Linear theory: sigma contracts by 1/sqrt2 per generation, as the file's contraction."""
    t = moments.trajectories_from_scan(scan_ds, [0])[0]
    ratio = np.exp(np.mean(np.diff(np.log(t.spread))))
    assert ratio == pytest.approx(1 / math.sqrt(2), abs=0.05)
    assert ratio == pytest.approx(float(scan_ds["contraction"].values[0]), abs=0.05)


MC_REPLICAS = 16
MC_GENERATIONS = 6
#: Family-wise false-failure rate 1 % (Bonferroni) over both cases' 2 x 6 mean components;
#: replica means over 16 replicas are Student t (15 dof).
T_MEAN = stats.t.ppf(1 - 0.01 / (2 * 2 * 2 * MC_GENERATIONS), MC_REPLICAS - 1)  # ~4.6


@pytest.mark.parametrize(
    ("ensemble", "params", "cls", "seed"),
    [
        ("near_fpa", {"eps": 0.03, "isotropic": 0.0, "angle": 0.3}, "fpa", 100),
        ("near_pressureless", {"eps": 0.03}, "pressureless", 200),
    ],
)
def test_mc_follows_second_order_recursion(ensemble, params, cls, seed):
    """Pool runs, 16 seeded replicas: the drift of the median chart coordinates from
    generation 0, ``m_g - m_0``, minus the recursion's ``pm_g - pm_0`` (from the replica's own
    generation-0 moments) must average to 0 within ``T_MEAN`` standard errors (SE from the
    replica scatter, about ``1.25 sigma / sqrt N`` per replica).

    At eps = 0.03 the neglected orders are below the SE: at eps = 0.1 they are a few % of the
    drift (measured with 4 x 4e5 members), relative ~eps, so ~1 % here against an SE of ~5 %
    of the drift.  Power: the recursion's drift itself must exceed ``T_MEAN`` SE, so the
    linear recursion ``m' = m`` (no drift) is rejected.
    """
    residual, drift = [], []
    for r in range(MC_REPLICAS):
        hist = population_history(2, ensemble, 40_000, MC_GENERATIONS, seed=seed + r,
                                       **params)  # fmt: skip
        t = moments.moment_trajectory(hist, cls, ensemble)
        pm, pc = moments.predicted_moments(t)
        np.testing.assert_allclose(pc[-1], pc[0] / 2**MC_GENERATIONS)
        residual.append(((t.mean - t.mean[0]) - (pm - pm[0]))[1:])
        drift.append((pm - pm[0])[1:])
    residual, drift = np.array(residual), np.array(drift)
    se = residual.std(axis=0, ddof=1) / math.sqrt(MC_REPLICAS)
    z = residual.mean(axis=0) / se
    assert np.all(np.abs(z) < T_MEAN), z
    power = np.abs(drift.mean(axis=0)) / se
    assert power[:, 0].max() > T_MEAN, power  # the transverse drift (the plotted y) is resolved


def test_moment_flow_bad_input(scan_ds):
    with pytest.raises(ValueError, match="no trajectories of the FPA or pressureless class"):
        plot_moment_flow([])
    trajs = moments.trajectories_from_scan(scan_ds, [0, 1, 2])
    with pytest.raises(ValueError, match="one class and dimension per diagram"):
        plot_moment_flow(trajs)
    mixed = {0: results.sample_history(scan_ds, 0)[0], 1: results.sample_history(scan_ds, 3)[1]}
    with pytest.raises(ValueError, match="mix d = 2 and d = 3"):
        moments.moment_trajectory(mixed, "fpa")


def test_cobweb_points_and_fixed_points(scan_ds):
    fams = results.scan_families(scan_ds)
    fam = fams["d=2 near_fpa (alternating, pool)"]
    assert sorted(fam) == [0.05, 0.1]
    seqs = {f"eps {e}": s for e, s in fam.items()}
    fig, ax = cobweb.plot_cobweb(seqs, step=2)
    expected = scan_ds["chi"].sel(pool="N", quantile=0.5).median("replica").values
    for label, point in (("eps 0.05", 0), ("eps 0.1", 1)):
        line = next(ln for ln in ax.get_lines() if ln.get_gid() == f"map:{label}")
        np.testing.assert_allclose(line.get_xdata(), expected[point][:-2])
        np.testing.assert_allclose(line.get_ydata(), expected[point][2:])
        star = next(ln for ln in ax.get_lines() if ln.get_gid() == f"fixed:{label}")
        assert star.get_xdata()[0] == star.get_ydata()[0]  # on the diagonal
    assert ax.get_xscale() == "logit"


@pytest.mark.parametrize(
    ("scale", "seq"),
    [
        ("logit", 0.002 + 0.03 * 0.5 ** np.arange(8)),  # about one decade near chi = 0
        ("logit", 1 - 1e-2 * 0.2 ** np.arange(8)),  # decades towards chi = 1
        ("log", 0.02 + 0.3 * 0.5 ** np.arange(8)),
    ],
)
def test_cobweb_tick_labels_do_not_collide(scale, seq):
    fig, ax = cobweb.plot_cobweb({"a": seq}, step=1, scale=scale)
    for axis, along in ((ax.xaxis, "x"), (ax.yaxis, "y")):
        shown = visible_tick_labels(fig, axis)
        assert len(shown) >= 2 and labels_apart(shown, along), shown


def test_aitken_limit_is_exact_for_geometric_approach():
    x = 0.3 + 0.1 * (-0.5) ** np.arange(8)
    assert results.aitken_limit(x) == pytest.approx(0.3, abs=1e-12)
    assert results.aitken_limit([1.0, 1.0]) == 1.0


def test_cobweb_bad_input():
    with pytest.raises(ValueError, match="no sequences"):
        cobweb.plot_cobweb({})
    with pytest.raises(ValueError, match="need > 2"):
        cobweb.plot_cobweb({"a": [0.1, 0.2]}, step=2)
    with pytest.raises(ValueError, match="scale"):
        cobweb.plot_cobweb({"a": [0.1, 0.2, 0.3]}, scale="cubic")


def test_cobweb_says_where_values_are_clipped():
    """chi = 0 exactly (eps = 0 on the FPA set) is drawn at the logit axis end, and said so."""
    fig, ax = cobweb.plot_cobweb({"a": [0.0] * 5, "b": 0.01 * 0.5 ** np.arange(5)}, step=1)
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("drawn at the axis end" in t for t in texts)
    fig, ax = cobweb.plot_cobweb({"b": 0.01 * 0.5 ** np.arange(5)}, step=1)
    assert not any("axis end" in t.get_text() for t in ax.get_legend().get_texts())


def test_moment_flow_axes_speak_physics_not_code():
    """The axis and legend texts name the quantities (typeset), never the raw code names
    xi_iso / ξ_iso or '(tr C)^1/2'; every class of rgflow.moments has a physical name."""
    from rgflow import moments
    from rgflow.plot import moments as plot_moments

    assert set(plot_moments.TRANSVERSE_NAMES) == set(moments.COORDINATE_NAMES)
    for dim, cls in itertools.product((2, 3), moments.COORDINATE_NAMES):
        traj = types.SimpleNamespace(dim=dim, cls=cls)  # what the names depend on
        for text in plot_moments._axis_names(traj).values():
            assert text.count("$") % 2 == 0, text  # typeset pieces are closed
            plain = re.sub(r"\$[^$]*\$", "", text)  # what is shown as plain text
            assert "xi_" not in plain and "ξ_" not in plain and "(tr C)" not in plain, text
            for math_text in re.findall(r"\$[^$]*\$", text):  # and the rest typesets
                MathTextParser("path").parse(math_text)


def test_moment_points_past_the_trusted_horizon_are_hollow(scan_ds):
    """As the cobweb: filled markers up to the file's trusted horizon, hollow ones after it
    (their own artist), and the legend says which generations are drawn."""
    trajs = [t for t in moments.trajectories_from_scan(scan_ds) if t.dim == 2 and t.cls == "fpa"]
    for t in trajs:
        assert t.extra["trusted"] == results.trusted_generation(scan_ds, t.extra["point"])
        t.extra["trusted"] = 1  # a short horizon: some points lie past it
    fig, ax = plot_moment_flow(trajs)
    for t in trajs:
        late = np.asarray(t.generations) > 1
        hollow = next(ln for ln in ax.get_lines() if ln.get_gid() == f"untrusted:{t.label}")
        np.testing.assert_allclose(hollow.get_xdata(), t.spread[late])
        np.testing.assert_allclose(hollow.get_ydata(), t.offset[late])
        assert hollow.get_markerfacecolor() == "white"
    texts = [tx.get_text() for tx in ax.get_legend().get_texts()]
    assert any(tx.startswith("hollow: past the trusted horizon") for tx in texts)
    gens = sorted({int(g) for t in trajs for g in t.generations})
    assert f"generations drawn: {gens[0]}-{gens[-1]}" in texts or any(
        tx.startswith("generations drawn: ") for tx in texts)
