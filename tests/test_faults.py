"""Faults: kills, damaged files, a full disk, concurrent scans (issue 16).

Each test provokes the fault for real where it can (a SIGKILL, bytes cut off or flipped in a
file, a size-limited folder) and asserts what the user gets: a one-line error naming the file
or option (exit status 2 on the command line, no traceback), no orphaned process, nothing
finished lost, and a resumed result identical to an uninterrupted one.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_array_equal

import rgflow as rg
from rgflow import io as rio
from rgflow.errors import InputError

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(REPO), "NUMBA_NUM_THREADS": "1"}


def dead_pid() -> int:
    """The pid of a process that has exited (and been reaped)."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def one_line(text: str) -> str:
    lines = text.strip().splitlines()
    assert len(lines) == 1, text
    assert "Traceback" not in text
    return lines[0]


# ------------------------------------------------------------------------------ checkpoints
def _run(ckpt, **kwargs):
    return rg.run_pool(2, "gaussian", 512, 4, seed=5, checkpoint=ckpt, progress=False, **kwargs)


@pytest.fixture
def checkpoint(tmp_path) -> Path:
    ckpt = tmp_path / "run.npz"
    rg.run_pool(2, "gaussian", 512, 2, seed=5, checkpoint=ckpt, progress=False)
    # a checkpoint of generation 2 of the 4-generation run: rewrite its provenance
    meta, arrays = rio.load_checkpoint(ckpt)
    meta["provenance"]["generations"] = 4
    rio.save_checkpoint(ckpt, meta, arrays)
    return ckpt


