"""Benchmark of the symbolic engine: d = 3 derivation (all normals, with the identity check)
and the d = 2 stability analysis (symbolic expansion, cycle and accumulated drifts).

Run: ``.venv/bin/python benchmarks/bench_symbolic.py``.  Targets: each below 60 s.
Every stage is timed in a fresh cache (the public functions are memoised).
"""

from __future__ import annotations

import time

from symbolic import derivation, fixed_points, stability


def bench_d3_derivation() -> float:
    """Derive all three d = 3 normals and verify the identity with the published form."""
    derivation.block_map.cache_clear()
    start = time.perf_counter()
    for normal in range(3):
        derivation.block_map(3, normal)
        assert derivation.verify_identity(3, normal)
        assert derivation.rank_check(3, normal, 2)
    return time.perf_counter() - start


def bench_d2_stability() -> float:
    """Full d = 2 stability analysis (both classes, symbolic base point and covariance)."""
    stability.expand_join.cache_clear()
    stability.standard_charts.cache_clear()
    start = time.perf_counter()
    charts = stability.standard_charts()
    for name in ("d2_fpa", "d2_pressureless"):
        stability.analyse_chart(charts[name])
    return time.perf_counter() - start


def bench_d3_stability() -> float:
    """The d = 3 representative points (not a target; reported for information)."""
    start = time.perf_counter()
    charts = stability.standard_charts()
    for name in ("d3_fpa", "d3_pressureless"):
        stability.analyse_chart(charts[name])
    return time.perf_counter() - start


def main() -> None:
    """Run the benchmarks and print their wall-clock times."""
    d3 = bench_d3_derivation()
    print(f"d=3 derivation + identity (3 normals): {d3:6.2f} s (target < 60 s)")
    d2 = bench_d2_stability()
    print(f"d=2 stability analysis:                {d2:6.2f} s (target < 60 s)")
    d3s = bench_d3_stability()
    print(f"d=3 stability at representative points: {d3s:6.2f} s")
    start = time.perf_counter()
    fixed_points.invariance_table.cache_clear()
    fixed_points.invariance_table()
    print(f"invariance identities (d=2,3):         {time.perf_counter() - start:6.2f} s")


if __name__ == "__main__":
    main()
