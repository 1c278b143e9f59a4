"""Faults: kills, damaged files, a full disk, concurrent scans (issue 16).

Each test provokes the fault for real where it can (a SIGKILL, bytes cut off or flipped in a
file, a size-limited folder) and asserts what the user gets: a one-line error naming the file
or option (exit status 2 on the command line, no traceback), no orphaned process, nothing
finished lost, and a resumed result identical to an uninterrupted one.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_array_equal

import rgflow as rg
from rgflow.errors import InputError
from rgflow.files import atomic, checkpoints


def finished_runs(out: Path) -> list[Path]:
    """A scan folder's finished-run files (not the sample files of runs that keep one)."""
    return [p for p in (out / "tasks").glob("*.npz") if not p.name.endswith(".sample.npz")]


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
    meta, arrays = checkpoints.load_checkpoint(ckpt)
    meta["provenance"]["generations"] = 4
    checkpoints.save_checkpoint(ckpt, meta, arrays)
    return ckpt


def _damage(ckpt: Path, how: str) -> None:
    data = bytearray(ckpt.read_bytes())
    meta, arrays = checkpoints.load_checkpoint(ckpt)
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
        checkpoints.save_checkpoint(ckpt, meta, arrays)
    elif how == "short statistics":
        arrays["stat_chi"] = arrays["stat_chi"][:1]
        checkpoints.save_checkpoint(ckpt, meta, arrays)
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
    with pytest.raises(checkpoints.CheckpointDamagedError) as info:
        _run(checkpoint)
    message = str(info.value)
    assert isinstance(info.value, InputError) and "\n" not in message
    assert str(checkpoint) in message and re.search(what, message), message
    assert "restart=True" in message
    # on request the run starts from scratch (and overwrites the damaged file)
    again = _run(checkpoint, restart=True)
    assert_array_equal(again.rows, fresh.rows)
    meta, _ = checkpoints.load_checkpoint(checkpoint)
    assert meta["generation"] == 4


def test_intact_checkpoint_resumes_identically(checkpoint):
    resumed = _run(checkpoint)
    fresh = rg.run_pool(2, "gaussian", 512, 4, seed=5, progress=False)
    assert_array_equal(resumed.rows, fresh.rows)
    for name in fresh.stats.data_vars:
        assert_array_equal(resumed.stats[name].values, fresh.stats[name].values)


@pytest.mark.parametrize(("dim", "n"), [(2, 64 * 64), (3, 16**3)])
def test_lattice_checkpoint_passes_the_checks_and_resumes_identically(tmp_path, dim, n):
    """The structure check knows that a lattice halves its grid every generation."""
    ckpt = tmp_path / "lattice.npz"
    kwargs = {"seed": 1, "mode": "lattice", "progress": False}
    rg.run_pool(dim, "gaussian", n, 3, checkpoint=ckpt, **kwargs)
    meta, arrays = checkpoints.load_checkpoint(ckpt)
    meta["provenance"]["generations"] = 6
    checkpoints.save_checkpoint(ckpt, meta, arrays)
    resumed = rg.run_pool(dim, "gaussian", n, 6, checkpoint=ckpt, **kwargs)
    assert_array_equal(resumed.rows, rg.run_pool(dim, "gaussian", n, 6, **kwargs).rows)
    arrays["rows"] = arrays["rows"][:2]  # a grid of the wrong size
    checkpoints.save_checkpoint(ckpt, meta, arrays)
    with pytest.raises(checkpoints.CheckpointDamagedError, match="expected a .-d grid of"):
        rg.run_pool(dim, "gaussian", n, 6, checkpoint=ckpt, **kwargs)


def test_legacy_checkpoint_without_checksums_is_read_with_a_warning(checkpoint):
    meta, arrays = checkpoints.load_checkpoint(checkpoint)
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
    assert checkpoints.load_checkpoint(ckpt)[0]["generation"] == 1  # the previous state is intact
    # a live concurrent writer's temporary and a foreign file are never touched
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        live = tmp_path / f".run.npz.{atomic.host_name()}.{sleeper.pid}.abcd.tmp"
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