def _damage(ckpt: Path, how: str) -> None:
    data = bytearray(ckpt.read_bytes())
    meta, arrays = rio.load_checkpoint(ckpt)
    if how == "truncated":
        ckpt.write_bytes(bytes(data[: len(data) // 2]))
    elif how == "bit-flipped":
        # a bit in the middle of the rows' bytes (the largest member of the archive)
        start = bytes(data).find(arrays["rows"].tobytes()[:64])
        assert start > 0
        data[start + arrays["rows"].nbytes // 2] ^= 0x10
        ckpt.write_bytes(bytes(data))
    elif how in ("scaled", "garbage rows", "nan rows"):
        # valid metadata (the old checksums), damaged rows written as a valid archive
        rows = arrays["rows"]
        arrays["rows"] = {
            "scaled": rows * 1.0001,
            "garbage rows": np.random.default_rng(0).normal(size=rows.shape),
            "nan rows": np.where(rows > 0, np.nan, rows),
        }[how]
        payload = {"__meta__": np.frombuffer(json.dumps(meta).encode(), np.uint8), **arrays}
        with open(ckpt, "wb") as fh:
            np.savez(fh, **payload)
    elif how == "10 members":
        # consistent checksums, but 10 members for n = 512: the structure check catches it
        arrays["rows"] = arrays["rows"][:10]
        rio.save_checkpoint(ckpt, meta, arrays)
    elif how == "short statistics":
        arrays["stat_chi"] = arrays["stat_chi"][:1]
        rio.save_checkpoint(ckpt, meta, arrays)
    else:
        raise AssertionError(how)


@pytest.mark.parametrize(
    ("how", "what"),
    [
        ("truncated", "unreadable"),
        ("bit-flipped", "unreadable|checksum"),
        ("scaled", "'rows' does not match its checksum"),
        ("garbage rows", "'rows' does not match its checksum"),
        ("nan rows", "'rows' does not match its checksum"),
        ("10 members", "10 members, expected n = 512"),
        ("short statistics", "stat_chi has"),
    ],
)
def test_damaged_checkpoint_is_reported_and_restart_recovers(checkpoint, how, what):
    fresh = rg.run_pool(2, "gaussian", 512, 4, seed=5, progress=False)
    _damage(checkpoint, how)
    with pytest.raises(rio.CheckpointDamagedError) as info:
        _run(checkpoint)
    message = str(info.value)
    assert isinstance(info.value, InputError) and "\n" not in message
    assert str(checkpoint) in message and re.search(what, message), message
    assert "restart=True" in message
    # on request the run starts from scratch (and overwrites the damaged file)
    again = _run(checkpoint, restart=True)
    assert_array_equal(again.rows, fresh.rows)
    meta, _ = rio.load_checkpoint(checkpoint)
    assert meta["generation"] == 4


def test_intact_checkpoint_resumes_identically(checkpoint):
    resumed = _run(checkpoint)
    fresh = rg.run_pool(2, "gaussian", 512, 4, seed=5, progress=False)
    assert_array_equal(resumed.rows, fresh.rows)
    for name in fresh.stats.data_vars:
        assert_array_equal(resumed.stats[name].values, fresh.stats[name].values)


def test_legacy_checkpoint_without_checksums_is_read_with_a_warning(checkpoint):
    meta, arrays = rio.load_checkpoint(checkpoint)
    meta = {k: v for k, v in meta.items() if k != "checksums"}
    meta["format"] = "rgflow-pool-checkpoint-1"
    payload = {"__meta__": np.frombuffer(json.dumps(meta).encode(), np.uint8), **arrays}
    with open(checkpoint, "wb") as fh:
        np.savez(fh, **payload)
    with pytest.warns(UserWarning, match="without checksums"):
        resumed = _run(checkpoint)
    assert_array_equal(resumed.rows, rg.run_pool(2, "gaussian", 512, 4, seed=5).rows)


KILLED_WRITE = textwrap.dedent(
    """
    import os, signal, sys
    import numpy as np
    import rgflow as rg
    original = np.savez
    calls = []
    def savez(fh, **arrays):
        calls.append(1)
        if len(calls) == 3:  # the checkpoint of generation 2: half written, then killed
            fh.write(b"PK" + b"x" * 100000)
            fh.flush()
            os.kill(os.getpid(), signal.SIGKILL)
        return original(fh, **arrays)
    np.savez = savez
    rg.run_pool(2, "gaussian", 2000, 6, seed=4, checkpoint=sys.argv[1], progress=False)
    """
)


def test_kill_during_checkpoint_write_leaves_no_temporary_after_resume(tmp_path):
    ckpt = tmp_path / "run.npz"
    proc = subprocess.run([sys.executable, "-c", KILLED_WRITE, str(ckpt)], env=ENV, timeout=120)
    assert proc.returncode == -signal.SIGKILL
    stale = list(tmp_path.glob(".run.npz.*.tmp"))
    assert len(stale) == 1, "the killed write should have left its temporary"
    assert rio.load_checkpoint(ckpt)[0]["generation"] == 1  # the previous state is intact
    # a live concurrent writer's temporary and a foreign file are never touched
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        live = tmp_path / f".run.npz.{rio._host()}.{sleeper.pid}.abcd.tmp"
        live.write_bytes(b"being written")
        other = tmp_path / ".other.npz.tmp"
        other.write_bytes(b"not ours")
        dead_other_host = tmp_path / f".run.npz.elsewhere.{dead_pid()}.abcd.tmp"
        dead_other_host.write_bytes(b"another machine")
        resumed = rg.run_pool(2, "gaussian", 2000, 6, seed=4, checkpoint=ckpt, progress=False)
        assert not stale[0].exists()
        assert live.exists() and other.exists() and dead_other_host.exists()
    finally:
        sleeper.kill()
        sleeper.wait()
    fresh = rg.run_pool(2, "gaussian", 2000, 6, seed=4, progress=False)
    assert_array_equal(resumed.rows, fresh.rows)


# ------------------------------------------------------------------------------ populations
@pytest.mark.parametrize("how", ["truncated", "not numpy", "bit-flipped header"])
def test_corrupt_population_file_names_the_file(tmp_path, how):
    p = rg.q_to_p(np.random.default_rng(1).normal(size=(100, 1, 2, 2)) * [[1, 0], [0, 1]])
    path = tmp_path / "pop.npy"
    np.save(path, p)
    data = bytearray(path.read_bytes())
    if how == "truncated":
        path.write_bytes(bytes(data[: len(data) // 2]))
    elif how == "not numpy":
        path.write_bytes(b"hello, this is text\n" * 50)
    else:
        data[1] ^= 0x01  # the magic string: numpy would call it pickled data
        path.write_bytes(bytes(data))
    with pytest.raises(InputError) as info:
        rg.run_pool(2, "from_array", 100, 2, seed=0, population=str(path), progress=False)
    message = str(info.value)
    assert str(path) in message and "\n" not in message
    assert "pickled" not in message
