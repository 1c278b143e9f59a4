"""A scan folder's task files: written without padding, read back unchanged."""

from __future__ import annotations

import numpy as np
import pytest

from rgflow.scan import spec as scan_spec
from rgflow.scan import store
from rgflow.scan.tasks import tasks_of


@pytest.mark.parametrize("dim", [2, 3])
def test_a_sample_is_stored_without_its_padding_and_read_back_unchanged(tmp_path, dim):
    spec = scan_spec.validate_spec(scan_spec.ScanSpec(dims=(dim,), ensembles=("near_fpa",),
                                                      eps=(0.01,), offset=(0.0,), n=(64,),
                                                      generations=2, replicas=2))
    store.prepare_folder(tmp_path, spec)
    task = tasks_of(spec)[0]
    c, m = store.SAMPLE_BLOCK[dim]
    rng = np.random.default_rng(0)
    sample = np.full((3, 64, 3, 6), np.nan)
    sample[..., :c, :m] = rng.normal(size=(3, 64, c, m))
    arrays = {"chi": rng.random((3, 5)), "sample_rows": sample,
              "sample_generation": np.arange(3)}
    store.save_task(tmp_path, task, arrays)
    with np.load(store.task_path(tmp_path, task)) as raw:
        assert raw["sample_rows"].shape == (3, 64, c, m)  # no NaN padding on disk
    back = store.load_task(tmp_path, task)
    assert set(back) == set(arrays)
    for name, value in arrays.items():
        np.testing.assert_array_equal(back[name], value)  # bit for bit, NaN padding included
