"""``rgflow.warmup.cached`` counts a kernel as cached only for this checkout's sources as they
are now (numba's cache folder of this kernels directory, the stored source stamp current)."""

from __future__ import annotations

import hashlib
import pickle

import numba
import pytest
from numba.core.caching import _CacheLocator

from rgflow import _numba, warmup


def _index(folder, stem: str, name: str, stamp: bytes) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{stem}.{name}-10.py311.nbi").write_bytes(
        pickle.dumps(numba.__version__) + pickle.dumps((stamp, {})))


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setattr(_numba, "CACHE", True)
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path))
    return tmp_path


def _mine(cache):
    return cache / _CacheLocator.get_suitable_cache_subpath(str(warmup.KERNELS_DIR / "x.py"))


def test_a_current_index_of_this_checkout_is_cached(cache):
    source = (warmup.KERNELS_DIR / "pool.py").read_bytes()
    assert not warmup.cached(["pool_step_d3"])  # empty cache
    _index(_mine(cache), "pool", "pool_step_d3", hashlib.sha256(source).digest())
    assert warmup.cached(["pool_step_d3"])
    assert not warmup.cached(["pool_step_d3", "join_chunk_d3"])  # one of two missing


def test_another_checkouts_kernels_do_not_count(cache):
    # the same file names and stamps, in the folder numba keys on another path
    source = (warmup.KERNELS_DIR / "pool.py").read_bytes()
    other = cache / _CacheLocator.get_suitable_cache_subpath("/elsewhere/rgflow/kernels/x.py")
    _index(other, "pool", "pool_step_d3", hashlib.sha256(source).digest())
    assert not warmup.cached(["pool_step_d3"])


def test_an_index_of_edited_sources_does_not_count(cache):
    _index(_mine(cache), "pool", "pool_step_d3", hashlib.sha256(b"older source").digest())
    assert not warmup.cached(["pool_step_d3"])
    (_mine(cache) / "pool.pool_step_d3-10.py311.nbi").write_bytes(b"not a pickle")
    assert not warmup.cached(["pool_step_d3"])


def test_no_cache_means_nothing_is_cached(cache, monkeypatch):
    source = (warmup.KERNELS_DIR / "pool.py").read_bytes()
    _index(_mine(cache), "pool", "pool_step_d3", hashlib.sha256(source).digest())
    monkeypatch.setattr(_numba, "CACHE", False)
    assert not warmup.cached(["pool_step_d3"])
