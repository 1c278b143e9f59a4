"""Sort keys, windowed histograms, candidate lists and exact selection: the compiled half of
the per-generation statistics (``rgflow.statistics``), separate from the physics observables
(``rgflow.kernels.observables``) whose order statistics they find.

Each member gets ``N_KEYS`` int64 keys whose integer order is the order of an observable:

====  =======================================================================================
key   observable (all non-negative)
====  =======================================================================================
0     ``chi`` two-sided: ``bits(chi)`` if ``chi < 1/2`` else ``2 bits(1/2) - bits(1 - chi)``,
      with ``1 - chi`` computed without cancellation; one key orders both ``chi`` and
      ``1 - chi`` (reversed) at full relative precision near either invariant set
1     projector distance to the population's median constraint, two-sided like key 0 in
      ``t = d^2 / (2c) = |Q (I - P_med)|^2 / c`` and ``1 - t = |Q P_med|^2 / c`` (both sums of
      squares, so ``d`` is accurate near the median and near the farthest constraints)
2     squared distance ``|X - X_med|^2`` in the chart of the own normal (inf if ``Q_tt``
      is singular)
3     the same in the chart of the next normal
====  =======================================================================================

(``bits`` is the IEEE-754 pattern read as an integer: monotone for non-negative doubles.)
Quantiles are order statistics, so those of the distances are the square roots of those of
the keys, exactly.

A pass over the members (fused into the join, or over stored rows) adds every key to a
histogram of ``WINDOW_BINS`` bins per key and appends the keys that fall into *flagged* bins
(the bins a sample predicts to hold the requested ranks) to a candidate list.  A key's bin is
``(key - base) >> shift``, clamped to the window (keys outside go to the edge bins), with a
``binning`` row ``(base, shift)`` per key: ``COARSE_BINNING`` is 8 bins per octave over 128
octaves; ``plan_bins`` fits the window to the span of a sample's brackets, so that the flagged
bins hold little more than the brackets (bins as fine as a few members where the values are
concentrated).  Counts are integers and the candidates are selected exactly afterwards, so
results do not depend on the work split.  Work is split into ``N_STAT_CHUNKS`` fixed chunks,
each with its own histogram and list.

The passes over stored rows (``keys_pass_d2``, ``keys_pass_d3``) compute the observables tile by
tile (``kernels.observables``) and key them; ``kernels.pool.pool_step_stats_d2`` fuses the same
per-tile work into the join; ``value_pass`` keys given values (``kernels.quantiles``).
"""

from __future__ import annotations

import numba
import numpy as np

from rgflow._numba import jit
from rgflow.kernels.observables import N_VALUES, TILE, observables_tile_d2, observables_tile_d3
from rgflow.kernels.references import SORT_BELOW, select_key

N_KEYS = 4
N_STAT_CHUNKS = 8
WINDOW_BINS = 1024  # int32 counts of 4 keys: 16 kB per chunk, L1-resident
KEY_SHIFT = 48
HALF_BITS = np.int64(0x3FE0000000000000)  # bits(0.5)
TWO_HALF_BITS = np.int64(2 * 0x3FE0000000000000)
#: First histogram bin (key >> 48) of each key's window: two-sided keys down to 2^-65 on
#: either side of 1/2; squared chart distances in [2^-64, 2^64).
KEY_BIN_OFFSET = np.array([0x3FE0 - 1024, 0x3FE0 - 1024, 0x3FF0 - 1024, 0x3FF0 - 1024])
#: Shift of the fixed window: 8 bins per octave, 128 octaves from ``KEY_BIN_OFFSET``.
COARSE_SHIFT = KEY_SHIFT + 1
#: ``(base, shift)`` per key of the fixed window.
COARSE_BINNING = np.stack(
    [KEY_BIN_OFFSET << KEY_SHIFT, np.full(N_KEYS, COARSE_SHIFT, dtype=np.int64)], axis=1
)


# ------------------------------------------------------------------------------ keys
@jit(inline="always")
def key_bin(key, base, shift):
    """Window bin of a key (edge bins collect everything outside the window)."""
    b = (key - base) >> shift
    return min(max(b, 0), WINDOW_BINS - 1)


@jit(inline="always")
def keys_of_tile(vals, keys, count):
    """Keys ``(N_KEYS, TILE)`` of the observable values ``(N_VALUES, TILE)`` of one tile."""
    bits = vals.view(np.int64)
    for q in range(2):
        for t in range(count):
            two_sided = TWO_HALF_BITS - bits[2 * q + 1, t]
            keys[q, t] = bits[2 * q, t] if vals[2 * q, t] < 0.5 else two_sided
    for q in range(2, N_KEYS):
        for t in range(count):
            keys[q, t] = bits[q + 2, t]


