"""Pool engine and lattice mode: exact results, invariance, reproducibility, resumption."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numba
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy import stats

import rgflow as rg
from rgflow import ensembles as ens
from rgflow import representation as rep
from rgflow.files import checkpoints
from rgflow.pool import statistics as pst
from rgflow.pool import step as pl
from tests.helpers import random_q, traceless, with_identity_row

INV_SQRT2 = 1 / np.sqrt(2)


def _contraction_check(result, skip=1, n_se=4.0):
    """Mean per-generation contraction of the chart spread against 1/sqrt2 at n_se errors."""
    ratios = result.contraction.values[1 + skip :]
    mean = ratios.mean()
    se = ratios.std(ddof=1) / np.sqrt(len(ratios))
    assert abs(mean - INV_SQRT2) < n_se * se + 1e-3, (mean, se)
    return mean, se


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("ensemble", ["near_pressureless", "near_fpa"])
def test_linear_regime_halves_chart_variance(dim, ensemble):
    """Small eps: the join averages two independent chart coordinates, so the spread shrinks by
    exactly 1/sqrt2 per generation (variance halves), in every chart."""
    result = rg.run_pool(dim, ensemble, 40_000, 10, seed=3, eps=1e-4, progress=False)
    mean, se = _contraction_check(result)
    assert se < 0.01


def test_chart_variance_halving_against_direct_numpy():
    # independent route: sample variance of chart coordinates computed with numpy solve
    result = rg.run_pool(2, "near_fpa", 50_000, 1, seed=4, eps=1e-5, progress=False)
    r0 = ens.draw_ensemble(2, "near_fpa", 50_000, 4, eps=1e-5)
    tang = rg.tangential_basis(0, 2)
    comp = pst.complement_basis(tang)

    def chart(rows):
        return (rows[:, 0, :] @ comp) / (rows[:, 0, :] @ tang)

    ratio = chart(result.rows).var(axis=0) / chart(r0).var(axis=0)
    # variance ratio of N-sample variances: relative SE sqrt(2/N) each
    assert_allclose(ratio, 0.5, rtol=6 * np.sqrt(4 / 50_000))


def _principal_tan(rows):
    """tan 2 theta of d = 2 FPA rows q = [[a, b], [b, -a]] (Mandel (a, -a, sqrt2 b))."""
    return (rows[:, 0, 2] / np.sqrt(2)) / rows[:, 0, 0]


def test_fpa_random_axes_keeps_cauchy_law_of_tan_two_theta():
    """Uniform principal axes make tan 2 theta standard Cauchy; in the chart q_tt = 1 the join
    averages it and a mean of two independent Cauchy variables is the same Cauchy law."""
    n = 100_000
    for generations in (1, 2, 3):
        result = rg.run_pool(2, "fpa_random_axes", n, generations, seed=10, progress=False)
        tan2 = _principal_tan(result.rows)
        assert stats.kstest(tan2, "cauchy").pvalue > 1e-3


def test_finite_pool_distorts_the_cauchy_law_with_generation():
    """Repeated ancestors in a finite pool correlate the pair: the law narrows progressively,
    faster for smaller N (measured, not hidden)."""
    distortion = {}
    for n in (256, 16_384):
        result = rg.run_pool(2, "fpa_random_axes", n, 24, seed=11, progress=False)
        distortion[n] = stats.kstest(_principal_tan(result.rows), "cauchy").statistic
    assert distortion[256] > 0.3
    assert distortion[16_384] < distortion[256]


@pytest.mark.parametrize("dim", [2, 3])
def test_invariant_sets_stay_invariant_for_30_generations(dim):
    g = np.random.default_rng(20 + dim)
    fpa = rg.q_to_p(traceless(random_q(g, 4096, dim)))
    res = rg.run_pool(dim, "from_array", 4096, 30, seed=1, population=fpa, progress=False)
    assert np.max(rep.isotropic_fraction_rows(res.rows)) < 1e-12
    assert res.stats["chi"].max() < 1e-12
    pressureless = rg.q_to_p(with_identity_row(random_q(g, 4096, dim)))
    res = rg.run_pool(dim, "from_array", 4096, 30, seed=1, population=pressureless, progress=False)
    assert np.max(1 - rep.isotropic_fraction_rows(res.rows)) < 1e-12
    assert res.stats["one_minus_chi"].max() < 1e-12


def test_random_direction_schedule_on_fpa_and_schedules_are_uniform():
    res = rg.run_pool(
        3, "fpa_random_axes", 2048, 6, seed=2, schedule="random_direction", progress=False
    )
    assert np.max(rep.isotropic_fraction_rows(res.rows)) < 1e-12
    normals = np.array([pl.schedule_normal("random_direction", 3, g, 9) for g in range(1, 3001)])
    assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-14)
    assert stats.kstest(normals[:, 2], "uniform", args=(-1, 2)).pvalue > 1e-4  # Archimedes
    angles = np.array(
        [np.arctan2(*pl.schedule_normal("random_direction", 2, g, 9)[::-1]) for g in range(1, 3001)]
    )
    assert stats.kstest(angles, "uniform", args=(-np.pi, 2 * np.pi)).pvalue > 1e-4
    axes = [pl.schedule_normal("random_axis", 3, g, 9) for g in range(1, 3001)]
    assert stats.chisquare(np.bincount(axes, minlength=3)).pvalue > 1e-4


def test_statistics_against_direct_numpy():
    g = np.random.default_rng(30)
    for dim in (2, 3):
        q = random_q(g, 5000, dim)
        rows = rep.canonical_rows(rg.to_mandel(q))
        st = pst.population_statistics(rows, dim, 1)
        chi = rg.isotropic_fraction(rg.q_to_p(q))
        k = np.floor(pst.QUANTILES * (len(chi) - 1) + 0.5).astype(int)
        assert_allclose(st["chi"], np.sort(chi)[k], rtol=1e-12)
        assert_allclose(st["one_minus_chi"], np.sort(1 - chi)[k], rtol=1e-9)
        # chart spread: coordinates by a linear solve in numpy
        tang = rg.tangential_basis(1, dim)
        comp = pst.complement_basis(tang)
        x = np.linalg.solve(rows @ tang, rows @ comp).reshape(5000, -1)
        ref = np.median(x, axis=0)  # sample is the whole population here (N < 65536)
        dist = np.linalg.norm(x - ref, axis=1)
        assert_allclose(st["chart_spread"], np.sort(dist)[k], rtol=1e-8)
        if dim == 2:
            hyper = np.mean(rg.propagation_type(rg.q_to_p(q)) == rep.HYPERBOLIC)
            assert st["hyperbolic_fraction"] == pytest.approx(hyper)
            assert st["compressive_fraction"] == pytest.approx(
                np.mean(rg.admits_compressive_stress(rg.q_to_p(q)))
            )


def test_distance_to_fpa_set_is_sqrt_two_chi():
    """The nearest FPA constraint: project the one direction of W that leaves H = I-perp."""
    g = np.random.default_rng(31)
    e = rep.isotropic_unit(3)
    for q in random_q(g, 20, 3):
        rows = rep.canonical_rows(rg.to_mandel(q)[None])[0]
        w0 = rows.T @ (rows @ e)
        chi = w0 @ w0
        w0 /= np.linalg.norm(w0)
        rest = np.linalg.svd(rows - np.outer(rows @ w0, w0))[2][:2]  # W intersect H
        proj_h = w0 - (w0 @ e) * e
        nearest = rep.projector_from_rows(np.vstack([proj_h, rest]))
        assert_allclose(np.einsum("k,kl,l->", e, nearest, e), 0.0, atol=1e-14)
        dist = np.linalg.norm(rep.projector_from_rows(rows) - nearest)
        assert dist == pytest.approx(np.sqrt(2 * chi), rel=1e-10)


# ------------------------------------------------------------------------------ lattice mode
def test_lattice_mode_independent_inputs_halve_variance():
    res = rg.run_pool(
        2, "near_fpa", 256 * 256, 10, seed=5, mode="lattice", eps=1e-4, progress=False
    )
    assert list(res.stats["n_members"].values) == [65536 >> g for g in range(11)]
    _contraction_check(res, skip=0, n_se=5.0)


def test_lattice_staggered_anticorrelation_cancels_while_pool_does_not():
    """Perfectly anticorrelated neighbours: the first lattice join cancels the linear
    perturbation, the pool (random partners) only halves its variance."""
    lattice = rg.run_pool(
        2,
        "staggered",
        128 * 128,
        2,
        seed=6,
        mode="lattice",
        eps=1e-4,
        anticorrelation=1.0,
        progress=False,
    )
    assert lattice.contraction.values[1] < 1e-2
    field = rg.rows_to_p(
        ens.draw_ensemble(2, "staggered", 128 * 128, 6, (128, 128), eps=1e-4, anticorrelation=1.0)
    )
    pool = rg.run_pool(2, "from_array", 128 * 128, 2, seed=6, population=field, progress=False)
    assert abs(pool.contraction.values[1] - INV_SQRT2) < 0.03
    # the staggered field has zero spatial average of p (checkerboard sign), like grain p's
    assert np.abs(field.mean(axis=0)).max() < 0.05 * np.abs(field).mean()


def test_lattice_bad_input():
    with pytest.raises(ValueError, match="n: lattice mode needs"):
        rg.run_pool(2, "gaussian", 1000, 1, seed=0, mode="lattice")
    with pytest.raises(ValueError, match="generations: a lattice of 64 cells"):
        rg.run_pool(2, "gaussian", 64, 7, seed=0, mode="lattice")
    with pytest.raises(ValueError, match="schedule: lattice mode"):
        rg.run_pool(2, "gaussian", 64, 2, seed=0, mode="lattice", schedule="random_axis")
    with pytest.raises(ValueError, match="staggered"):
        rg.run_pool(2, "staggered", 64, 2, seed=0)


# ------------------------------------------------------------------------------ reproducibility
def test_bit_identical_for_any_thread_count():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs at least 2 numba threads")
    results = []
    for threads in (1, 2):
        numba.set_num_threads(threads)
        try:
            for dim in (2, 3):
                results.append(rg.run_pool(dim, "gaussian", 30_001, 4, seed=42, progress=False))
        finally:
            numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for a, b in zip(results[:2], results[2:], strict=True):
        _assert_same_run(a, b)


def test_same_seed_same_run_other_seed_other_run():
    a = rg.run_pool(2, "gaussian", 5000, 3, seed=1, progress=False)
    b = rg.run_pool(2, "gaussian", 5000, 3, seed=1, progress=False)
    c = rg.run_pool(2, "gaussian", 5000, 3, seed=2, progress=False)
    assert_array_equal(a.rows, b.rows)
    assert not np.array_equal(a.rows, c.rows)


@pytest.mark.parametrize("dim", [2, 3])
def test_reused_generation_buffers_change_nothing(dim, monkeypatch):
    """``run_pool`` alternates two output buffers: the run equals one with a fresh array per
    generation (a callback turns the reuse off), and a caller's initial population is never
    written to."""
    p0 = rg.rows_to_p(ens.draw_ensemble(dim, "gaussian", 3000, 4, None))
    p_before = p0.copy()
    made = []
    original = pl.pool_generation_with_statistics

    def recording(*args, **kwargs):
        result = original(*args, **kwargs)
        made.append(result[0])
        return result

    monkeypatch.setattr(pl, "pool_generation_with_statistics", recording)
    kwargs = {"seed": 3, "progress": False, "population": p0}
    reused = rg.run_pool(dim, "from_array", 3000, 5, **kwargs)
    assert len({r.ctypes.data for r in made}) == 2  # two buffers, alternating
    made.clear()
    seen = []
    fresh = rg.run_pool(
        dim, "from_array", 3000, 5, on_generation=lambda g, r: seen.append(r), **kwargs
    )
    assert len({r.ctypes.data for r in seen}) == 6  # a callback sees every array once
    assert_array_equal(reused.rows, fresh.rows)
    for name in ("chi", "distance_median", "chart_spread"):
        assert_array_equal(reused.stats[name].values, fresh.stats[name].values)
    assert_array_equal(p0, p_before)
    with pytest.raises(ValueError, match="out: must not overlap"):
        rows = ens.draw_ensemble(dim, "gaussian", 100, 4, None)
        pl.pool_generation(rows, dim, 1, 0, 0, out=rows)
    with pytest.raises(ValueError, match="out: must be a C-contiguous"):
        pl.pool_generation(rows, dim, 1, 0, 0, out=np.empty((99,) + rows.shape[1:]))


def _assert_same_run(a, b) -> None:
    assert_array_equal(a.rows, b.rows)
    assert set(a.stats.data_vars) == set(b.stats.data_vars)
    for name in a.stats.data_vars:
        assert_array_equal(a.stats[name].values, b.stats[name].values, err_msg=name)


def _large_arrays(value, limit: int, depth: int = 2) -> list[int]:
    """Sizes of the arrays above ``limit`` bytes in ``value`` or in the containers it holds."""
    if isinstance(value, np.ndarray):
        return [value.nbytes] if value.nbytes > limit else []
    if depth and isinstance(value, dict):
        value = list(value.values())
    if depth and isinstance(value, (list, tuple, set, frozenset)):
        return [size for item in value for size in _large_arrays(item, limit, depth - 1)]
    return []


def test_no_large_buffer_outlives_a_run(monkeypatch):
    """The statistics' work arrays belong to the run (``StatisticsWorkspace``): after
    ``run_pool`` returns, no module of the engine or the statistics holds an array of more
    than a few kB, and the run's workspace is gone."""
    import gc
    import importlib
    import pkgutil
    import weakref

    import rgflow.kernels
    from rgflow.pool import statistics as rst

    made = []

    class Recorded(rst.StatisticsWorkspace):
        def __init__(self):
            super().__init__()
            made.append(weakref.ref(self))

    monkeypatch.setattr(rst, "StatisticsWorkspace", Recorded)
    for dim, n in ((2, 2**18), (3, 2**15)):
        rg.run_pool(dim, "gaussian", n, 2, seed=1, progress=False)
    assert made  # run_pool made a workspace per run ...
    gc.collect()
    assert all(ref() is None for ref in made)  # ... and released it
    from rgflow.pool import result, resume, run, setup

    modules = [pl, rst, run, setup, resume, result, rg.blockmap] + [
        importlib.import_module(f"rgflow.kernels.{info.name}")
        for info in pkgutil.iter_modules(rgflow.kernels.__path__)
    ]
    for module in modules:
        for name, value in vars(module).items():
            assert not _large_arrays(value, 8192), f"{module.__name__}.{name}"


