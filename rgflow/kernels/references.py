"""Exact order statistics of a few thousand values, compiled.

Two users: the statistics' reference points (median constraint, chart medians), elementwise
medians of a stride sample of about 4096 members (10 columns in d = 2, 39 in d = 3), and the
final selection inside the statistics' target bins (``observables.select_ranks``).

* ``select_key``: radix select on the order-preserving integer image of each double; it reads
  the values a few times and sorts only the last few dozen survivors (numba's ``np.median``,
  quickselect on a copy, cost 2.5x more, a full sort of a target bin about 2x more).
* ``median_of``: bucket select on the values (equal slices of a range from a small stride
  sample, then of the survivors' range), then the order keys of the few survivors.  The radix
  select's top digits are sign and exponent, which do not split a column of concentrated
  values (a narrow ensemble's projector entries): it took up to six rounds there, and the
  medians were the largest single cost of a d = 3 generation at N = 32768 (28 %, one
  thread).  Both give the same order statistic.
"""

from __future__ import annotations

import math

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
#: Values of the stride sample whose order statistics bound the first round's buckets
#: (columns of at least ``RANGE_SAMPLE_FROM`` values): over ``[min, max]`` heavy tails (chart
#: coordinates) put most values into one bucket and cost extra rounds.
RANGE_SAMPLE = 128
RANGE_SAMPLE_FROM = 1024


@jit
def _bucket_round(vals, count, r_lo, r_hi, work, hist, lo, hi):
    """One round of the bucket select of order statistics ``r_lo <= r_hi`` of ``vals[:count]``
    with buckets over ``[lo, hi]`` (``lo < hi``): the values in the buckets from that of
    ``r_lo`` to that of ``r_hi`` are moved to the front of ``vals``.  Returns ``(kept, values
    below them)``; ``kept == count`` if the round narrowed nothing.

    Bucket 0 takes the values below ``lo``, the last bucket those above ``hi``, the others
    are equal slices of ``[lo, hi]``: ``1 + floor((v - lo) * scale)`` is monotone in ``v``
    (IEEE rounding is monotone), so every bucket holds a contiguous range of the order.  The
    bucket indices are computed once, in a loop that vectorises.
    """
    nb = min(max(count // BUCKET_FILL, 4), MEDIAN_BUCKETS)
    scale = (nb - 2) / (hi - lo)
    if not (scale > 0.0 and scale < np.inf):  # a span too wide or too narrow to slice
        return count, 0
    top = float(nb - 2)
    index = np.empty(count, dtype=np.int32)
    for i in range(count):
        v = vals[i]
        z = min(max((v - lo) * scale, -1.0), top)  # below lo: -1, i.e. bucket 0
        index[i] = np.int32(z + 1.0) if v <= hi else np.int32(nb - 1)
    hist[:nb] = 0
    for i in range(count):
        hist[index[i]] += 1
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
        bucket = index[i]
        work[kept] = vals[i]
        kept += (bucket >= first) & (bucket <= last)
    for i in range(kept):
        vals[i] = work[i]
    return kept, below_first


@jit
def _sample_bounds(vals, count, r_lo, r_hi):
    """Two values of a stride sample of ``vals[:count]`` that bracket its ranks ``r_lo ..
    r_hi`` with 3 standard errors of a sample rank (and 2 places) on either side."""
    step = count // RANGE_SAMPLE
    sample = np.empty(RANGE_SAMPLE)
    for j in range(RANGE_SAMPLE):
        sample[j] = vals[j * step]
    sample.sort()
    half = 3.0 * math.sqrt(0.25 * RANGE_SAMPLE) + 2.0
    first = max(np.int64(r_lo / (count - 1) * (RANGE_SAMPLE - 1) - half), 0)
    last = min(np.int64(r_hi / (count - 1) * (RANGE_SAMPLE - 1) + half) + 1, RANGE_SAMPLE - 1)
    return sample[first], sample[last]


@jit
def median_of(col, keys, work):
    """Median of a finite column (mean of the two middle values for an even length, as
    ``np.median``), exact; ``col`` is overwritten, ``keys`` and ``work`` are scratch of its
    size.

    Bucket select on the values: a first round over the range that a stride sample gives for
    the two middle ranks, then rounds over the survivors' ``[min, max]``, until a few dozen
    remain; they are ordered by their IEEE order keys (``-0.0`` below ``+0.0``, as the radix
    select ``select_key``, which is the fall-back when the buckets cannot narrow them).
    """
    n = col.shape[0]
    lo_rank = (n - 1) // 2
    hi_rank = lo_rank if n % 2 == 1 else lo_rank + 1
    hist = np.empty(MEDIAN_BUCKETS, dtype=np.int64)
    fwork = keys.view(np.float64)  # the key scratch holds the survivors during the rounds
    count = n
    sampled = n >= RANGE_SAMPLE_FROM
    while count > SORT_BELOW:
        if sampled:
            lo, hi = _sample_bounds(col, count, lo_rank, hi_rank)
        else:
            lo = col[0]
            hi = col[0]
            for i in range(1, count):
                lo = min(lo, col[i])
                hi = max(hi, col[i])
        if not hi > lo:
            if sampled:  # the sample saw one value: bound by the extremes instead
                sampled = False
                continue
            break  # every survivor has one value (e.g. zeros of either sign)
        kept, below = _bucket_round(col, count, lo_rank, hi_rank, fwork, hist, lo, hi)
        if kept == count and not sampled:
            break
        sampled = False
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
