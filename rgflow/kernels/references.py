"""Exact order statistics of a few thousand values, compiled.

Two users: the statistics' reference points (median constraint, chart medians), elementwise
medians of a stride sample of about 4096 members (10 columns in d = 2, 39 in d = 3), and the
final selection inside the statistics' target bins (``observables.select_ranks``).

* ``select_key``: radix select on the order-preserving integer image of each double; it reads
  the values a few times and sorts only the last few dozen survivors (numba's ``np.median``,
  quickselect on a copy, cost 2.5x more, a full sort of a target bin about 2x more).
* ``median_of``: bucket select on the values (equal slices of the survivors' range), then the
  order keys of the few survivors.  The radix select's top digits are sign and exponent, which
  do not split a column of concentrated values (a narrow ensemble's projector entries): it
  took up to six rounds there, and the medians were the largest single cost of a d = 3
  generation at N = 32768 (28 %, one thread).  Both give the same order statistic.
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


#: Buckets of one round of the median's bucket select: one per ``BUCKET_FILL`` values (a few
#: dozen survivors for a smooth distribution, fewer buckets to clear and scan), at most
#: ``MEDIAN_BUCKETS``.
MEDIAN_BUCKETS = 4096
BUCKET_FILL = 8


@jit
def _bucket_round(vals, count, r_lo, r_hi, work, hist):
    """One round of the bucket select of order statistics ``r_lo <= r_hi`` of ``vals[:count]``:
    the values in the buckets between those of the two ranks are moved to the front of
    ``vals``.  Returns ``(kept, values below them)``; ``kept == count`` if no round can
    narrow them (equal values, or a span that the buckets cannot resolve).

    Buckets are equal slices of ``[min, max]``: ``floor((v - min) * scale)`` is monotone in
    ``v`` (IEEE rounding is monotone), so a bucket holds a contiguous range of the order.
    """
    vmin = vals[0]
    vmax = vals[0]
    for i in range(1, count):
        v = vals[i]
        vmin = min(vmin, v)
        vmax = max(vmax, v)
    nb = min(max(count // BUCKET_FILL, 2), MEDIAN_BUCKETS)
    scale = (nb - 1) / (vmax - vmin) if vmax > vmin else 0.0
    if not (scale > 0.0 and scale < np.inf):  # one value, or a span too wide or too narrow
        return count, 0
    hist[:nb] = 0
    for i in range(count):
        hist[min(np.int64((vals[i] - vmin) * scale), nb - 1)] += 1
    below = 0
    b = 0
    while below + hist[b] <= r_lo:
        below += hist[b]
        b += 1
    first = b
    below_first = below
    while below + hist[b] <= r_hi:
        below += hist[b]
        b += 1
    last = b
    kept = 0
    for i in range(count):
        v = vals[i]
        bucket = min(np.int64((v - vmin) * scale), nb - 1)
        work[kept] = v
        kept += (bucket >= first) & (bucket <= last)
    for i in range(kept):
        vals[i] = work[i]
    return kept, below_first


@jit
def median_of(col, keys, work):
    """Median of a finite column (mean of the two middle values for an even length, as
    ``np.median``), exact; ``col`` is overwritten, ``keys`` and ``work`` are scratch of its
    size.

    Bucket select on the values (rounds of equal slices of the survivors' range narrow the
    two middle ranks to a few dozen values), then the survivors are ordered by their IEEE
    order keys (``-0.0`` below ``+0.0``, as the radix select of ``select_key``), which is
    also the fall-back when the buckets cannot narrow them.
    """
    n = col.shape[0]
    lo_rank = (n - 1) // 2
    hi_rank = lo_rank if n % 2 == 1 else lo_rank + 1
    hist = np.empty(MEDIAN_BUCKETS, dtype=np.int64)
    count = n
    while count > SORT_BELOW:
        # the key scratch holds the survivors' values during the rounds
        kept, below = _bucket_round(col, count, lo_rank, hi_rank, keys.view(np.float64), hist)
        if kept == count:
            break
        count = kept
        lo_rank -= below
        hi_rank -= below
    bits = col.view(np.int64)
    for i in range(count):
        keys[i] = order_key(bits[i])
    if count > SORT_BELOW:
        lo_key = select_key(keys[:count], lo_rank, work)
        hi_key = lo_key if hi_rank == lo_rank else select_key(keys[:count], hi_rank, work)
    else:
        head = keys[:count]
        head.sort()
        lo_key = head[lo_rank]
        hi_key = head[hi_rank]
    pair = np.empty(2, dtype=np.int64)
    values = pair.view(np.float64)
    pair[0] = order_key(lo_key)
    pair[1] = order_key(hi_key)
    if hi_key == lo_key:
        return values[0]
    return (values[0] + values[1]) / 2.0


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
