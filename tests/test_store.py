"""A scan folder's task files: written without padding, read back unchanged."""

from __future__ import annotations

import numpy as np
import pytest

from rgflow.scan import spec as scan_spec
from rgflow.scan import store
from rgflow.scan.tasks import tasks_of


@pytest.mark.parametrize("dim", [2, 3])
def test_a_sample_is_stored_once_at_float32_without_padding_and_read_back(tmp_path, dim):
    """Its own file (float32, no NaN padding), read back as float32 numbers in the padded
    block; once results.nc holds it and the file is removed, read back from results.nc."""
    from rgflow.scan.tasks import SAMPLE_DTYPE

    spec = scan_spec.validate_spec(scan_spec.ScanSpec(dims=(dim,), ensembles=("near_fpa",),
                                                      eps=(0.01,), offset=(0.0,), n=(64,),
                                                      generations=2, replicas=2))
    store.prepare_folder(tmp_path, spec)
    task = tasks_of(spec)[0]
    assert store.keeps_sample(task)
    c, m = store.SAMPLE_BLOCK[dim]
    rng = np.random.default_rng(0)
    sample = np.full((3, 64, 3, 6), np.nan)
    sample[..., :c, :m] = rng.normal(size=(3, 64, c, m))
    arrays = {"chi": rng.random((3, 5)), "sample_rows": sample,
              "sample_generation": np.arange(3)}
    store.save_task(tmp_path, task, arrays)
    with np.load(store.task_path(tmp_path, task)) as raw:
        assert "sample_rows" not in raw.files  # the statistics file holds no sample
    with np.load(store.sample_path(tmp_path, task)) as raw:
        assert raw["sample_rows"].shape == (3, 64, c, m)  # no NaN padding on disk
        assert raw["sample_rows"].dtype == SAMPLE_DTYPE
    back = store.load_task(tmp_path, task)
    assert set(back) == set(arrays)
    expected = dict(arrays, sample_rows=sample.astype(SAMPLE_DTYPE).astype(float))
    for name, value in expected.items():
        np.testing.assert_array_equal(back[name], value)  # NaN padding included
    assert set(store.load_task(tmp_path, task, sample=False)) == {"chi"}


def test_a_finished_scan_keeps_each_number_once_and_resumes_from_results(tmp_path):
    """After a scan, tasks/ holds only markers (results.nc holds every number); a rerun
    reads the runs from results.nc and gives the same Dataset without running any; with
    results.nc deleted too, every run runs again, to the same results."""
    from rgflow.scan import execute, run_scan
    from rgflow.scan.run import checked_spec

    grid = dict(dims=[2], ensembles=["near_fpa"], eps=[0.01], offset=[0.0], n=256,
                generations=3, replicas=2)
    out = tmp_path / "scan"
    first = run_scan(out=out, **grid)
    tasks = tasks_of(checked_spec(None, **grid))
    assert not list((out / "tasks").glob("*.sample.npz"))
    for task in tasks:
        with np.load(store.task_path(out, task)) as raw:
            assert raw.files == [store.IN_RESULTS]
        assert store.has_result(out, task)
    ran: list = []
    real = execute.run_task
    execute.run_task = lambda *a, **k: ran.append(a) or real(*a, **k)
    try:
        again = run_scan(out=out, **grid)
        assert ran == []  # every run read back from results.nc
        assert store.same_results(first, again)
        assert first["sample_rows"].identical(again["sample_rows"])
        (out / store.RESULTS_NAME).unlink()
        assert not any(store.has_result(out, t) for t in tasks)
        third = run_scan(out=out, **grid)
        assert len(ran) == len(tasks)
        assert store.same_results(first, third)
    finally:
        execute.run_task = real