def test_concurrent_runs_in_threads_equal_serial_runs():
    """Runs in three Python threads at once (d = 2 and 3, fused and separate statistics
    passes, different sizes) give the results of the same runs one after the other: nothing
    of a run is shared."""
    from concurrent.futures import ThreadPoolExecutor

    configs = [
        {"dim": 2, "ensemble": "gaussian", "n": 200_001, "generations": 3, "seed": 1},
        {"dim": 3, "ensemble": "gaussian", "n": 30_000, "generations": 3, "seed": 2},
        {"dim": 2, "ensemble": "near_fpa", "n": 5000, "generations": 5, "seed": 3, "eps": 0.01},
        {
            "dim": 3, "ensemble": "near_pressureless", "n": 8192, "generations": 4, "seed": 4,
            "schedule": "random_direction",
        },
        {"dim": 2, "ensemble": "gaussian", "n": 70_000, "generations": 4, "seed": 5},
    ]  # fmt: skip

    def run(config):
        return rg.run_pool(progress=False, **config)

    serial = [run(config) for config in configs]
    if numba.threading_layer() == "workqueue":
        pytest.skip("the workqueue threading layer is not thread-safe")
    with ThreadPoolExecutor(max_workers=3) as executor:
        threaded = list(executor.map(run, configs))
    for a, b in zip(serial, threaded, strict=True):
        _assert_same_run(a, b)


