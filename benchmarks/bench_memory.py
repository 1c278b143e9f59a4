"""Peak memory of the largest pool runs the engine is specified for (run by hand).

``python benchmarks/bench_memory.py DIM N`` runs two generations and prints the peak resident
set against the size of one population of canonical rows, measured in the same process.
"""

from __future__ import annotations

import resource
import sys
import time

import numpy as np

import rgflow as rg
from rgflow import representation as rep


def main() -> None:
    dim, n = int(sys.argv[1]), int(sys.argv[2])
    population = n * rep.n_constraints(dim) * rep.n_components(dim) * 8
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    t0 = time.perf_counter()
    res = rg.run_pool(dim, "gaussian", n, 2, seed=0, progress=False)
    elapsed = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(f"d = {dim}, N = {n:,}: {elapsed:.1f} s for 2 generations; peak RSS {peak / 2**30:.2f} "
          f"GiB (start {base / 2**30:.2f} GiB) = {(peak - base) / population:.1f} populations "
          f"of {population / 2**20:.0f} MiB; median chi {np.median(res.stats.chi.values):.3f}")


if __name__ == "__main__":
    main()
