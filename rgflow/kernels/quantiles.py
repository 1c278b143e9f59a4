"""Exact order statistics of large non-negative arrays without a full sort.

Two parallel passes: (1) a histogram on the floating-point bit pattern (16 bins per octave over
the whole double range, so heavy tails and tiny values near a fixed point are resolved alike);
(2) the members of the few bins that hold the requested ranks are gathered and only those are
sorted.  Counts are integers, so the result does not depend on how the work is split.

Quantile convention ("nearest rank"): the ``p``-quantile of ``N`` values is the order statistic of
rank ``floor(p (N - 1) + 1/2)`` (0-based).  It commutes with monotone maps of the data.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from rgflow._numba import jit

# Bins are the top 16 bits of the IEEE-754 pattern (sign, 11 exponent bits, 4 mantissa bits):
# for non-negative doubles the integer pattern is monotone in the value, so this is a histogram
# with 16 bins per octave over the whole range, computed with one shift.  Inside a target bin
# the next 16 bits refine the selection.
BIN_SHIFT = np.int64(48)
SUB_SHIFT = np.int64(32)
N_BINS = 0x7FF1  # up to and including +inf (0x7FF0); NaN patterns are clamped into the last bin


@jit(inline="always")
def bin_of(bits):
    """Histogram bin of a non-negative double given its int64 bit pattern (monotone)."""
    b = bits >> BIN_SHIFT
    return b if b < N_BINS else N_BINS - 1


@jit(inline="always")
def nearest_rank(prob, n):
    k = int(math.floor(prob * (n - 1) + 0.5))
    return min(max(k, 0), n - 1)


@jit(parallel=True)
def chunk_histograms(bits, n_chunks):
    """Counts ``(n_chunks, K, N_BINS)`` of each row of ``bits`` ``(K, N)`` per chunk."""
    k_q, n = bits.shape
    hist = np.zeros((n_chunks, k_q, N_BINS), dtype=np.int64)
    for c in numba.prange(n_chunks):
        lo = c * n // n_chunks
        hi = (c + 1) * n // n_chunks
        for q in range(k_q):
            for i in range(lo, hi):
                hist[c, q, bin_of(bits[q, i])] += 1
    return hist


@jit(parallel=True)
def _gather(values, bits, slot_of_bin, slot_start, chunk_slot_offset, n_chunks, buffer):
    k_q, n = values.shape
    for c in numba.prange(n_chunks):
        lo = c * n // n_chunks
        hi = (c + 1) * n // n_chunks
        fill = chunk_slot_offset[c].copy()
        for q in range(k_q):
            for i in range(lo, hi):
                s = slot_of_bin[q, bin_of(bits[q, i])]
                if s >= 0:
                    buffer[slot_start[s] + fill[s]] = values[q, i]
                    fill[s] += 1


@jit
def _plan(hist, probs):
    """Target bins for each (quantity, probability) and the within-bin offsets."""
    n_chunks, k_q, n_bins = hist.shape
    total = hist.sum(axis=0)  # (K, N_BINS)
    n = total[0].sum()
    n_p = probs.shape[0]
    target_bin = np.empty((k_q, n_p), dtype=np.int64)
    target_off = np.empty((k_q, n_p), dtype=np.int64)
    for q in range(k_q):
        cum = 0
        b = 0
        for j in range(n_p):  # probs ascending
            k = nearest_rank(probs[j], n)
            while cum + total[q, b] <= k:
                cum += total[q, b]
                b += 1
            target_bin[q, j] = b
            target_off[q, j] = k - cum
    return total, target_bin, target_off


@jit
def _select_in_bin(seg, offset):
    """Order statistic ``offset`` of one bin: refine on the next 16 bits, then sort the sub-bin."""
    if seg.shape[0] <= 256:
        return np.sort(seg)[offset]
    sub_bits = seg.view(np.int64)
    counts = np.zeros(65536, dtype=np.int64)
    for i in range(seg.shape[0]):
        counts[(sub_bits[i] >> SUB_SHIFT) & 0xFFFF] += 1
    cum = 0
    sub = 0
    while cum + counts[sub] <= offset:
        cum += counts[sub]
        sub += 1
    picked = np.empty(counts[sub])
    k = 0
    for i in range(seg.shape[0]):
        if ((sub_bits[i] >> SUB_SHIFT) & 0xFFFF) == sub:
            picked[k] = seg[i]
            k += 1
    if picked.min() == picked.max():  # e.g. exact zeros on an invariant set
        return picked[0]
    picked.sort()
    return picked[offset - cum]


@jit
def _select(values, bits, probs, n_chunks):
    return select_with_histogram(values, bits, chunk_histograms(bits, n_chunks), probs)


@jit
def select_with_histogram(values, bits, hist, probs):
    """Quantiles ``(K, P)`` given per-chunk histograms ``hist`` ``(n_chunks, K, N_BINS)`` that
    were filled over the chunk bounds ``[c N // n_chunks, (c + 1) N // n_chunks)``."""
    k_q, n = values.shape
    n_chunks = hist.shape[0]
    total, target_bin, target_off = _plan(hist, probs)
    slot_of_bin = -np.ones((k_q, N_BINS), dtype=np.int64)
    n_p = probs.shape[0]
    n_slots = 0
    for q in range(k_q):
        for j in range(n_p):
            b = target_bin[q, j]
            if slot_of_bin[q, b] < 0:
                slot_of_bin[q, b] = n_slots
                n_slots += 1
    slot_q = np.empty(n_slots, dtype=np.int64)
    slot_b = np.empty(n_slots, dtype=np.int64)
    for q in range(k_q):
        for b in range(N_BINS):
            s = slot_of_bin[q, b]
            if s >= 0:
                slot_q[s] = q
                slot_b[s] = b
    slot_start = np.zeros(n_slots + 1, dtype=np.int64)
    for s in range(n_slots):
        slot_start[s + 1] = slot_start[s] + total[slot_q[s], slot_b[s]]
    chunk_slot_offset = np.zeros((n_chunks, n_slots), dtype=np.int64)
    for s in range(n_slots):
        acc = 0
        for c in range(n_chunks):
            chunk_slot_offset[c, s] = acc
            acc += hist[c, slot_q[s], slot_b[s]]
    buffer = np.empty(slot_start[n_slots])
    _gather(values, bits, slot_of_bin, slot_start, chunk_slot_offset, n_chunks, buffer)
    out = np.empty((k_q, n_p))
    for s in range(n_slots):
        seg = buffer[slot_start[s] : slot_start[s + 1]]
        q = slot_q[s]
        constant = seg.min() == seg.max()  # e.g. exact zeros on an invariant set
        for j in range(n_p):
            if target_bin[q, j] == slot_b[s]:
                out[q, j] = seg[0] if constant else _select_in_bin(seg, target_off[q, j])
    return out


def quantiles(values: np.ndarray, probs: np.ndarray, n_chunks: int | None = None) -> np.ndarray:
    """Nearest-rank quantiles ``(K, P)`` of each row of non-negative ``values`` ``(K, N)``.

    ``probs`` must be ascending in ``[0, 1]``.  NaN counts as ``+inf`` (callers check for NaN).
    """
    vals = np.ascontiguousarray(np.atleast_2d(values), dtype=np.float64)
    if vals.size and vals.min() < 0:
        raise ValueError("values: must be non-negative")
    p = np.ascontiguousarray(probs, dtype=np.float64)
    if vals.shape[1] == 0:
        raise ValueError("values: need at least one member")
    if np.any(np.diff(p) < 0) or p.min() < 0 or p.max() > 1:
        raise ValueError("probs: must be ascending within [0, 1]")
    chunks = n_chunks or max(1, min(64, numba.get_num_threads() * 2))
    return _select(vals, vals.view(np.int64), p, chunks)
