"""Exact order statistics of a few thousand values by radix select, compiled.

Two users: the statistics' reference points (median constraint, chart medians), elementwise
medians of a stride sample of about 4096 members (10 columns in d = 2, 39 in d = 3), and the
final selection inside the statistics' target bins (``observables.select_ranks``).  A radix
select on the order-preserving integer image of each double reads the values a few times and
sorts only the last few dozen survivors; numba's ``np.median`` (quickselect on a copy) costs
2.5x more here, a full sort of a target bin about 2x more, and both were visible parts of a
generation at N = 10^5.
"""

from __future__ import annotations

import numba
import numpy as np

from rgflow._numba import jit

DIGIT_BITS = 11
#: Survivors below which the select sorts rather than takes another digit.
SORT_BELOW = 64
_FLIP = np.int64(0x7FFFFFFFFFFFFFFF)


@jit(inline="always")
def order_key(bits):
    """Integer whose signed order is the order of the finite double with IEEE-754 pattern
    ``bits`` (-0.0 just below +0.0); an involution."""
    return bits if bits >= 0 else bits ^ _FLIP


@jit
def select_key(keys, rank, work):
    """Key of order statistic ``rank`` (0-based) of ``keys`` (int64), exact.

    Radix select from the top digit: each round histograms one digit of the survivors and
    keeps those in the digit that holds the rank.  ``work`` is scratch of the keys' size.
    """
    n = keys.shape[0]
    for i in range(n):
        # unsigned order as a shift of the signed one: flip the sign bit
        work[i] = keys[i] ^ np.int64(-0x8000000000000000)
    count = n
    shift = 64 - DIGIT_BITS
    hist = np.empty(1 << DIGIT_BITS, dtype=np.int64)
    mask = (1 << DIGIT_BITS) - 1
    while count > SORT_BELOW and shift > -DIGIT_BITS:
        s = max(shift, 0)
        hist[:] = 0
        for i in range(count):
            hist[(work[i] >> s) & mask] += 1  # arithmetic shift then mask: the digit
        below = 0
        digit = 0
        while below + hist[digit] <= rank:
            below += hist[digit]
            digit += 1
        kept = 0
        for i in range(count):
            w = work[i]
            work[kept] = w
            kept += ((w >> s) & mask) == digit
        rank -= below
        count = kept
        shift -= DIGIT_BITS
    survivors = np.empty(count, dtype=np.int64)
    for i in range(count):
        survivors[i] = work[i] ^ np.int64(-0x8000000000000000)
    survivors.sort()
    return survivors[rank]


@jit
def median_of(col, keys, work):
    """Median of a finite column (mean of the two middle values for an even length, as
    ``np.median``); ``keys`` and ``work`` are scratch of the column's size."""
    n = col.shape[0]
    bits = col.view(np.int64)
    for i in range(n):
        keys[i] = order_key(bits[i])
    lo_rank = (n - 1) // 2
    lo_key = select_key(keys, lo_rank, work)
    pair = np.empty(2, dtype=np.int64)
    values = pair.view(np.float64)
    pair[0] = order_key(lo_key)
    lo = values[0]
    if n % 2 == 1:
        return lo
    # upper middle: the lower one again if it is repeated past the middle, else the next key
    at_most = 0
    nxt = np.int64(0x7FFFFFFFFFFFFFFF)
    for i in range(n):
        k = keys[i]
        at_most += k <= lo_key
        if k > lo_key and k < nxt:
            nxt = k
    if at_most > lo_rank + 1:
        return lo
    pair[1] = order_key(nxt)
    return (lo + values[1]) / 2.0


@jit(parallel=True)
def column_medians(x):
    """Median of the finite entries of each column of ``(n, k)`` (as ``np.median`` of them;
    0 for a column with none), the columns in parallel.

    Chart coordinates are inf for every coordinate of a member whose chart is singular, so
    per-column filtering drops exactly those members."""
    n, k = x.shape
    out = np.empty(k)
    for j in numba.prange(k):
        col = np.empty(n)
        m = 0
        for i in range(n):
            v = x[i, j]
            col[m] = v
            m += np.isfinite(v)
        if m == 0:
            out[j] = 0.0
        else:
            out[j] = median_of(col[:m], np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64))
    return out