@jit(inline="always")
def accumulate_tile(keys, count, binning, flags, hist_c, cand, base, pos_c):
    """Histogram the keys ``(K, TILE)`` of one tile and append those in flagged bins to the
    candidates.

    The flagged keys are first compacted in place in the (L1-resident) key tile, branch-free,
    then copied out: per-member stores into the large candidate array cost several times more.
    """
    for q in range(keys.shape[0]):
        lowest = binning[q, 0]
        shift = binning[q, 1]
        p = 0
        for t in range(count):
            k = keys[q, t]
            b = key_bin(k, lowest, shift)
            hist_c[q, b] += 1
            keys[q, p] = k
            p += flags[q, b]
        first = base + pos_c[q]
        for i in range(p):
            cand[q, first + i] = keys[q, i]
        pos_c[q] += p


# ------------------------------------------------------------------------------ passes
@jit(inline="always")
def begin_stat_chunk(c, n, n_chunks, hist, pos):
    """Members ``lo .. hi - 1`` of statistics chunk ``c``; its histogram and candidate count
    reset."""
    hist[c] = 0
    pos[c] = 0
    return c * n // n_chunks, (c + 1) * n // n_chunks


@jit(inline="always")
def chunk_workspace(n_keys_tile=N_KEYS):
    """Value and key tiles of one chunk."""
    return np.empty((N_VALUES, TILE)), np.empty((n_keys_tile, TILE), dtype=np.int64)


@jit(parallel=True)
def keys_pass_d2(rows, median_row, charts, refs, binning, flags, hist, cand, pos, hyperbolic):
    """Statistics pass over stored d = 2 rows ``(N, 3)``: histograms ``hist`` ``(C, K, W)``,
    flagged candidates in ``cand`` ``(K, N + C)`` (chunk ``c`` from ``c N // C + c``), their
    counts ``pos`` ``(C, K)``, and hyperbolic counts ``(C,)``."""
    n = rows.shape[0]
    for c in numba.prange(N_STAT_CHUNKS):
        lo, hi = begin_stat_chunk(c, n, N_STAT_CHUNKS, hist, pos)
        hyper = 0
        tile = np.empty((3, TILE))
        vals, keys = chunk_workspace()
        for start in range(lo, hi, TILE):
            count = min(TILE, hi - start)
            for t in range(count):
                for r in range(3):
                    tile[r, t] = rows[start + t, r]
            hyper += observables_tile_d2(tile, count, median_row, charts, refs, vals)
            keys_of_tile(vals, keys, count)
            accumulate_tile(keys, count, binning, flags, hist[c], cand, lo + c, pos[c])
        hyperbolic[c] = hyper


@jit(parallel=True)
def keys_pass_d3(
    rows, tangentials, complements, columns, refs, median_basis, binning, flags, hist, cand, pos
):
    """Statistics pass over stored d = 3 rows ``(N, 3, 6)`` (see ``keys_pass_d2``)."""
    n = rows.shape[0]
    for c in numba.prange(N_STAT_CHUNKS):
        lo, hi = begin_stat_chunk(c, n, N_STAT_CHUNKS, hist, pos)
        vals, keys = chunk_workspace()
        for start in range(lo, hi, TILE):
            count = min(TILE, hi - start)
            observables_tile_d3(
                rows, start, count, tangentials, complements, columns, refs, median_basis, vals
            )
            keys_of_tile(vals, keys, count)
            accumulate_tile(keys, count, binning, flags, hist[c], cand, lo + c, pos[c])


@jit(parallel=True)
def value_pass(bits, binning, flags, hist, cand, pos):
    """Statistics pass over given keys ``bits`` ``(K, N)`` (e.g. the bit patterns of
    non-negative doubles), split into ``hist.shape[0]`` chunks (see ``keys_pass_d2``)."""
    n_keys, n = bits.shape
    n_chunks = hist.shape[0]
    for c in numba.prange(n_chunks):
        lo, hi = begin_stat_chunk(c, n, n_chunks, hist, pos)
        keys = np.empty((n_keys, TILE), dtype=np.int64)
        for start in range(lo, hi, TILE):
            count = min(TILE, hi - start)
            for q in range(n_keys):
                for t in range(count):
                    keys[q, t] = bits[q, start + t]
            accumulate_tile(keys, count, binning, flags, hist[c], cand, lo + c, pos[c])


