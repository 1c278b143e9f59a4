"""First-run compilation of the scan's numba kernels, each run in a fresh numba cache.

Timed, in a subprocess with its own empty ``NUMBA_CACHE_DIR``: the scan's warm-up
(``rgflow.warmup.warm_up``, two processes on an empty cache) and, as the baseline in the same
run, the serial warm-up (``rgflow.warmup.serial_warm_up``: the same kernel set compiled in one
process, as the scan did before).  The two alternate, round by round, so that both meet the
same load of a shared machine.  Wall time includes the import of rgflow; CPU time is user +
system of the subprocess and its children.  Target: the warm-up of the default scan <= 90 s.

``--old-tree DIR`` adds a third run per round: the warm-up of the code in ``DIR`` (e.g. a
``git archive`` of an older commit; imported through ``PYTHONPATH``), its own
``rgflow.cli._warm_up`` (trees before the CLI became a package) for the default scan.

Usage: ``python benchmarks/bench_compile.py [--rounds R] [--lattice] [--old-tree DIR]``.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time

CODE = """
import sys
from rgflow import scan as sc, warmup
spec = sc.ScanSpec()
modes = ("pool", "lattice") if sys.argv[2] == "1" else spec.modes
if sys.argv[1] == "parallel":
    warmup.warm_up(spec.dims, modes, spec.ensembles, parallel=True)
else:
    warmup.serial_warm_up(spec.dims, modes, spec.ensembles)
assert warmup.kernels_cached(spec.dims)
"""
OLD_CODE = """
from rgflow import cli, scan as sc
cli._warm_up(sc.ScanSpec(), quiet=True)
"""


def run_one(kind: str, lattice: bool, old_tree: str | None = None) -> tuple[float, float]:
    """Wall and CPU seconds of one warm-up of kind ``parallel``, ``serial`` or ``old`` (the
    code in ``old_tree``) in a fresh cache folder (removed afterwards)."""
    folder = tempfile.mkdtemp(prefix="rgflow-bench-compile-")
    env = {**os.environ, "NUMBA_CACHE_DIR": folder, "RGFLOW_NUMBA_CACHE": "1"}
    cmd = [sys.executable, "-c", CODE, kind, "1" if lattice else "0"]
    if kind == "old":
        env["PYTHONPATH"] = os.path.abspath(old_tree)
        cmd = [sys.executable, "-c", OLD_CODE]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    begin = time.perf_counter()
    try:
        subprocess.run(cmd, env=env, check=True, cwd=tempfile.gettempdir())
    finally:
        wall = time.perf_counter() - begin
        shutil.rmtree(folder, ignore_errors=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=1, help="rounds of (parallel, serial)")
    parser.add_argument(
        "--lattice", action="store_true", help="the lattice mode's kernels too (default: off)"
    )
    parser.add_argument("--old-tree", help="also time the warm-up of the code in this folder")
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.1f} (2 cores; others' jobs count)")
    rows = []
    for r in range(args.rounds):
        # alternate which goes first, so that neither always meets the same part of the load
        order = ("parallel", "serial") if r % 2 == 0 else ("serial", "parallel")
        if args.old_tree:
            order = (*order, "old")
        times = {}
        for kind in order:
            times[kind] = run_one(kind, args.lattice, args.old_tree)
            print(f"round {r + 1} {kind:>8}: {times[kind][0]:6.1f} s wall, "
                  f"{times[kind][1]:6.1f} s CPU", flush=True)  # fmt: skip
        rows.append(times)
    print(f"load average at end: {os.getloadavg()[0]:.1f}")
    print()
    print("| round | warm-up wall | serial wall | ratio | warm-up CPU | serial CPU |")
    print("|---|---|---|---|---|---|")
    for r, t in enumerate(rows, 1):
        (pw, pc), (sw, scpu) = t["parallel"], t["serial"]
        print(f"| {r} | {pw:.0f} s | {sw:.0f} s | {pw / sw:.2f} | {pc:.0f} s | {scpu:.0f} s |")
    best = min(t["parallel"][0] for t in rows)
    if args.old_tree:
        for r, t in enumerate(rows, 1):
            ow, oc = t["old"]
            print(f"round {r}: old code {ow:.0f} s wall, {oc:.0f} s CPU; warm-up / old "
                  f"{t['parallel'][0] / ow:.2f}")  # fmt: skip
    print(f"\ntarget <= 90 s: {'met' if best <= 90 else 'not met'} (best warm-up {best:.0f} s)")


if __name__ == "__main__":
    main()
