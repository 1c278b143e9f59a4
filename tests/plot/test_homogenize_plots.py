"""Figures of the direct solve draw the Dataset's numbers (means, standard errors, maps)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from matplotlib.collections import LineCollection
from numpy.testing import assert_allclose

from rgflow import ensembles as ens
from rgflow import representation as rep
from rgflow.errors import InputError
from rgflow.homogenize.batch import homogenize_ensemble
from rgflow.homogenize.solve import homogenize
from rgflow.plot.homogenize import rule_error, solution_map


@pytest.fixture(scope="module")
def batches():
    return [
        homogenize_ensemble(2, "near_fpa", side, replicas=3, seed=1, eps=eps)
        for eps in (0.02, 0.2)
        for side in (4, 8)
    ]


def _field(dim, side, seed):
    rows = ens.draw_ensemble(dim, "gaussian", side**dim, seed, grid_shape=(side,) * dim)
    return rep.rows_to_p(rows.reshape((-1,) + rows.shape[-2:])).reshape((side,) * dim + (dim,) * 4)


def _stats(ds):
    v = ds.rule_distance.values
    v = v[np.isfinite(v)]
    return v.mean(), v.std(ddof=1) / math.sqrt(v.size)


def test_rule_error_lines_are_replica_means_with_standard_errors(batches):
    fig, ax = rule_error(batches)
    containers = ax.containers
    assert len(containers) == 2  # one line per eps
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["d=2 near_fpa eps=0.02", "d=2 near_fpa eps=0.2"]
    for k, container in enumerate(containers):
        group = batches[2 * k : 2 * k + 2]
        means, ses = zip(*(_stats(ds) for ds in group), strict=True)
        line = container.lines[0]
        assert_allclose(line.get_xdata(), [4, 8])
        assert_allclose(line.get_ydata(), means, rtol=1e-12)
        bars = [c for c in container.lines[2] if isinstance(c, LineCollection)][0]
        lengths = [seg[1][1] - seg[0][1] for seg in bars.get_segments()]
        assert_allclose(lengths, 2 * np.array(ses), rtol=1e-12)
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    assert "L" in ax.get_xlabel() and "s.e." in ax.get_ylabel()


def test_rule_error_leaves_out_and_counts_non_block_replicas(batches):
    ds = batches[0].copy(deep=True)
    ds["rule_distance"].values[1] = np.nan
    ds["n_effective"].values[1] = 2
    _, ax = rule_error(ds)
    line = ax.containers[0].lines[0]
    kept = batches[0].rule_distance.values[[0, 2]]
    assert_allclose(line.get_ydata(), [kept.mean()], rtol=1e-12)
    assert "1 replicas excluded" in ax.get_legend().get_texts()[0].get_text()


def test_rule_error_rejects_other_data():
    with pytest.raises(InputError):
        rule_error([])


def test_weights_map_is_the_airy_weights():
    result = homogenize(_field(2, 8, 3))
    fig, ax = solution_map(result)
    image = ax.images[0]
    assert_allclose(np.asarray(image.get_array()), result.weights.T)
    assert image.origin == "lower"
    assert "weight" in fig.axes[-1].get_ylabel()  # the colour bar
    assert ax.get_xlabel().startswith("x") and ax.get_ylabel().startswith("y")


def test_fluctuation_map_is_a_slice_of_the_solution_stress():
    result = homogenize(_field(3, 4, 2))
    assert result.weights is None and result.fluctuation is not None
    _, ax = solution_map(result, component=3, index=1)
    assert_allclose(np.asarray(ax.images[0].get_array()), result.fluctuation[3][:, :, 1].T)
    lo, hi = ax.images[0].get_clim()
    assert lo == pytest.approx(-hi)  # signed data: a colour map centred on zero
    assert "yz" in ax.figure.axes[-1].get_ylabel()


def test_map_without_weights_or_stress_is_an_error():
    result = dataclasses.replace(homogenize(_field(2, 4, 0)), weights=None)
    with pytest.raises(InputError, match="nothing to map"):
        solution_map(result)
    with pytest.raises(InputError, match="component"):
        solution_map(homogenize(_field(3, 2, 0)), component=9)
