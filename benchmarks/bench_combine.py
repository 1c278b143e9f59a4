"""Benchmark: the compiled block map against a plain-numpy vectorised version of the same formula.

Run by hand (``make bench`` or ``python benchmarks/bench_combine.py [--n N]``).  Both routes work on
the same canonical Mandel rows, so the ratio measures the kernel, not the conversions; the
end-to-end ``rgflow.combine`` on full ``p`` arrays is reported too.  Figures are ratios against
the numpy baseline measured in the same run (the machine is shared and noisy); best of 3.
``combine`` on full ``p`` arrays is compared with the time of its memory traffic, numpy's
``np.add(p1, p2)`` into a fresh array (read two ``p`` arrays, write one), measured in the same
run (the two called alternately, best of 3 each); target: at most 2x.
"""

from __future__ import annotations

import argparse
import platform

import numba
import numpy as np
from _numpy_reference import best_of, best_of_interleaved, numpy_join

import rgflow as rg
from rgflow import blockmap as bm
from rgflow import representation as rep


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--n", type=int, default=1_000_000, help="pairs per dimension")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(
        f"machine: {platform.node()} ({platform.machine()}), numba threads "
        f"{numba.get_num_threads()}, N = {args.n:,} pairs"
    )
    for dim in (2, 3):
        c, m = rep.n_constraints(dim), rep.n_components(dim)
        q = rng.normal(size=(2, args.n, c, dim, dim))
        q = q + np.swapaxes(q, -1, -2)
        rows1 = rep.canonical_rows(rep.to_mandel(q[0]))
        rows2 = rep.canonical_rows(rep.to_mandel(q[1]))
        tang = bm.tangential_basis(0, dim)
        bm.combine_rows(rows1[:10], rows2[:10], 0, dim)  # compile
        t_kernel = best_of(lambda r1=rows1, r2=rows2, d=dim: bm.combine_rows(r1, r2, 0, d))
        t_numpy = best_of(lambda r1=rows1, r2=rows2, t=tang: numpy_join(r1, r2, t))
        p1, p2 = rep.rows_to_p(rows1), rep.rows_to_p(rows2)
        rg.combine(p1[:10], p2[:10], 0)  # compile
        # memory traffic of combine: read two p arrays, write one (a fresh array, as combine
        # returns), timed as numpy's streaming add in the same run, alternating with combine
        t_full, t_stream = best_of_interleaved(
            lambda a=p1, b=p2: rg.combine(a, b, 0), lambda a=p1, b=p2: np.add(a, b), repeats=3
        )
        t_rows = best_of(lambda r1=rows1, r2=rows2, d=dim: rg.combine_rows(r1, r2, 0, d))
        ours, _ = bm.combine_rows(rows1, rows2, 0, dim)
        check = np.max(
            np.abs(
                rep.projector_from_rows(ours[:1000])
                - rep.projector_from_rows(numpy_join(rows1[:1000], rows2[:1000], tang))
            )
        )
        print(
            f"d = {dim} (c = {c}, m = {m}): kernel {t_kernel * 1e3:8.1f} ms, numpy "
            f"{t_numpy * 1e3:8.1f} ms, speed-up x{t_numpy / t_kernel:6.1f}  "
            f"[target >= 10]; end-to-end combine on p arrays {t_full * 1e3:8.1f} ms, "
            f"stream (read 2, write 1 p array) {t_stream * 1e3:8.1f} ms, ratio "
            f"{t_full / t_stream:5.2f} [target <= 2]; combine_rows {t_rows * 1e3:7.1f} ms; "
            f"max |dP| vs numpy {check:.1e}"
        )


if __name__ == "__main__":
    main()
