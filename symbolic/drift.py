"""Second-order drift Hessians at *numeric* base points, exact and fast (the moment-flow
analysis of :mod:`rgflow.moments`).

:func:`symbolic.stability.expand_join` derives the drift Hessians of a join symbolically; at a
d = 3 base point with large rationals (the float ensemble bases of :mod:`rgflow.ensembles`
taken at their exact binary values) that takes seconds per chart.  :func:`drift_hessians`
computes the same exact coefficients without symbolic coordinates, and
:func:`exact_fpa_base_d3` / :func:`exact_pressureless_base_d3` turn float base rows into exact
rational points of the class (an exact fixed point of every join, like every constant
constraint) within rounding of the floats.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from symbolic.conventions import isotropic_mandel, normal_indices, tangential_indices
from symbolic.stability import CentredChart


def _exact_float(x: float) -> sp.Rational:
    """The exact binary value of a float as a rational (no rounding)."""
    num, den = float(x).as_integer_ratio()
    return sp.Rational(num, den)


def exact_fpa_base_d3(rows: Sequence[Sequence[float]], tol: float = 1e-12) -> sp.Matrix:
    """Rational traceless rows within rounding of the float FPA rows ``rows`` (3 x 6).

    Every entry is first taken at its exact binary value, then the trace part is removed
    exactly, so the result is an exact FPA constraint (an exact fixed point of every join, like
    every constant constraint) that differs from ``rows`` by the rounding of their traces
    (~1e-16).  Raises ``ValueError`` if a row's trace exceeds ``tol`` (not an FPA point).
    """
    base = sp.Matrix([[_exact_float(x) for x in row] for row in rows])
    if base.shape != (3, 6):
        raise ValueError(f"FPA base: expected 3 x 6 Mandel rows, got {base.shape}")
    iso = isotropic_mandel(3)
    traces = base * iso.T
    if max(abs(float(t)) for t in traces) > tol:
        raise ValueError(f"FPA base: rows are not traceless (|tr| > {tol:g})")
    return base - traces * iso / 3


def exact_pressureless_base_d3(rows: Sequence[Sequence[float]], tol: float = 1e-12
                               ) -> sp.Matrix:
    """Rational pressureless rows from float rows whose row 0 is ``I / sqrt 3``.

    Row 0 becomes exactly ``I`` (Mandel ``(1, 1, 1, 0, 0, 0)``: the gauge ``diag(sqrt 3, 1,
    1)`` of the float rows); rows 1, 2 keep their exact binary values.  Raises ``ValueError`` if
    row 0 differs from ``I / sqrt 3`` by more than ``tol``.
    """
    base = sp.Matrix([[_exact_float(x) for x in row] for row in rows])
    if base.shape != (3, 6):
        raise ValueError(f"pressureless base: expected 3 x 6 Mandel rows, got {base.shape}")
    iso = isotropic_mandel(3)
    row0 = [float(x) * 3**0.5 for x in base.row(0)]
    if max(abs(a - float(b)) for a, b in zip(row0, iso, strict=True)) > tol:
        raise ValueError("pressureless base: row 0 must be the identity I / sqrt 3")
    base[0, :] = iso
    return base


def drift_hessians(chart_: CentredChart, normal: int) -> tuple[sp.Matrix, ...]:
    """Drift Hessians ``H_k`` of one join at a *numeric* base point, exact and fast.

    The same coefficients as ``expand_join(chart_, normal).hessians`` (drift
    ``(K_a : C)_k = sum_ij (H_k)_ij C_ij``), computed by the normal-chart route of
    :func:`symbolic.stability.drift_tensor_from_chart` evaluated on the coordinate basis
    vectors instead of symbols: with ``T(xi) = T0 + T1(xi)`` and ``Q_n(xi) = N0 + N1(xi)`` the
    tangential and normal blocks, ``X1(e_i) = T0^{-1} (N1_i - T1_i X0)`` is the Jacobian column
    ``J e_i`` and ``H_k[i, j] = -(J^{-1} T0^{-1} (T1_i X1_j + T1_j X1_i))_k / 4``.  Exact
    rational arithmetic without symbolic coordinates: well under a second for d = 3 charts with
    large rationals, where :func:`symbolic.stability.expand_join` takes seconds.
    """
    if any(not v.is_number for v in list(chart_.base) + list(chart_.complement)):
        raise ValueError("drift_hessians: the chart must be at a numeric base point")
    n = chart_.n_coords
    c, k = chart_.base.rows, chart_.complement.rows
    rows = list(range(c))
    cols_t = list(tangential_indices(chart_.dim, normal))
    cols_n = list(normal_indices(chart_.dim, normal))
    base = sp.Matrix(chart_.base)
    t0inv = base.extract(rows, cols_t).inv()
    x0 = t0inv * base.extract(rows, cols_n)
    t1s, x1s = [], []
    for i in range(n):
        step = sp.zeros(c, chart_.complement.cols)
        step[i // k, :] = chart_.complement.row(i % k)
        t1 = step.extract(rows, cols_t)
        t1s.append(t1)
        x1s.append(t0inv * (step.extract(rows, cols_n) - t1 * x0))
    jac = sp.Matrix.hstack(*[x.reshape(n, 1) for x in x1s])
    jinv = jac.inv()
    pre = -jinv / 4
    hess = [sp.zeros(n, n) for _ in range(n)]
    for i in range(n):
        for j in range(i, n):
            col = pre * (t0inv * (t1s[i] * x1s[j] + t1s[j] * x1s[i])).reshape(n, 1)
            for kk in range(n):
                hess[kk][i, j] = hess[kk][j, i] = col[kk]
    return tuple(hess)
