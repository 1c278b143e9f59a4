"""The result of the direct solve: :class:`Homogenized`, the effective constraint with the
diagnostics that decide it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Final

import numpy as np

from rgflow import representation as rep
from rgflow.homogenize.fields import refine_field

#: Floor of the dropped singular value in :attr:`Homogenized.rank_gap` (no division by zero).
RANK_GAP_FLOOR: Final = 1e-300
#: Error of a first-order scheme in units of its refinement step (``1 / (1 - 2^-1)``).
FIRST_ORDER_FACTOR: Final = 2.0


@dataclass(frozen=True)
class Homogenized:
    """The effective constraint of a periodic field, with the diagnostics that decide it.

    Attributes
    ----------
    dim : int
        Spatial dimension d.
    shape : tuple of int
        Cells of the period ``(n_1, ..., n_d)``.
    method : str
        ``"airy"``, ``"staggered"`` or ``"residual"``.
    n_effective : int
        Number of independent effective constraint equations (a block has ``c = d(d-1)/2``).
    rows : numpy.ndarray, shape (n_effective, m)
        Orthonormal Mandel rows of the effective constraint.
    p : numpy.ndarray or None, shape (d, d, d, d)
        The effective constraint as a full tensor when ``n_effective == c``, else None (a
        constraint of another rank is not a single block constraint ``p``).
    projector : numpy.ndarray, shape (m, m)
        Orthogonal projector onto the rows (defined for every count).
    singular_values : numpy.ndarray
        Normalised singular values of the effective matrix (Airy: ``sum_x w(x) q(x)`` over an
        orthonormal null basis, divided by ``sqrt(cells)``; staggered and residual: of the
        map from ``Sigma`` to the solvability defect).  ``n_effective`` counts those above
        ``rank_tol``; the gap around that threshold says how sharp the count is.
    nullity : int
        Dimension of the null space of the discrete operator that was used.
    null_singular_values : numpy.ndarray
        Singular values of the border matrix (operator scaled to unit largest entry); the
        ``nullity`` smallest are below ``null_tol``.
    weights : numpy.ndarray or None, shape ``shape``
        Airy only, when the nullity is 1: the solvability weights ``w(x)`` (normalised to mean
        1 when their mean is not small, else to unit root-mean-square), so that the effective
        constraint is ``sum_x w(x) q(x)``.
    fluctuation : numpy.ndarray or None, shape ``(m,) + shape``
        Staggered only: a solution stress field (Mandel components; shear on the edges) whose
        mean is the first admissible macroscopic stress, or None if none is admissible.
    residual : float
        Relative residual of the null vectors (``|A v| / (|A| |v|)``), or of the least-squares
        solves (residual method).
    borders : int
        Number of border columns used.
    refinement : int
        Refinement factor ``s`` of the returned level (1: the field as given).
    order : float
        Observed convergence order used for Richardson extrapolation (NaN: none).
    converged : bool or None
        Whether ``homogenize(tol=...)`` met its ``tol`` (None: no ``tol`` given).
    refinement_steps : tuple of float
        The steps ``|P(s) - P(2s)|`` of the refinement ladder.
    error_estimate : float
        The estimated projector error (a property; see its docstring).
    """

    dim: int
    shape: tuple[int, ...]
    method: str
    n_effective: int
    rows: np.ndarray
    p: np.ndarray | None
    projector: np.ndarray
    singular_values: np.ndarray
    nullity: int
    null_singular_values: np.ndarray
    weights: np.ndarray | None = None
    fluctuation: np.ndarray | None = None
    residual: float = 0.0
    borders: int = 0
    tolerances: dict = field(default_factory=dict)
    refinement: int = 1
    order: float = math.nan
    converged: bool | None = None
    refinement_steps: tuple = ()
    _estimate: list = field(default_factory=list, repr=False, compare=False)
    # (field, keyword arguments, the solve function) of the solve, for the one-step estimate
    # (picklable: results cross process boundaries in batches; the function by reference)
    _source: tuple | None = field(default=None, repr=False, compare=False)

    @property
    def error_estimate(self) -> float:
        """Estimated projector error ``|P - P_exact|`` of this result.

        With ``tol`` given to :func:`rgflow.homogenize.solve.homogenize`: from its refinement
        ladder (the Richardson correction where the convergence order is established, else the
        last step).  Without it: one refinement step, ``FIRST_ORDER_FACTOR |P(1) - P(2)|``
        (every cell split into ``2^d`` sub-cells; the factor 2 is the error of a first-order
        scheme given its step), computed on first use (it costs a solve of ``2^d`` times the
        cells) and kept.  NaN if the two counts of effective constraints differ.
        """
        if not self._estimate:
            if self._source is None:
                return math.nan
            source_field, options, solve = self._source
            fine = solve(refine_field(source_field, 2), **options)
            # the owned stencil is first order (the refinement series: 9.6e-3 from
            # the limit at s = 1, steps 4.6e-3, 1.8e-3, ...): error ~ step / (1 - 2^-1)
            step = (float(np.linalg.norm(fine.projector - self.projector))
                    if fine.n_effective == self.n_effective else math.nan)
            self._estimate.append(FIRST_ORDER_FACTOR * step)
        return self._estimate[0]

    @property
    def n_block(self) -> int:
        """The number of constraints of one block, ``c = d(d-1)/2``."""
        return rep.n_constraints(self.dim)

    @property
    def is_block_constraint(self) -> bool:
        """True if the effective constraint has exactly ``c`` rows (a single ``p``)."""
        return self.n_effective == self.n_block

    @property
    def generic_nullity(self) -> int:
        """The nullity of a generic field's operator: 1 for Airy (the gauge ``psi + const``),
        ``m - c`` admissible stresses for the staggered grid; -1 (not measured) for residual."""
        if self.method == "airy":
            return 1
        if self.method == "staggered":
            return rep.n_components(self.dim) - self.n_block
        return -1

    @property
    def degenerate(self) -> bool:
        """True if the result is not that of a generic field: a count other than ``c``, or an
        operator with more null directions than a generic field's (an extra mode that may or
        may not add a constraint; read ``singular_values`` and ``null_singular_values``)."""
        extra = self.generic_nullity >= 0 and self.nullity != self.generic_nullity
        return self.n_effective != self.n_block or extra

    @property
    def rank_gap(self) -> float:
        """Ratio of the smallest kept to the largest dropped singular value (inf if none)."""
        s = self.singular_values
        k = self.n_effective
        if k == 0 or k >= s.size:
            return math.inf
        return float(s[k - 1] / max(s[k], RANK_GAP_FLOOR))

    def distance_to(self, p) -> float:
        """Projector distance ``|P_eff - P(p)|`` to a constraint ``p`` (any count)."""
        return float(np.linalg.norm(self.projector - rep.projector(p)))