# ------------------------------------------------------------------------------ scans
def rgflow_cli(*args: str, timeout: float = 300, env=None) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("rgflow")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "rgflow.cli"]
    return subprocess.run(
        cmd + list(args), capture_output=True, text=True, timeout=timeout, env=env or ENV
    )


#: A tiny scan: 1 grid point x 2 pool sizes x 2 replicas = 4 runs of 3 generations.
TINY = ["--dims", "2", "--ensembles", "near_fpa", "--eps", "0.01", "--offset", "0", "--n",
        "256", "--generations", "3", "--replicas", "2", "--no-figures", "--quiet"]  # fmt: skip
TINY_SPEC = {"dims": (2,), "ensembles": ("near_fpa",), "eps": (0.01,), "offset": (0.0,),
             "n": (256,), "generations": 3, "replicas": 2}  # fmt: skip


@pytest.fixture(scope="module")
def tiny_reference(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("tiny") / "out"
    res = rgflow_cli("scan", *TINY, "--out", str(out), "--workers", "1")
    assert res.returncode == 0, res.stderr
    return out


def same_as(out: Path, reference: Path) -> bool:
    from rgflow.scan import store as scan_store

    a = scan_store.open_scan(out / "results.nc").load()
    b = scan_store.open_scan(reference / "results.nc").load()
    return scan_store.same_results(a, b)


def _descendants(root: int) -> set[int]:
    parents: dict[int, int] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[-1].split()
        except OSError:
            continue
        parents[int(stat.parent.name)] = int(fields[1])
    found, frontier = set(), {root}
    while frontier:
        frontier = {pid for pid, ppid in parents.items() if ppid in frontier} - found
        found |= frontier
    return found


def _alive(pid: int) -> bool:
    return atomic.pid_alive(pid)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to find workers")
def test_killing_the_scan_kills_its_workers(tmp_path):
    """SIGKILL of ``rgflow scan --workers 2`` while both workers run: none survives."""
    out = tmp_path / "killed"
    slow = [{"256": "16384", "3": "40"}.get(a, a) for a in TINY]
    slow[slow.index("--dims") + 1] = "3"
    exe = Path(sys.executable).with_name("rgflow")
    proc = subprocess.Popen(
        [str(exe), "scan", *slow, "--out", str(out), "--workers", "2"],
        env=ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    workers: set[int] = set()
    deadline = time.time() + 120
    try:
        while time.time() < deadline and proc.poll() is None:
            claims = list((out / "tasks").glob("*.claim")) if (out / "tasks").exists() else []
            workers = _descendants(proc.pid)
            if len(claims) >= 2 and len(workers) >= 2:  # both workers are inside a run
                break
            time.sleep(0.05)
        assert proc.poll() is None and len(workers) >= 2, "the scan ended before the kill"
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        deadline = time.time() + 5
        while time.time() < deadline and any(_alive(p) for p in workers):
            time.sleep(0.1)
        survivors = [p for p in workers if _alive(p)]
        assert not survivors, f"orphaned worker processes {survivors}"
    finally:
        for pid in workers:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
    # the folder resumes: the dead workers' claims are stale and taken over
    res = rgflow_cli("scan", *slow, "--out", str(out), "--workers", "1", timeout=600)
    assert res.returncode == 0, res.stderr
    assert not list((out / "tasks").glob("*.claim"))


@pytest.mark.parametrize("how", ["truncated", "bit-flipped"])
def test_damaged_task_file_is_named_and_rerun_after_deletion(tmp_path, tiny_reference, how):
    out = tmp_path / "scan"
    shutil.copytree(tiny_reference, out)  # a finished scan (as the CLI wrote it)
    victim = sorted(finished_runs(out))[1]
    data = bytearray(victim.read_bytes())
    if how == "truncated":
        victim.write_bytes(bytes(data[: len(data) // 2]))
    else:  # a bit of the first array's (compressed) data, in its middle
        import zipfile

        first = zipfile.ZipFile(victim).infolist()[0]
        local = first.header_offset  # its local header: 30 bytes, the name, an extra field
        names = int.from_bytes(data[local + 26 : local + 28], "little")
        extra = int.from_bytes(data[local + 28 : local + 30], "little")
        data[local + 30 + names + extra + first.compress_size // 2] ^= 0x04
        victim.write_bytes(bytes(data))
    res = rgflow_cli("scan", *TINY, "--out", str(out), "--workers", "1")
    assert res.returncode == 2, res.stderr
    line = one_line(res.stderr)
    assert str(victim) in line and "is damaged" in line and "delete it" in line, line
    victim.unlink()
    res = rgflow_cli("scan", *TINY, "--out", str(out), "--workers", "1")
    assert res.returncode == 0, res.stderr
    assert same_as(out, tiny_reference)


# ------------------------------------------------------------------------------ disk full
@pytest.fixture
def small_disk(tmp_path):
    """A real 8 MB filesystem (tmpfs) in ``tmp_path``; skipped where it cannot be mounted
    (needs root or CAP_SYS_ADMIN: the simulated test below covers the same paths then)."""
    mount = tmp_path / "small-disk"
    mount.mkdir()
    res = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", str(mount)],
        capture_output=True,
        text=True,
    )
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({res.stderr.strip()})")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def _fill(disk: Path, keep: int) -> Path:
    """Fill ``disk`` until only ``keep`` bytes are free."""
    stat = os.statvfs(disk)
    free = stat.f_bavail * stat.f_frsize
    filler = disk / "filler"
    with open(filler, "ab") as fh:
        fh.write(b"\1" * max(0, free - keep))
    return filler


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_disk_full_on_a_real_small_filesystem(small_disk, tiny_reference):
    """A full tmpfs: a task write and the results write fail in one line (exit 2, no
    segfault), every finished file stays as it was, and the scan resumes once space is free."""
    out = small_disk / "scan"
    shutil.copytree(tiny_reference, out)  # a finished scan (as the CLI wrote it)
    tasks = sorted(finished_runs(out), key=lambda p: p.stat().st_size)
    # 1. the disk is full when a task is written (one 4 kB page left: the write probe of the
    # folder and the task's claim fit, its 4.3 kB file does not)
    tasks[0].unlink()
    before = _files(out)
    filler = _fill(small_disk, 4096)
    res = rgflow_cli("scan", *TINY, "--out", str(out), "--workers", "1")
    assert res.returncode == 2, (res.returncode, res.stderr)
    line = one_line(res.stderr)
    assert "No space left on device" in line and str(tasks[0]) in line, line
    assert "disk full" in line and "run the same command again" in line, line
    assert _files(out) == before, "a finished file changed, or a temporary was left"
    # 2. room for the task (a few kB) but not for results.nc (about 130 kB)
    filler.unlink()
    _fill(small_disk, 32 * 1024)
    res = rgflow_cli("scan", *TINY, "--out", str(out), "--workers", "1")
    assert res.returncode == 2, (res.returncode, res.stderr)  # -11 was the segfault
    line = one_line(res.stderr)
    assert f"cannot write {out / 'results.nc'}" in line and "disk full" in line, line
    assert (out / "results.nc").read_bytes() == before["results.nc"]
    assert tasks[0].exists() and not list(out.glob(".*.tmp"))
    # 3. space freed: the same command finishes, with the uninterrupted scan's results
    (small_disk / "filler").unlink()
    res = rgflow_cli("scan", *TINY, "--out", str(out), "--workers", "1")
    assert res.returncode == 0, res.stderr
    assert same_as(out, tiny_reference)
    # 4. a disk too full for the folder's write probe: one line too
    _fill(small_disk, 0)
    res = rgflow_cli("scan", *TINY, "--out", str(out), "--workers", "1")
    assert res.returncode == 2 and "disk full" in one_line(res.stderr), res.stderr


def test_disk_full_in_a_worker_process(small_disk, tiny_reference):
    """The same with two worker processes: the worker's error reaches the command line as one
    line, and no worker or temporary is left behind."""
    out = small_disk / "scan"
    shutil.copytree(tiny_reference, out)  # a finished scan (as the CLI wrote it)
    for task in finished_runs(out):
        task.unlink()
    (out / "results.nc").unlink()
    _fill(small_disk, 4096)
    exe = Path(sys.executable).with_name("rgflow")
    proc = subprocess.Popen(
        [str(exe), "scan", *TINY, "--out", str(out), "--workers", "2"],
        env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    children: set[int] = set()
    while proc.poll() is None:
        children |= _descendants(proc.pid)
        time.sleep(0.05)
    _, err = proc.communicate()
    assert proc.returncode == 2, (proc.returncode, err)
    line = one_line(err)
    assert "No space left on device" in line and str(out) in line, line
    assert not list(out.rglob(".*.tmp")) and not list((out / "tasks").glob("*.claim"))
    time.sleep(1.0)
    assert not [p for p in children if _alive(p)], "a worker outlived the scan"


DISK_FULL_AT = textwrap.dedent(
    """
    import errno, os, sys
    from rgflow import cli
    fail_at = int(sys.argv[1])  # this fsync of an atomic write (a task, results.nc) fails
    calls = []
    real = os.fsync
    def fsync(fd):
        calls.append(fd)
        if len(calls) == fail_at:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd)
    os.fsync = fsync
    sys.exit(cli.main(sys.argv[2:]))
    """
)


def test_disk_full_simulated_at_the_kth_write(tmp_path, tiny_reference):
    """ENOSPC simulated deterministically (``os.fsync`` of the k-th atomic write raises it, as
    a full disk does at write, fsync or close): the same guarantees on any machine."""
    out = tmp_path / "scan"

    def scan_failing_at(k: int) -> str:
        res = subprocess.run(
            [sys.executable, "-c", DISK_FULL_AT, str(k), "scan", *TINY, "--out", str(out),
             "--workers", "1"],
            capture_output=True, text=True, env=ENV, timeout=300,
        )  # fmt: skip
        assert res.returncode == 2, (k, res.returncode, res.stderr)
        assert not list(out.rglob(".*.tmp")), "a temporary was left behind"
        return one_line(res.stderr)

    # writes: scan.json, task 1's population sample, task 1, task 2, task 3 (fails): two
    # tasks are kept (and the sample of the first)
    line = scan_failing_at(5)
    assert "disk full" in line and str(out / "tasks") in line, line
    assert len(list(finished_runs(out))) == 2
    kept = _files(out)
    # tasks 3 and 4, results.nc (fails): the tasks are kept, no partial results file
    line = scan_failing_at(3)
    assert f"cannot write {out / 'results.nc'}" in line and "disk full" in line, line
    assert all(_files(out)[name] == data for name, data in kept.items())
    assert len(list(finished_runs(out))) == 4 and not (out / "results.nc").exists()
    res = rgflow_cli("scan", *TINY, "--out", str(out), "--workers", "1")
    assert res.returncode == 0, res.stderr
    assert same_as(out, tiny_reference)
    # a rerun that cannot rewrite results.nc leaves the previous one as it was
    kept = _files(out)
    line = scan_failing_at(1)
    assert f"cannot write {out / 'results.nc'}" in line, line
    assert _files(out) == kept


# ------------------------------------------------------------------------------ concurrency
COUNTED_SCAN = textwrap.dedent(
    """
    import os, sys, time
    from rgflow import cli
    from rgflow.scan import execute as scan_execute
    log, real = sys.argv[1], scan_execute.run_task
    ready = log + f".ready.{os.getpid()}"
    def run_task(task, progress=False):
        if not os.path.exists(ready):  # first run: wait (up to 60 s) until both scans run
            open(ready, "w").close()
            deadline = time.time() + 60
            folder = os.path.dirname(log)
            while time.time() < deadline and sum(".ready." in f for f in os.listdir(folder)) < 2:
                time.sleep(0.05)
        with open(log, "a") as fh:  # one line per run, appended atomically (O_APPEND)
            fh.write(f"{task.key()} {os.getpid()}\\n")
        time.sleep(1.0)  # slow enough that the two scans overlap
        return real(task, progress)
    scan_execute.run_task = run_task
    sys.exit(cli.main(sys.argv[2:]))
    """
)


def test_two_identical_scans_into_one_folder_share_the_work(tmp_path, tiny_reference):
    out, log = tmp_path / "shared", tmp_path / "runs.log"
    more = [
        {"2": "3"}.get(a, a) if i == TINY.index("--replicas") + 1 else a for i, a in enumerate(TINY)
    ]  # fmt: skip  (3 replicas: 6 runs to share)
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-c",
                COUNTED_SCAN,
                str(log),
                "scan",
                *more,
                "--out",
                str(out),
                "--workers",
                "1",
            ],
            env=ENV,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        for _ in range(2)
    ]
    results = [p.communicate(timeout=600) for p in procs]
    for proc, (_, err) in zip(procs, results, strict=True):
        assert proc.returncode == 0, err
    runs = log.read_text().split()
    keys, pids = runs[0::2], runs[1::2]
    assert len(keys) == 6 and len(set(keys)) == 6, f"a task ran twice: {keys}"
    assert len(set(pids)) == 2, "the second scan did not take part"
    assert {p.name for p in (out / "tasks").iterdir()} == {f"{k}.npz" for k in keys}
    # both finished with the same results (their verdict tables are identical)
    assert results[0][0] == results[1][0] and "d=2 near_fpa eps=0.01 N=256" in results[0][0]
    again = subprocess.run(
        [sys.executable, "-c", COUNTED_SCAN, str(log), "scan", *more, "--out", str(out),
         "--workers", "1"],
        env=ENV, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert again.returncode == 0 and len(log.read_text().split()) == 12, "finished runs reran"


def test_stale_claim_of_a_dead_process_is_taken_over(tmp_path, tiny_reference):
    from rgflow.scan import spec as scan_spec
    from rgflow.scan import store as scan_store
    from rgflow.scan import tasks as scan_tasks

    out = tmp_path / "scan"
    spec = scan_spec.validate_spec(scan_spec.ScanSpec(**TINY_SPEC))
    scan_store.prepare_folder(out, spec)
    tasks = scan_tasks.tasks_of(spec)
    dead = json.dumps({"host": atomic.host_name(), "pid": dead_pid(), "start": None})
    scan_store.claim_path(out, tasks[0]).write_text(dead)
    assert scan_store.claim_is_stale(scan_store.claim_path(out, tasks[0]))
    assert scan_store.claim_task(out, tasks[1]) and not scan_store.claim_task(out, tasks[1])
    scan_store.release_task(out, tasks[1])
    foreign = json.dumps({"host": "another-machine", "pid": 1, "start": None})
    scan_store.claim_path(out, tasks[2]).write_text(foreign)
    assert not scan_store.claim_is_stale(scan_store.claim_path(out, tasks[2]))
    scan_store.claim_path(out, tasks[2]).unlink()
    res = rgflow_cli("scan", *TINY, "--out", str(out), "--workers", "1")
    assert res.returncode == 0, res.stderr
    assert not list((out / "tasks").glob("*.claim"))
    assert same_as(out, tiny_reference)


# ------------------------------------------------------------------------------ options
@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["demo", "--n", "0"], r"argument --n: must be in \[1, 1000000\], got 0"),
        (["demo", "--n", "-5"], r"argument --n: must be in \[1, 1000000\], got -5"),
        (["demo", "--n", "many"], r"argument --n: expected an integer in \[1, 1000000\]"),
        (["demo", "--seed", "-1"], r"argument --seed: must be in \[0, 9223372036854775807\]"),
        (["scan", "--sample-size", "0"], r"sample_size: must be in \[1, 10000000\], got 0"),
    ],
)
def test_out_of_range_options_exit_2_naming_the_option(args, message):
    res = rgflow_cli(*args)
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert re.search(message, one_line(res.stderr)), res.stderr


def test_eps_zero_and_tiny_eps_run_end_to_end(tmp_path):
    """``--eps 0`` (no perturbation) and ``--eps 1e-300`` (below every resolved spread) run to
    the verdict table, the results file and every figure (the plane figure of a population on
    the rim of the disk once failed: "zero-size array")."""
    out = tmp_path / "eps"
    args = [a for a in TINY if a != "--no-figures"]
    args[args.index("--eps") + 1 : args.index("--eps") + 2] = ["0", "1e-300"]
    res = rgflow_cli("scan", *args, "--out", str(out), "--workers", "1")
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr and "internal error" not in res.stderr
    assert "d=2 near_fpa eps=0 N=256" in res.stdout and "eps=1e-300" in res.stdout
    assert (out / "results.nc").exists() and "figure:  " in res.stdout
    assert "rgflow: figure" not in res.stderr, res.stderr  # no figure failed


FAILING_FIGURE = textwrap.dedent(
    """
    import sys
    from rgflow import cli
    from rgflow.plot import figures
    real = figures.kind_figures
    def kind_figures(ds, kind, *args, **kwargs):
        if kind == "cobweb":
            raise RuntimeError("injected failure")
        return real(ds, kind, *args, **kwargs)
    figures.kind_figures = kind_figures
    sys.exit(cli.main(sys.argv[1:]))
    """
)


def test_a_failing_figure_never_hides_the_verdicts(tmp_path):
    out = tmp_path / "fig"
    args = [a for a in TINY if a != "--no-figures"]
    res = subprocess.run(
        [sys.executable, "-c", FAILING_FIGURE, "scan", *args, "--out", str(out), "--workers",
         "1"],
        capture_output=True, text=True, env=ENV, timeout=300,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "d=2 near_fpa eps=0.01 N=256" in res.stdout and "results: " in res.stdout
    failed = [line for line in res.stderr.splitlines() if line.startswith("rgflow: figure")]
    assert failed == [
        f"rgflow: figure cobweb not written: RuntimeError: injected failure (the verdicts and "
        f"{out / 'results.nc'} are complete; rgflow --debug plot {out / 'results.nc'} --kind "
        "cobweb shows the traceback)"
    ]
    assert "Traceback" not in res.stderr
    assert (out / "figures" / "scan_summary.png").exists()  # the other figures are written


def test_sample_size_sets_the_stored_sample_and_nothing_else(tmp_path, tiny_reference):
    from rgflow.scan import spec as scan_spec
    from rgflow.scan import store as scan_store
    from rgflow.scan import tasks as scan_tasks

    out = tmp_path / "small-sample"
    res = rgflow_cli("scan", *TINY, "--out", str(out), "--workers", "1", "--sample-size", "16")
    assert res.returncode == 0, res.stderr
    small = scan_store.open_scan(out / "results.nc").load()
    full = scan_store.open_scan(tiny_reference / "results.nc").load()
    assert small.sizes["member"] == 16 and full.sizes["member"] == 256  # at most N
    assert np.isfinite(small.sample_rows.isel(sample_generation=0)[0, :, :1, :3]).all()
    for name in ("verdict", "slope_late", "contraction", "chi", "landmark_distance"):
        assert small[name].equals(full[name]), name
    assert (out / "results.nc").stat().st_size < (tiny_reference / "results.nc").stat().st_size
    assert json.loads((out / "scan.json").read_text())["sample_size"] == 16
    # the sample size of scans before the option (2048, the default until the folder was
    # cut to 50 MB) is left out of the manifest and of task keys: older folders still resume
    # (with --sample-size 2048); today's default is written
    assert json.loads((tiny_reference / "scan.json").read_text())["sample_size"] == 1024
    legacy_spec = scan_spec.ScanSpec(**TINY_SPEC, sample_size=2048)
    assert "sample_size" not in json.loads(legacy_spec.to_json())
    task = scan_tasks.tasks_of(legacy_spec)[0]
    legacy = f"{task.point.key()}|{task.pool}|{task.replica}|{task.generations}|{task.scan_seed}"
    import hashlib

    assert task.key() == hashlib.sha256(legacy.encode()).hexdigest()[:20]
    small = scan_spec.ScanSpec(**{**TINY_SPEC, "sample_size": 16})
    assert scan_tasks.tasks_of(small)[0].key() != task.key()
    assert scan_tasks.tasks_of(scan_spec.ScanSpec(**TINY_SPEC))[0].key() != task.key()