RUN_SCRIPT = textwrap.dedent(
    """
    import sys, time
    import rgflow as rg
    from rgflow.pool import step as pl
    from rgflow.pool import statistics as pst
    slow = sys.argv[2] == "slow"
    original = pl.pool_generation_with_statistics
    def slowed(*args, **kwargs):
        if slow:
            time.sleep(0.4)
        return original(*args, **kwargs)
    pl.pool_generation_with_statistics = slowed
    rg.run_pool(2, "gaussian", 20000, 12, seed=7, checkpoint=sys.argv[1], progress=False)
    print("done")
    """
)


def test_kill_minus_9_and_resume_is_bit_identical(tmp_path):
    ckpt = tmp_path / "run.ckpt.npz"
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    proc = subprocess.Popen([sys.executable, "-c", RUN_SCRIPT, str(ckpt), "slow"], env=env)
    deadline = time.time() + 120
    while time.time() < deadline:
        if ckpt.exists():
            meta, _ = checkpoints.load_checkpoint(ckpt)
            if meta["generation"] >= 3:
                break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    meta, _ = checkpoints.load_checkpoint(ckpt)
    assert 3 <= meta["generation"] < 12, "the run was not killed mid-way"
    # resume to the end, then compare with an uninterrupted in-process run
    out = subprocess.run(
        [sys.executable, "-c", RUN_SCRIPT, str(ckpt), "fast"],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    resumed = rg.run_pool(2, "gaussian", 20000, 12, seed=7, checkpoint=ckpt, progress=False)
    fresh = rg.run_pool(2, "gaussian", 20000, 12, seed=7, progress=False)
    assert_array_equal(resumed.rows, fresh.rows)
    for name in fresh.stats.data_vars:
        assert_array_equal(resumed.stats[name].values, fresh.stats[name].values)
    assert not list(tmp_path.glob(".*.tmp")), "a temporary checkpoint file was left behind"


def test_mismatching_checkpoint_is_never_reused(tmp_path):
    ckpt = tmp_path / "c.npz"
    rg.run_pool(2, "gaussian", 1000, 2, seed=1, checkpoint=ckpt, progress=False)
    with pytest.raises(ValueError, match="checkpoint: .* other parameters.*seed"):
        rg.run_pool(2, "gaussian", 1000, 2, seed=2, checkpoint=ckpt, progress=False)
    # another version: tamper with the recorded version
    meta, arrays = checkpoints.load_checkpoint(ckpt)
    meta["provenance"]["rgflow_version"] = "0.0.1"
    checkpoints.save_checkpoint(ckpt, meta, arrays)
    with pytest.raises(ValueError, match="rgflow_version"):
        rg.run_pool(2, "gaussian", 1000, 2, seed=1, checkpoint=ckpt, progress=False)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not an rgflow checkpoint"):
        rg.run_pool(2, "gaussian", 1000, 2, seed=1, checkpoint=junk, progress=False)


# ------------------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n": 1}, "n: must be"),
        ({"n": 2.5}, "n: expected an integer"),
        ({"generations": 0}, "generations: must be"),
        ({"schedule": "zigzag"}, "schedule: unknown"),
        ({"schedule": "fixed"}, "normal: schedule 'fixed'"),
        ({"schedule": "fixed", "normal": 5}, "normal: axis index"),
        ({"ensemble": "lognormal"}, "ensemble: unknown"),
        ({"ensemble": "near_fpa", "eps": 3.0}, r"eps: must lie in \[0, 1\]"),
        ({"ensemble": "near_fpa", "eps": float("nan")}, "eps: must lie"),
        ({"ensemble": "near_fpa", "temperature": 1.0}, "temperature: not a parameter"),
        ({"mode": "tree"}, "mode: unknown"),
        ({"seed": -1}, "seed: must be"),
        ({"dim": 4}, "dim: must be 2 or 3"),
        ({"ensemble": "from_array"}, "population: required"),
        ({"ensemble": "from_array", "population": np.zeros((10, 2, 2, 2))}, "population: expected"),
        (
            {"ensemble": "from_array", "population": np.full((10, 2, 2, 2, 2), np.nan)},
            "population: contains non-finite",
        ),
    ],
)
def test_bad_input(kwargs, match):
    args = {"dim": 2, "ensemble": "gaussian", "n": 10, "generations": 1, "seed": 0}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        rg.run_pool(
            args.pop("dim"),
            args.pop("ensemble"),
            args.pop("n"),
            args.pop("generations"),
            progress=False,
            **args,
        )


