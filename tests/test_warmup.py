"""The scan's warm-up compiles every kernel the scan uses (fresh numba cache, subprocesses)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

#: A small scan over both dimensions, the default scan's ensembles and mode.
SCAN = [
    "--n", "256", "--generations", "8", "--replicas", "2", "--eps", "0.01", "--offset", "0",
    "--no-figures",
]  # fmt: skip

WARM_UP = """
import sys
from rgflow import cli, warmup
from rgflow.cli.scan import _warm_up
from rgflow.cli.scan_config import scan_spec
spec, _ = scan_spec(cli.build_parser().parse_args(["scan", *sys.argv[1:]]))
assert not warmup.kernels_cached(spec.dims), "the fresh cache folder is not empty"
_warm_up(spec, quiet=False)
assert warmup.kernels_cached(spec.dims)
"""


def _compiled(folder: Path) -> set[str]:
    """numba's cache: one ``.nbc`` file per compiled specialisation of a kernel."""
    return {str(p.relative_to(folder)) for p in folder.rglob("*.nbc")}


@pytest.mark.slow
def test_warm_up_covers_every_kernel_of_the_scan(tmp_path):
    """After the warm-up (two processes on an empty cache) a scan of the same parameters,
    with its worker processes, compiles nothing: the cache gains no specialisation, and the
    scan announces no compilation."""
    cache = tmp_path / "numba"
    cache.mkdir()
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "RGFLOW_NUMBA_CACHE": "1"}
    warm = subprocess.run(
        [sys.executable, "-c", WARM_UP, *SCAN],
        capture_output=True, text=True, env=env, timeout=600,
    )  # fmt: skip
    assert warm.returncode == 0, warm.stderr
    assert "compiling the numba kernels" in warm.stdout
    assert "kernels compiled in" in warm.stdout
    after_warm_up = _compiled(cache)
    assert any("pool_step_d3" in name for name in after_warm_up)
    exe = Path(sys.executable).with_name("rgflow")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "rgflow.cli"]
    scan = subprocess.run(
        cmd + ["scan", *SCAN, "--workers", "2", "--out", str(tmp_path / "out")],
        capture_output=True, text=True, env=env, timeout=600,
    )  # fmt: skip
    assert scan.returncode == 0, scan.stderr
    assert "compiling" not in scan.stdout
    new = sorted(_compiled(cache) - after_warm_up)
    assert new == [], f"compiled after the warm-up: {new}"
