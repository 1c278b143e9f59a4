"""Plain-numpy baselines shared by the benchmarks (same formulas as the compiled kernels)."""

from __future__ import annotations

import time

import numpy as np


def numpy_join(rows1: np.ndarray, rows2: np.ndarray, tangential: np.ndarray) -> np.ndarray:
    """Vectorised numpy version of the closed form, with the same choice of inverted block."""
    t1 = rows1 @ tangential
    t2 = rows2 @ tangential
    if rows1.shape[-1] == 3:
        out = t2[:, 0, :, None] * rows1 + t1[:, 0, :, None] * rows2
        return out / np.linalg.norm(out, axis=-1)[..., None]
    det1 = np.linalg.det(t1)
    det2 = np.linalg.det(t2)
    swap = np.abs(det2) > np.abs(det1)
    x = np.where(swap[:, None, None], rows2, rows1)
    y = np.where(swap[:, None, None], rows1, rows2)
    tx = np.where(swap[:, None, None], t2, t1)
    ty = np.where(swap[:, None, None], t1, t2)
    det_x = np.where(swap, det2, det1)
    adj_x = np.linalg.inv(tx) * det_x[:, None, None]
    out = det_x[:, None, None] * y + ty @ adj_x @ x
    qm, _ = np.linalg.qr(np.swapaxes(out, -1, -2))
    return np.swapaxes(qm, -1, -2)


def best_of(fn, repeats: int = 5, budget: float = 2.0) -> float:
    """Best wall time of at least ``repeats`` calls, repeating small ones until ``budget``
    seconds have passed (the machine is shared: the minimum is the signal)."""
    times: list[float] = []
    start = time.perf_counter()
    while len(times) < repeats or (time.perf_counter() - start < budget and len(times) < 200):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def best_of_interleaved(fn_a, fn_b, repeats: int = 3) -> tuple[float, float]:
    """Best wall times of ``fn_a`` and ``fn_b`` called alternately ``repeats`` times each, so
    that a change of the machine's load during the measurement affects both alike."""
    times_a: list[float] = []
    times_b: list[float] = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn_a()
        times_a.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        fn_b()
        times_b.append(time.perf_counter() - t0)
    return min(times_a), min(times_b)
