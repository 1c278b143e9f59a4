"""Exact order statistics of large non-negative arrays without a full sort.

The machinery of the per-generation statistics (``rgflow.kernels.statistics``) applied to
arbitrary values: the keys are the IEEE-754 bit patterns (monotone for non-negative doubles);
pass 1 histograms them in the 8-bins-per-octave window, pass 2 collects the members of the bins
that hold the requested ranks, and only those are selected.  Counts are integers, so the result
does not depend on how the work is split.

Quantile convention ("nearest rank"): the ``p``-quantile of ``N`` values is the order statistic of
rank ``floor(p (N - 1) + 1/2)`` (0-based).  It commutes with monotone maps of the data.
"""

from __future__ import annotations

import numba
import numpy as np

from rgflow.kernels.statistics import (
    COARSE_SHIFT,
    KEY_SHIFT,
    WINDOW_BINS,
    chunk_bases,
    plan_targets,
    select_ranks,
    target_flags,
    value_pass,
)

#: Window of the histogram: values in [2^-64, 2^64) get their own bins, the rest the edge bins.
VALUE_BIN_OFFSET = 0x3FF0 - 1024


def quantiles(values: np.ndarray, probs: np.ndarray, n_chunks: int | None = None) -> np.ndarray:
    """Nearest-rank quantiles ``(K, P)`` of each row of non-negative ``values`` ``(K, N)``.

    ``probs`` must be ascending in ``[0, 1]``.  NaN sorts above ``+inf`` (callers check for
    NaN).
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
    k_q, n = vals.shape
    bits = vals.view(np.int64)
    binning = np.empty((k_q, 2), dtype=np.int64)
    binning[:, 0] = VALUE_BIN_OFFSET << KEY_SHIFT
    binning[:, 1] = COARSE_SHIFT
    ranks = np.repeat(
        np.clip(np.floor(p * (n - 1) + 0.5).astype(np.int64), 0, n - 1)[None, :], k_q, axis=0
    )
    hist = np.empty((chunks, k_q, WINDOW_BINS), dtype=np.int32)
    cand = np.empty((k_q, n + chunks), dtype=np.int64)
    pos = np.empty((chunks, k_q), dtype=np.int64)
    value_pass(bits, binning, np.zeros((k_q, WINDOW_BINS), np.uint8), hist, cand, pos)
    flags = target_flags(hist, ranks)
    value_pass(bits, binning, flags, hist, cand, pos)
    total, target_bin, target_off, _ = plan_targets(hist, flags, ranks)
    keys = select_ranks(
        hist, cand, pos, chunk_bases(n, chunks), binning, total, target_bin, target_off
    )
    return keys.view(np.float64)
