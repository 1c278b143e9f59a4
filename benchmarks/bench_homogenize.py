"""Time and memory of the direct solve (run by hand: ``make bench-homogenize``).

Each size runs in its own process (so that the peak resident set, ``resource.getrusage``, is the
size's own): a Gaussian field (``rgflow.homogenize.batch.draw_field``, seed 0), then
``rgflow.homogenize`` timed, then the baseline in the same process: a sparse LU
(``scipy.sparse.linalg.splu``, the same COLAMD ordering family) of the five-point (d = 2) or
seven-point (d = 3) periodic Laplacian of the same grid, shifted to be regular.  Figures are
reported as seconds and as ratios against that baseline; the growth exponent of time with the
number of cells is a least-squares fit of log t against log cells over the sizes measured
(d = 2 from L = 128 on, where the fixed costs no longer dominate).

Usage::

    python benchmarks/bench_homogenize.py            # d = 2 L = 64..512, d = 3 L = 4..16
    python benchmarks/bench_homogenize.py --big      # also d = 2 L = 1024
    python benchmarks/bench_homogenize.py --quick    # d = 2 L = 64, 128; d = 3 L = 4, 8
    python benchmarks/bench_homogenize.py --one 3 32 # one size, one JSON line
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import time

import numpy as np


def _laplacian(dim: int, side: int):
    import scipy.sparse as sp

    one = sp.diags([np.full(side, -2.0), np.ones(side - 1), np.ones(side - 1)], [0, -1, 1])
    one = sp.lil_matrix(one)
    one[0, side - 1] = one[side - 1, 0] = 1.0
    one = sp.csr_matrix(one)
    eye = sp.identity(side, format="csr")
    total = None
    for axis in range(dim):
        factors = [one if k == axis else eye for k in range(dim)]
        term = factors[0]
        for f in factors[1:]:
            term = sp.kron(term, f, format="csr")
        total = term if total is None else total + term
    return (total - 1e-3 * sp.identity(side**dim)).tocsc()


def measure(dim: int, side: int) -> dict:
    """One size: seconds of the solve and of the baseline, peak RSS, the count found."""
    import scipy.sparse.linalg as spla

    from rgflow.homogenize.batch import draw_field
    from rgflow.homogenize.solve import homogenize

    field = draw_field(dim, "gaussian", side, 0)
    homogenize(draw_field(dim, "gaussian", 4, 0))  # imports and first-call costs out of the way
    begin = time.perf_counter()
    result = homogenize(field)
    seconds = time.perf_counter() - begin
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    row = {
        "dim": dim,
        "side": side,
        "cells": side**dim,
        "seconds": seconds,
        "baseline_seconds": math.nan,
        "ratio": math.nan,
        "peak_rss_gib": peak / 2**30,
        "method": result.method,
        "n_effective": result.n_effective,
        "nullity": result.nullity,
        "residual": result.residual,
    }
    print(json.dumps(row), flush=True)  # kept if the baseline runs out of time
    matrix = _laplacian(dim, side)
    begin = time.perf_counter()
    spla.splu(matrix)
    baseline = time.perf_counter() - begin
    row.update(baseline_seconds=baseline, ratio=seconds / baseline)
    return row


def _run_one(dim: int, side: int, timeout: float) -> dict:
    cmd = [sys.executable, __file__, "--one", str(dim), str(side)]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
    except subprocess.TimeoutExpired as exc:
        text = exc.stdout.decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        if text.strip():  # the solve finished, the baseline did not
            row = json.loads(text.strip().splitlines()[-1])
            row["baseline_note"] = f"baseline over {timeout:.0f} s"
            return row
        return {"dim": dim, "side": side, "cells": side**dim, "error": f"over {timeout:.0f} s"}
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["?"])[-1]
        return {"dim": dim, "side": side, "cells": side**dim, "error": tail}
    return json.loads(done.stdout.strip().splitlines()[-1])


def growth_exponent(rows: list[dict]) -> float:
    ok = [r for r in rows if "seconds" in r]
    if len(ok) < 2:
        return math.nan
    x = np.log([r["cells"] for r in ok])
    y = np.log([r["seconds"] for r in ok])
    return float(np.polyfit(x, y, 1)[0])


def table(rows: list[dict]) -> str:
    head = (
        "| d | L | cells | direct solve (s) | splu of a Laplacian (s) | ratio | peak RSS (GiB) "
        "| n_eff | nullity |"
    )
    lines = [head, "|" + "---|" * 9]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['dim']} | {r['side']} | {r['cells']:,} | {r['error']} | | | | | |")
            continue
        lines.append(
            f"| {r['dim']} | {r['side']} | {r['cells']:,} | {r['seconds']:.2f} | "
            f"{r['baseline_seconds']:.3g} | {r['ratio']:.0f} | {r['peak_rss_gib']:.2f} | "
            f"{r['n_effective']} | {r['nullity']} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--one", nargs=2, type=int, metavar=("DIM", "L"))
    parser.add_argument("--big", action="store_true", help="also d = 2 L = 1024")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--timeout", type=float, default=900.0, help="seconds per size")
    args = parser.parse_args()
    if args.one:
        print(json.dumps(measure(*args.one)))
        return
    sizes2 = [64, 128] if args.quick else [64, 128, 256, 512] + ([1024] if args.big else [])
    sizes3 = [4, 8] if args.quick else [4, 8, 12, 16]
    rows = []
    for dim, sizes in ((2, sizes2), (3, sizes3)):
        for side in sizes:
            rows.append(_run_one(dim, side, args.timeout))
            print(json.dumps(rows[-1]), flush=True)
    print()
    print(table(rows))
    fit2 = growth_exponent([r for r in rows if r["dim"] == 2 and r["side"] >= 128])
    fit3 = growth_exponent([r for r in rows if r["dim"] == 3])
    print(f"\ngrowth exponent of time with cells: d = 2 (L >= 128) {fit2:.2f}, d = 3 {fit3:.2f}")
    big3 = [r for r in rows if r["dim"] == 3 and "seconds" in r]
    if big3 and math.isfinite(fit3):
        last = big3[-1]
        guess = last["seconds"] * (32**3 / last["cells"]) ** fit3
        print(
            f"d = 3 L = 32 extrapolated from L = {last['side']} with exponent {fit3:.2f}: "
            f"{guess:.0f} s (an extrapolation, not a measurement)"
        )


if __name__ == "__main__":
    main()
