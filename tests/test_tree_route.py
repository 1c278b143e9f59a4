"""The streamed tree route (rgflow.tree.run_tree) against its materialised reference, across
threads and dask workers, in memory, and against the exact width contraction."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap

import numba
import numpy as np
import pytest

from rgflow import ensembles
from rgflow.errors import InputError
from rgflow.stability import tree_rates
from rgflow.tree import keep_per_member, materialised_tree, run_tree

WIDTH_RATE = math.log(1.0 / math.sqrt(2.0))

CASES = [
    (2, "fpa_random_axes", "alternating", {}),
    (2, "near_fpa", "random_direction", {"eps": 0.1, "isotropic": 0.05}),
    (2, "gaussian", "random_axis", {}),
    (3, "fpa_random_axes", "random_direction", {"eps": 0.05}),
    (3, "near_pressureless", "alternating", {"eps": 0.1, "offset": 0.02}),
]


def _kept_levels(full, members, generations, sample):
    keep = keep_per_member(members, generations, sample)
    out = []
    for g, level in enumerate(full):
        per = level.reshape((members, -1) + level.shape[1:])[:, : keep[g]]
        flat = per.reshape((-1,) + level.shape[1:])
        out.append(flat[np.isfinite(flat[:, 0, 0])])
    return out


@pytest.mark.parametrize(("dim", "ensemble", "schedule", "params"), CASES)
def test_streamed_tree_equals_the_materialised_tree_bit_for_bit(dim, ensemble, schedule, params):
    generations = 12 if dim == 2 else 10
    members, sample = 3, 300
    streamed = run_tree(dim, ensemble, members, generations, seed=5, schedule=schedule,
                        sample=sample, **params)
    full = materialised_tree(dim, ensemble, members, generations, seed=5, schedule=schedule,
                             **params)
    kept = _kept_levels(full, members, generations, sample)
    for g in range(generations + 1):
        np.testing.assert_array_equal(streamed.samples[g], kept[g], err_msg=f"generation {g}")
    # the sample of every level is the full level where it is smaller than the sample
    top = full[generations]
    np.testing.assert_array_equal(streamed.samples[generations], top)
    assert list(streamed.stats["n_nodes"].values[[0, -1]]) == [members * 2**generations, members]


def test_leaves_are_the_ensembles_batch_draw():
    # generation 0 of one member is the batch draw of the same law under that member's key
    # (the same member functions): the tree's leaves are the ensembles the pool starts from
    result = run_tree(2, "near_fpa", 2, 6, seed=9, sample=64, eps=0.2)
    law = result.samples[0]
    assert law.shape == (64, 1, 3)
    ref = ensembles.draw_ensemble(2, "near_fpa", 20000, 9, eps=0.2)
    # the same law: the median isotropic fraction agrees within sampling error
    from rgflow.representation import isotropic_fraction, rows_to_p

    chi_tree = np.median(isotropic_fraction(rows_to_p(law)))
    chi_ref = np.median(isotropic_fraction(rows_to_p(ref)))
    assert abs(chi_tree - chi_ref) < 5 * np.std(isotropic_fraction(rows_to_p(ref))) / 8


def test_streamed_tree_is_the_same_for_one_and_two_threads():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has one thread here")
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = run_tree(3, "fpa_random_axes", 4, 8, seed=3, schedule="random_direction",
                       sample=64, eps=0.02)
        numba.set_num_threads(2)
        two = run_tree(3, "fpa_random_axes", 4, 8, seed=3, schedule="random_direction",
                       sample=64, eps=0.02)
    finally:
        numba.set_num_threads(before)
    for a, b in zip(one.samples, two.samples, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(one.stats["chart_spread"].values,
                                  two.stats["chart_spread"].values)


def test_streamed_tree_on_a_two_worker_local_cluster_equals_the_local_run():
    distributed = pytest.importorskip("dask.distributed")
    local = run_tree(2, "fpa_random_axes", 6, 10, seed=4, schedule="random_direction",
                     sample=120)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote = run_tree(2, "fpa_random_axes", 6, 10, seed=4, schedule="random_direction",
                          sample=120, scheduler=cluster.scheduler_address, chunks=3)
    for a, b in zip(local.samples, remote.samples, strict=True):
        np.testing.assert_array_equal(a, b)
    for name in ("chart_spread", "distance_fpa", "chi"):
        np.testing.assert_array_equal(local.stats[name].values, remote.stats[name].values)


def test_width_contracts_by_one_over_sqrt2_per_join_up_to_generation_20():
    # a narrow cloud: node g is the average of 2^g independent draws, so its distance to the
    # set falls as 2^(-g/2) at every g, also where a pool of 4096 plateaus (g > 12)
    ds = tree_rates(2, "near_fpa", "alternating", 1e-4, generations=20, members=64,
                    replicas=3, seed=1, window=(14, 20), sample=2048)
    rate, se = float(ds.rate), float(ds.rate_error)
    assert int(ds.window_stop) == 20
    assert se < 0.02
    assert abs(rate - WIDTH_RATE) < 4 * se + 2e-3
    assert float(ds.grains.sel(generation=20)) == 2.0**20


_MEMORY_SCRIPT = textwrap.dedent("""
    import json, os, threading, time
    from rgflow.tree import run_tree, materialised_tree
    PAGE = os.sysconf("SC_PAGE_SIZE")
    def rss():
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * PAGE / 2**20  # MiB resident now
    def peak_during(call):
        # the largest resident size while ``call`` runs, above the size before it
        before, top, done = rss(), [rss()], threading.Event()
        def watch():
            while not done.is_set():
                top[0] = max(top[0], rss())
                time.sleep(0.005)
        t = threading.Thread(target=watch)
        t.start()
        kept = call()
        done.set()
        t.join()
        top[0] = max(top[0], rss())
        return top[0] - before, kept
    run_tree(2, "near_fpa", 2, 4, seed=1, sample=64)
    materialised_tree(2, "near_fpa", 2, 4, seed=1)
    streamed, _ = peak_during(lambda: run_tree(2, "near_fpa", 2, 21, seed=1, sample=64))
    full, _ = peak_during(lambda: materialised_tree(2, "near_fpa", 2, 21, seed=1))
    print(json.dumps({"streamed": streamed, "full": full}))