def test_population_from_file_and_provenance(tmp_path):
    g = np.random.default_rng(40)
    p = rg.q_to_p(random_q(g, 100, 3))
    path = tmp_path / "pop.npz"
    np.savez(path, p=p)
    a = rg.run_pool(3, "from_array", 100, 2, seed=3, population=str(path), progress=False)
    b = rg.run_pool(3, "from_array", 100, 2, seed=3, population=p, progress=False)
    assert_array_equal(a.rows, b.rows)
    assert a.stats.attrs["population_file"] == str(path)
    assert a.stats.attrs["rgflow_version"] == rg.__version__
    assert json.loads(a.stats.attrs["ensemble_params"]) == {}
    assert a.population.shape == (100, 3, 3, 3, 3)
    with pytest.raises(ValueError, match="population: has 100 members but n = 50"):
        rg.run_pool(3, "from_array", 50, 2, seed=3, population=p, progress=False)


def test_base_constraints_are_generic_for_every_axis():
    for dim in (2, 3):
        for base in (ens.fpa_base(dim), ens.pressureless_base(dim)):
            for axis in range(dim):
                t = base @ rg.tangential_basis(axis, dim)
                assert abs(np.linalg.det(t)) > 0.05
        assert rep.isotropic_fraction_rows(ens.fpa_base(dim)) < 1e-15
        assert rep.isotropic_fraction_rows(ens.pressureless_base(dim)) == pytest.approx(1.0)