@jit(parallel=True)
def gather_stride(rows, stride, out):
    """``out[i] = rows[i * stride]``: a stride subsample ``(S, c, m)`` copied into a reused
    buffer, members in parallel (numpy's strided copy runs on one core)."""
    s, c, m = out.shape
    for i in numba.prange(s):
        j = i * stride
        for a in range(c):
            for r in range(m):
                out[i, a, r] = rows[j, a, r]


def chunk_bases(n: int, n_chunks: int) -> np.ndarray:
    """First candidate slot of each chunk: chunk ``c`` starts at ``c N // C + c``."""
    return np.array([c * n // n_chunks + c for c in range(n_chunks)], dtype=np.int64)


def all_keys(cand: np.ndarray, pos: np.ndarray, n: int) -> np.ndarray:
    """Keys ``(K, N)`` in member order from a pass with every bin flagged."""
    if not np.all(pos.sum(axis=0) == n):
        raise ValueError("all_keys: the pass did not collect every member")
    bases = chunk_bases(n, pos.shape[0])
    return np.concatenate(
        [cand[:, b : b + p] for b, p in zip(bases, pos[:, 0], strict=True)], axis=1
    )


def target_flags(hist: np.ndarray, ranks: np.ndarray) -> np.ndarray:
    """Flags ``(K, WINDOW_BINS)`` of exactly the bins that hold the ranks ``(K, R)``."""
    flags = np.zeros((hist.shape[1], hist.shape[2]), dtype=np.uint8)
    _, target_bin, _, _ = plan_targets(hist, flags, ranks)
    for q in range(flags.shape[0]):
        flags[q, target_bin[q]] = 1
    return flags


# ------------------------------------------------------------------------------ selection
@jit
def plan_bins(sample_keys, lo, hi, extend_edges):
    """Binning ``(K, 2)`` and flagged bins ``(K, WINDOW_BINS)`` for sample brackets: the sample's
    order statistics of ranks ``lo .. hi`` ``(K, R)``.

    Each key's window spans the sample's keys from its lowest bracket's start to its highest
    bracket's end in bins as fine as that allows (integer shifts of the key); the flags are the
    bins holding each bracket's sample members, found from the sample's histogram.  With
    ``extend_edges`` a bracket that reaches the sample's minimum (maximum) extends to the
    window's edge, where everything beyond lands.
    """
    n_keys, s = sample_keys.shape
    binning = np.empty((n_keys, 2), dtype=np.int64)
    flags = np.zeros((n_keys, WINDOW_BINS), dtype=np.uint8)
    cum = np.zeros(WINDOW_BINS + 1, dtype=np.int64)
    work = np.empty(s, dtype=np.int64)
    for q in range(n_keys):
        first_key = select_key(sample_keys[q], lo[q].min(), work)
        last_key = select_key(sample_keys[q], hi[q].max(), work)
        span = last_key - first_key  # keys are non-negative: no overflow
        shift = 0
        while (span >> shift) >= WINDOW_BINS - 3:
            shift += 1
        # the first bracket starts in bin 1 (bin 0 collects everything below)
        lowest = max(first_key - (np.int64(1) << shift), 0)
        binning[q, 0] = lowest
        binning[q, 1] = shift
        cum[:] = 0
        for i in range(s):
            cum[key_bin(sample_keys[q, i], lowest, shift) + 1] += 1
        for b in range(WINDOW_BINS):
            cum[b + 1] += cum[b]
        for j in range(lo.shape[1]):
            first = 0
            while cum[first + 1] <= lo[q, j]:
                first += 1
            last = first
            while cum[last + 1] <= hi[q, j]:
                last += 1
            if extend_edges and lo[q, j] == 0:
                first = 0
            if extend_edges and hi[q, j] == s - 1:
                last = WINDOW_BINS - 1
            flags[q, first : last + 1] = 1
    return binning, flags


@jit
def plan_targets(hist, flags, ranks):
    """Bins and in-bin offsets of the requested ranks ``(K, R)`` (ascending per key).

    Returns ``(total, target_bin, target_offset, all_flagged)``; ``all_flagged`` is False when
    some requested rank lies in a bin whose members were not collected.
    """
    n_chunks, n_keys, n_bins = hist.shape
    total = np.zeros((n_keys, n_bins), dtype=np.int64)
    for c in range(n_chunks):
        for q in range(n_keys):
            for b in range(n_bins):
                total[q, b] += hist[c, q, b]
    n_ranks = ranks.shape[1]
    target_bin = np.empty((n_keys, n_ranks), dtype=np.int64)
    target_off = np.empty((n_keys, n_ranks), dtype=np.int64)
    all_flagged = True
    for q in range(n_keys):
        cum = 0
        b = 0
        for j in range(n_ranks):
            k = ranks[q, j]
            while cum + total[q, b] <= k:
                cum += total[q, b]
                b += 1
            target_bin[q, j] = b
            target_off[q, j] = k - cum
            if flags[q, b] == 0:
                all_flagged = False
    return total, target_bin, target_off, all_flagged


@jit(parallel=True)
def _gather_slots(cand, pos, chunk_base, binning, slot_of_bin, slot_start, chunk_offset, buf):
    n_chunks, n_keys = pos.shape
    for c in numba.prange(n_chunks):
        fill = chunk_offset[c].copy()
        for q in range(n_keys):
            lowest = binning[q, 0]
            shift = binning[q, 1]
            base = chunk_base[c]
            for i in range(pos[c, q]):
                k = cand[q, base + i]
                s = slot_of_bin[q, key_bin(k, lowest, shift)]
                if s >= 0:
                    buf[slot_start[s] + fill[s]] = k
                    fill[s] += 1


@jit
def _select_in_slot(seg, offsets, out):
    """Order statistics ``offsets`` (ascending) of one bin's keys ``seg``.

    Small bins are sorted; larger ones get a radix select per distinct offset (a few passes
    over the bin instead of a sort's ``log n``: target bins hold up to a few thousand keys).
    """
    lo_key = seg.min()
    if lo_key == seg.max():  # e.g. exact zeros on an invariant set
        out[:] = lo_key
        return
    if seg.shape[0] <= SORT_BELOW:
        seg.sort()
        for j in range(offsets.shape[0]):
            out[j] = seg[offsets[j]]
        return
    work = np.empty(seg.shape[0], dtype=np.int64)
    for j in range(offsets.shape[0]):
        if j > 0 and offsets[j] == offsets[j - 1]:
            out[j] = out[j - 1]
        else:
            out[j] = select_key(seg, offsets[j], work)


@jit(parallel=True)
def _select_slots(buf, slot_start, slot_q, slot_b, target_bin, target_off, out):
    n_slots = slot_q.shape[0]
    n_ranks = target_bin.shape[1]
    for s in numba.prange(n_slots):
        q = slot_q[s]
        b = slot_b[s]
        m = 0
        for j in range(n_ranks):
            m += target_bin[q, j] == b
        offsets = np.empty(m, dtype=np.int64)
        which = np.empty(m, dtype=np.int64)
        m = 0
        for j in range(n_ranks):
            if target_bin[q, j] == b:
                offsets[m] = target_off[q, j]
                which[m] = j
                m += 1
        got = np.empty(m, dtype=np.int64)
        seg = buf[slot_start[s] : slot_start[s + 1]]
        _select_in_slot(seg, offsets, got)
        for i in range(m):
            out[q, which[i]] = got[i]


@jit
def select_ranks(hist, cand, pos, chunk_base, binning, total, target_bin, target_off):
    """Keys ``(K, R)`` at the planned ranks, from the candidates of the target bins (exact)."""
    n_chunks, n_keys, n_bins = hist.shape
    n_ranks = target_bin.shape[1]
    slot_of_bin = -np.ones((n_keys, n_bins), dtype=np.int64)
    n_slots = 0
    for q in range(n_keys):
        for j in range(n_ranks):
            b = target_bin[q, j]
            if slot_of_bin[q, b] < 0:
                slot_of_bin[q, b] = n_slots
                n_slots += 1
    slot_q = np.empty(n_slots, dtype=np.int64)
    slot_b = np.empty(n_slots, dtype=np.int64)
    for q in range(n_keys):
        for j in range(n_ranks):
            s = slot_of_bin[q, target_bin[q, j]]
            slot_q[s] = q
            slot_b[s] = target_bin[q, j]
    slot_start = np.zeros(n_slots + 1, dtype=np.int64)
    for s in range(n_slots):
        slot_start[s + 1] = slot_start[s] + total[slot_q[s], slot_b[s]]
    chunk_offset = np.zeros((n_chunks, n_slots), dtype=np.int64)
    for s in range(n_slots):
        acc = 0
        for c in range(n_chunks):
            chunk_offset[c, s] = acc
            acc += hist[c, slot_q[s], slot_b[s]]
    buf = np.empty(slot_start[n_slots], dtype=np.int64)
    _gather_slots(cand, pos, chunk_base, binning, slot_of_bin, slot_start, chunk_offset, buf)
    out = np.empty((n_keys, n_ranks), dtype=np.int64)
    _select_slots(buf, slot_start, slot_q, slot_b, target_bin, target_off, out)
    return out