""")


def test_streamed_tree_memory_does_not_grow_with_the_leaf_count():
    out = subprocess.run([sys.executable, "-c", _MEMORY_SCRIPT], capture_output=True, text=True,
                         check=True, timeout=600)
    mib = json.loads(out.stdout.strip().splitlines()[-1])
    # 2^22 leaves: one level of canonical d = 2 rows is 96 MiB; the stream holds 23 rows
    assert mib["streamed"] < 32, mib
    # the check can fail: the materialised tree of the same leaves is seen at once
    assert mib["full"] > 150, mib


def test_run_tree_refuses_bad_input():
    with pytest.raises(InputError, match="generations"):
        run_tree(2, "near_fpa", 4, 41, seed=0)
    with pytest.raises(InputError, match="ensemble"):
        run_tree(2, "staggered", 4, 4, seed=0)
    with pytest.raises(InputError, match="members"):
        run_tree(2, "near_fpa", 0, 4, seed=0)
    with pytest.raises(InputError, match="eps"):
        run_tree(2, "near_fpa", 4, 4, seed=0, eps=-1.0)
    with pytest.raises(InputError, match="schedule"):
        run_tree(2, "near_fpa", 4, 4, seed=0, schedule="spiral")


def test_single_run_jackknife_error_is_the_spread_of_independent_runs():
    # tree_rates(replicas=1): the rate of all members and the delete-a-group jackknife error
    # over its independent members.  Against the spread of 10 independent runs (each its own
    # seed): the ratio of the mean jackknife se to their standard deviation lies in
    # [0.55, 1.8] with 99 % probability for an honest se (chi^2 with 9 dof), and a narrow
    # cloud's distance falls with the width, ln(1/sqrt 2) per join (exact).
    from rgflow.stability.tree import JACKKNIFE_GROUPS

    runs = [tree_rates(2, "near_fpa", "alternating", 1e-3, generations=10, members=64,
                       replicas=1, seed=200 + s) for s in range(10)]
    rates = np.array([float(r.rate) for r in runs])
    errors = np.array([float(r.rate_error) for r in runs])
    assert all(r.attrs["error_replicas"] == JACKKNIFE_GROUPS for r in runs)
    ratio = errors.mean() / rates.std(ddof=1)
    assert 0.55 <= ratio <= 1.8, ratio
    exact = math.log(1.0 / math.sqrt(2.0))
    assert abs(rates.mean() - exact) < 4 * rates.std(ddof=1) / math.sqrt(rates.size) + 1e-3
