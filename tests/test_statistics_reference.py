"""The compiled statistics (sample-planned histograms, candidates, exact selection) against the
plain-numpy reference ``statistics.reference_statistics`` (every member's observables, an
explicit sort and the nearest rank).

Tolerances.  Both routes pick the member of the same rank ``floor(p (N - 1) + 1/2)``: the
ranks are exact integers in both, so the quantiles differ only by the rounding of the
per-member observables (numba's loops and numpy's vectorised expressions, ``eigh`` and ``solve``
round differently).  An order statistic is monotone and moves by at most the largest
per-member difference, so a quantile inherits the per-member bound:

* ``chi``, ``1 - chi`` (d = 2), the distances to the invariant sets and the hyperbolic count:
  sums of squares of terms without cancellation (the traces are summed first in both routes),
  a few ulps apart: ``rtol = 1e-12`` (observed <= 1e-15); the hyperbolic fraction, a count of
  ``det q < 0`` from the same expression, exactly;
* ``1 - chi`` in d = 3 is the squared residual ``|e - P e|^2`` of unit-size vectors in both
  routes, so its error is absolute, a few ulps of 1 times the residual: ``atol = 1e-15`` on
  top (observed relative <= 3e-14 at ``1 - chi ~ 1e-4``);
* ``distance_median``: the two routes' median bases differ by rounding (``eigh`` of medians
  of differently rounded projector entries), which moves every distance by ~1e-16 absolute:
  ``rtol = 1e-12``, ``atol = 1e-14`` (the atol matters only for populations of identical
  members, whose distances are rounding noise);
* chart spreads: ``|(Q T)^{-1} Q N - X_med|`` by an adjugate and one division against
  ``np.linalg.solve``: relative error ~ ``cond(Q T)`` ulps, largest in the far tail where
  ``Q T`` is nearly singular (which the heavy-tailed populations probe), absolute ~ ulps of
  ``|X|`` near the median: ``rtol = 1e-10`` (observed <= 7e-13), ``atol = 1e-13``.

Where the population holds exact ties (repeated members) the per-member values are repeated
too, and the quantiles compare as above.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from rgflow import ensembles as ens
from rgflow import representation as rep
from rgflow.pool import statistics as pst
from rgflow.pool import statistics as rst
from rgflow.pool import step as pl

TOLERANCES = {
    "chi": (1e-12, 0.0),
    "one_minus_chi": (1e-12, 1e-15),
    "distance_fpa": (1e-12, 0.0),
    "distance_pressureless": (1e-12, 1e-15),
    "distance_median": (1e-12, 1e-14),
    "chart_spread": (1e-10, 1e-13),
    "next_chart_spread": (1e-10, 1e-13),
}


def _ties(dim: int, n: int, seed: int) -> np.ndarray:
    """``n`` members, copies of 37 distinct ones: every quantile sits in a run of ties."""
    g = np.random.default_rng(seed)
    distinct = rep.canonical_rows(
        g.normal(size=(37, rep.n_constraints(dim), rep.n_components(dim)))
    )
    return np.ascontiguousarray(distinct[g.integers(0, 37, size=n)])


def _evolved(dim: int, n: int, seed: int) -> np.ndarray:
    """A gaussian population after three pool generations (alternating normals)."""
    rows = ens.draw_ensemble(dim, "gaussian", n, seed, None)
    for generation in (1, 2, 3):
        normal = pl.schedule_normal("alternating", dim, generation, seed)
        rows, _ = pl.pool_generation(rows, dim, generation, seed, normal)
    return rows


POPULATIONS = {
    "gaussian": lambda dim, n, s: ens.draw_ensemble(dim, "gaussian", n, s, None),
    "narrow_near_fpa": lambda dim, n, s: ens.draw_ensemble(dim, "near_fpa", n, s, None, eps=1e-3),
    "narrow_near_pressureless": lambda dim, n, s: ens.draw_ensemble(
        dim, "near_pressureless", n, s, None, eps=0.02
    ),
    "heavy_tailed_fpa_random_axes": lambda dim, n, s: ens.draw_ensemble(
        dim, "fpa_random_axes", n, s, None, isotropic=0.1
    ),
    "ties": _ties,
    "evolved": _evolved,
}


def _assert_close(compiled: dict, reference: dict) -> None:
    assert compiled.keys() == reference.keys()
    for name, (rtol, atol) in TOLERANCES.items():
        assert_allclose(compiled[name], reference[name], rtol=rtol, atol=atol, err_msg=name)
    for name in ("hyperbolic_fraction", "compressive_fraction"):
        if name in compiled:
            assert compiled[name] == reference[name], name


def _oblique(dim: int, generation: int) -> np.ndarray:
    return pl.schedule_normal("random_direction", dim, generation, 11)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("population", sorted(POPULATIONS))
@pytest.mark.parametrize("n", [2, 17, 3000, 100_003])
def test_compiled_statistics_equal_the_numpy_reference(dim, population, n):
    """Axis normals (own x, next y) and oblique ones, on narrow, broad, heavy-tailed, tied and
    evolved populations from 2 members (the flag sample is the population) to 10^5 (stride
    samples, windows fitted to brackets)."""
    if n == 100_003 and population not in ("gaussian", "heavy_tailed_fpa_random_axes", "ties"):
        pytest.skip("large populations: three kinds suffice")
    rows = POPULATIONS[population](dim, n, n + dim)
    for own, nxt in ((0, 1), (_oblique(dim, 1), _oblique(dim, 2))):
        compiled = pst.population_statistics(rows, dim, own, nxt)
        _assert_close(compiled, rst.reference_statistics(rows, dim, own, nxt))


@pytest.mark.parametrize("dim", [2, 3])
def test_fused_generation_equals_the_reference_of_its_rows(dim):
    """The generation's statistics (fused into the join in d = 2) against the reference of the
    new rows."""
    rows = ens.draw_ensemble(dim, "gaussian", 40_000, 9, None)
    new, _, stats = pl.pool_generation_with_statistics(rows, dim, 1, 9, 0, 1)
    _assert_close(stats, rst.reference_statistics(new, dim, 0, 1))


def test_reference_quantiles_are_nearest_rank_order_statistics():
    """The reference's ranks: ``floor(p (N - 1) + 1/2)`` of the sorted values, including the
    extreme levels."""
    values = np.array([5.0, 1.0, 4.0, 2.0, 3.0])
    probs = np.array([0.0, 0.124, 0.125, 0.5, 0.875, 1.0])
    assert_array_equal(rst._nearest_rank(values, probs), [1.0, 1.0, 2.0, 3.0, 5.0, 5.0])