@pytest.mark.parametrize("dim", [2, 3])
def test_offset_moves_the_mean_off_the_set_and_it_persists(dim):
    """near_pressureless offset: the distance to the set starts at sqrt2 |D| offset / |q| and,
    with tiny fluctuations, stays there (a neutral direction of the exact recursion)."""
    offset = 0.02
    rows = ens.draw_ensemble(dim, "near_pressureless", 64, 0, eps=0.0, offset=offset)
    expected = np.sqrt(2) * offset / np.sqrt(1 + offset**2)
    assert_allclose(np.sqrt(2 * (1 - rep.isotropic_fraction_rows(rows))), expected, rtol=1e-10)
    res = rg.run_pool(dim, "near_pressureless", 8192, 6, seed=2, eps=1e-5, offset=offset,
                      progress=False)
    med = res.stats["distance_pressureless"].sel(quantile=0.5).values
    assert_allclose(med, expected, rtol=2e-3)


@pytest.mark.parametrize("dim", [2, 3])
def test_engine_joins_equal_the_block_map_of_the_drawn_pairs(dim):
    """The engine's tile kernels (vectorised, prefetching) against the block map's per-pair
    kernels on the pairs of the counter-based draw: the same rows bit for bit, for axis and
    oblique normals and a population where every second member is degenerate for x (pairs
    the engine redraws left out)."""
    g = np.random.default_rng(7)
    rows = rep.canonical_rows(g.normal(size=(5003, rep.n_constraints(dim), rep.n_components(dim))))
    degenerate = rows.copy()
    tang = rg.tangential_basis(0, dim)
    # remove the tangential block of every second member: det(Q_tt) = 0 for the x normal
    degenerate[::2] -= degenerate[::2] @ tang @ np.linalg.pinv(tang)
    degenerate = rep.canonical_rows(degenerate)
    oblique = pl.schedule_normal("random_direction", dim, 1, 3)
    for population, normal in ((rows, 0), (rows, dim - 1), (rows, oblique), (degenerate, 0)):
        new, counts = pl.pool_generation(population, dim, 1, 9, normal)
        pairs = pl.pair_indices(len(population), 9, 1)
        ref, report = rg.blockmap.combine_rows(
            population[pairs[:, 0]], population[pairs[:, 1]], normal, dim
        )
        # pairs whose composite has more than c constraints are redrawn by the engine
        assert counts.n_redrawn == report.rank_changed.size
        kept = np.ones(len(population), dtype=bool)
        kept[report.rank_changed] = False
        assert_array_equal(new[kept], ref[kept])
    assert counts.n_reference > 0  # the degenerate population took the reference route
