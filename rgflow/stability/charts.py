"""Chart coordinates centred at a base constraint, and their moments along a pool run.

The chart is the one of :class:`symbolic.stability.CentredChart`: for base rows ``Q*`` and a
basis ``N`` of the orthogonal complement of their row space, a constraint ``Q`` has the
gauge-invariant coordinates ``xi(Q) = (Q Q*^+)^{-1} (Q N^+)`` (``c x (m - c)``, flattened
row-major), so that ``Q ~ Q* + xi N``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rgflow.errors import InputError
from rgflow.pool import run_pool


def chart_coordinates(rows: np.ndarray, base: np.ndarray, complement: np.ndarray) -> np.ndarray:
    """Flat chart coordinates ``(N, c (m - c))`` of Mandel rows ``(N, c, m)``.

    Parameters
    ----------
    rows : numpy.ndarray, shape (N, c, m)
        Constraints (any gauge).
    base : numpy.ndarray, shape (c, m)
        Rows of the base constraint ``Q*``.
    complement : numpy.ndarray, shape (m - c, m)
        Rows spanning the orthogonal complement of the row space of ``base``.

    Returns
    -------
    numpy.ndarray
        ``xi`` per member, flattened row-major (row ``r`` of ``Q``, direction ``k`` of ``N``).
    """
    rows = np.asarray(rows, dtype=float)
    base = np.asarray(base, dtype=float)
    complement = np.asarray(complement, dtype=float)
    if rows.ndim != 3 or rows.shape[1:] != base.shape:
        raise InputError(f"rows: expected shape (N, {base.shape[0]}, {base.shape[1]}), got "
                         f"{rows.shape}")
    if complement.shape != (base.shape[1] - base.shape[0], base.shape[1]):
        raise InputError(f"complement: expected shape ({base.shape[1] - base.shape[0]}, "
                         f"{base.shape[1]}), got {complement.shape}")
    if np.max(np.abs(complement @ base.T)) > 1e-10 * np.max(np.abs(base)):
        raise InputError("complement: rows must be orthogonal to the base rows")
    qp = base.T @ np.linalg.inv(base @ base.T)
    npl = complement.T @ np.linalg.inv(complement @ complement.T)
    xi = np.linalg.solve(rows @ qp, rows @ npl)
    return xi.reshape(rows.shape[0], -1)


def chart_moments(
    dim: int,
    ensemble: str,
    n: int,
    generations: int,
    *,
    seed: int,
    base: np.ndarray,
    complement: np.ndarray,
    schedule: str = "alternating",
    **ensemble_params: Any,
) -> tuple[np.ndarray, np.ndarray]:
    """Mean and covariance of the centred chart coordinates per generation of a pool run.

    Parameters
    ----------
    dim, ensemble, n, generations, seed, schedule, **ensemble_params
        As for :func:`rgflow.run_pool`.
    base, complement : numpy.ndarray
        The chart (see :func:`chart_coordinates`).

    Returns
    -------
    mean : numpy.ndarray, shape (generations + 1, k)
    cov : numpy.ndarray, shape (generations + 1, k, k)
        Sample mean and covariance of ``xi`` over the members of each generation.
    """
    means, covs = [], []

    def collect(_generation: int, rows: np.ndarray) -> None:
        xi = chart_coordinates(rows, base, complement)
        means.append(xi.mean(axis=0))
        covs.append(np.cov(xi, rowvar=False).reshape(xi.shape[1], xi.shape[1]))

    run_pool(dim, ensemble, n, generations, seed=seed, schedule=schedule,
                on_generation=collect, reuse_buffers=True, progress=False, **ensemble_params)
    return np.asarray(means), np.asarray(covs)
