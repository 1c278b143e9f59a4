"""The refinement ladder of ``homogenize(tol=...)``: levels of refinement, the observed order
and Richardson extrapolation (:data:`REFINEMENT_RULE`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING, Final

import numpy as np

from rgflow import representation as rep

if TYPE_CHECKING:
    from rgflow.homogenize.result import Homogenized


#: Observed orders accepted for Richardson extrapolation (the owned stencil is first order
#: near a smooth limit; outside this range the convergence is not of a known order).
ORDER_RANGE: Final = (0.5, 4.0)
#: Two successive observed orders agree (the order is established) within this.
ORDER_AGREEMENT: Final = 0.5
REFINEMENT_RULE: Final = (
    "levels s = 1, 2, 4, ...: steps d_s = |P(s) - P(2s)| (projector distance); observed order "
    "p_s = log2(d_s / d_2s); the order is established when two successive p agree within "
    f"{ORDER_AGREEMENT:g} and lie in [{ORDER_RANGE[0]:g}, {ORDER_RANGE[1]:g}]; then the "
    "estimate is the Richardson correction d_last / (2^p - 1) and the result the extrapolated "
    "projector P(S) + (P(S) - P(S/2)) / (2^p - 1), projected onto its top eigenvectors (the "
    "effective constraint's count); else the estimate is the last step d_last and the result "
    "P(S) unextrapolated; stop when the estimate < tol (converged) or at max_factor (not "
    "converged); a change of the effective count between levels is not converging"
)


def refined_solve(solve: Callable[[int], Homogenized], tol: float,
                   max_factor: int) -> Homogenized:
    """The refinement ladder of ``homogenize(tol=...)`` (:data:`REFINEMENT_RULE`)."""
    levels = [solve(1)]
    steps: list[float] = []
    orders: list[float] = []
    factor = 1
    estimate, order = math.inf, math.nan
    result = levels[0]
    while factor < max_factor:
        factor *= 2
        levels.append(solve(factor))
        coarse, fine = levels[-2], levels[-1]
        if fine.n_effective != coarse.n_effective:
            steps.append(math.inf)
            estimate, result = math.inf, fine
            continue
        steps.append(float(np.linalg.norm(fine.projector - coarse.projector)))
        result, estimate, order = fine, steps[-1], math.nan
        if len(steps) >= 2 and steps[-1] > 0 and math.isfinite(steps[-2]):
            orders.append(math.log2(steps[-2] / steps[-1]) if steps[-1] > 0 else math.inf)
        if len(orders) >= 2:
            p1, p2 = orders[-2], orders[-1]
            if (ORDER_RANGE[0] <= p2 <= ORDER_RANGE[1] and abs(p1 - p2) <= ORDER_AGREEMENT):
                order = p2
                correction = (fine.projector - coarse.projector) / (2.0**order - 1.0)
                estimate = steps[-1] / (2.0**order - 1.0)
                result = extrapolated(fine, fine.projector + correction)
        if estimate < tol:
            break
    return replace(result, refinement=factor, order=order, converged=bool(estimate < tol),
                   refinement_steps=tuple(steps), _estimate=[float(estimate)],
                   tolerances={**result.tolerances, "tol": tol, "max_factor": max_factor})


def extrapolated(fine: Homogenized, projector: np.ndarray) -> Homogenized:
    """``fine`` with the constraint of the extrapolated (symmetric) ``projector``: its top
    ``n_effective`` eigenvectors, in the canonical gauge."""
    k = fine.n_effective
    if k == 0:
        return fine
    sym = 0.5 * (projector + projector.T)
    _vals, vecs = np.linalg.eigh(sym)
    rows = vecs[:, ::-1][:, :k].T
    p = None
    if k == fine.n_block:
        rows_c = rep.canonical_rows(rows[None])
        p = rep.rows_to_p(rows_c)[0]
        rows = rows_c[0]
    return replace(fine, rows=rows, p=p, projector=rows.T @ rows)
