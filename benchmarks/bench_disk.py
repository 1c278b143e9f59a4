"""Time and disk of a scan as a user meets it: compile, runs, figures, and the output folder.

Runs ``rgflow scan --no-figures`` (in a fresh numba cache with ``--cold``, so that the first
compile is timed as a new installation meets it) and then ``rgflow plot`` on its results, in
subprocesses, and reports

* wall seconds of the compile (the scan's own "kernels compiled in N s" line), of the runs
  (the rest of the scan) and of the figures;
* the size of the output folder and of its parts (``results.nc``, ``tasks/``, ``figures/``);
* as the same-run baseline, the bytes of the folder's information at double precision without
  padding (every finite number of ``results.nc``), and the ratio of the folder to it;
* whether the folder is within the target (50 MB for the default scan).

Usage: ``python benchmarks/bench_disk.py [--preset default|quick] [--cold] [--out DIR]``
(the default scan takes several minutes of both cores: run it with ``nice``).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import xarray as xr

TARGET_MB = 50.0


def folder_bytes(path: Path) -> int:
    """Bytes of every file under ``path``."""
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def information_bytes(results: Path) -> int:
    """Bytes of the finite numbers of a results file at double precision (the baseline)."""
    with xr.open_dataset(results, engine="h5netcdf") as ds:
        return int(sum(8 * np.count_nonzero(np.isfinite(v.values))
                       for v in ds.data_vars.values() if v.dtype.kind == "f"))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="default", choices=("default", "quick"))
    parser.add_argument("--cold", action="store_true", help="time the first compile too")
    parser.add_argument("--out", help="output folder (default: a temporary one, removed)")
    args = parser.parse_args()
    exe = str(Path(sys.executable).with_name("rgflow"))
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="rgflow-bench-disk-"))
    cache = tempfile.mkdtemp(prefix="rgflow-bench-cache-") if args.cold else None
    env = {**os.environ, **({"NUMBA_CACHE_DIR": cache} if cache else {})}
    try:
        begin = time.perf_counter()
        scan = subprocess.run([exe, "scan", "--preset", args.preset, "--out", str(out),
                               "--no-figures"], env=env, capture_output=True, text=True,
                              check=True)
        scan_wall = time.perf_counter() - begin
        compiled = re.search(r"kernels compiled in (\d+) s", scan.stdout)
        compile_s = float(compiled.group(1)) if compiled else 0.0
        begin = time.perf_counter()
        subprocess.run([exe, "plot", str(out / "results.nc")], env=env, capture_output=True,
                       check=True)
        figures_s = time.perf_counter() - begin
        parts = {name: folder_bytes(out / name) if (out / name).is_dir()
                 else (out / name).stat().st_size for name in ("results.nc", "tasks", "figures")}
        total = folder_bytes(out)
        baseline = information_bytes(out / "results.nc")
        mb = total / 1e6
        print(f"bench_disk: preset {args.preset}, {os.cpu_count()} cores, load average "
              f"{os.getloadavg()[0]:.1f}")
        print(f"  compile {compile_s:.0f} s{'' if args.cold else ' (cache warm)'}, runs "
              f"{scan_wall - compile_s:.0f} s, figures {figures_s:.0f} s")
        print("  folder " + f"{mb:.1f} MB = "
              + " + ".join(f"{k} {v / 1e6:.1f} MB" for k, v in parts.items())
              + f" ({len(list((out / 'figures').glob('*')))} figures)")
        print(f"  baseline (finite numbers of results.nc at 8 bytes): {baseline / 1e6:.1f} MB; "
              f"folder / baseline = {total / baseline:.2f}")
        if args.preset == "default":
            print(f"  target <= {TARGET_MB:g} MB: {'met' if mb <= TARGET_MB else 'NOT met'}")
    finally:
        if cache:
            shutil.rmtree(cache, ignore_errors=True)
        if not args.out:
            shutil.rmtree(out, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
