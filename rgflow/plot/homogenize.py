"""Figures of the direct solve (:mod:`rgflow.homogenize`, :mod:`rgflow.homogenize.batch`).

* :func:`rule_error` -- the projector distance between the hierarchical 2x1 rule and the exact
  effective constraint against the side L (log-log), replica mean with standard-error bars,
  one line per ensemble and parameters.
* :func:`solution_map` -- the Airy solvability weights ``w(x)`` (d = 2) or one Mandel
  component of the staggered-grid solution stress (a slice in d = 3) of one realisation.

Both take ``ax=`` and return ``(fig, ax)``; the numbers drawn are the Dataset's
(:func:`rgflow.homogenize.dataset.rule_error_summary`) or the result's arrays.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rgflow.errors import InputError
from rgflow.homogenize.dataset import rule_error_summary, split_sides
from rgflow.plot._style import new_axes, styled

MANDEL_NAMES = {2: ("xx", "yy", "xy"), 3: ("xx", "yy", "zz", "yz", "xz", "xy")}


def _series_key(ds) -> tuple:
    a = ds.attrs
    return (
        a.get("dim"),
        a.get("ensemble", a.get("label")),
        a.get("ensemble_params", ""),
        a.get("refine", 1),
        a.get("method"),
        a.get("stencil"),
    )


def rule_error_series(data) -> list[dict]:
    """Per line of :func:`rule_error`: label, sides, means, standard errors, excluded counts."""
    given = [data] if not isinstance(data, Sequence) else list(data)
    datasets = [one for ds in given for one in split_sides(ds)]
    if not datasets:
        raise InputError("rule_error: no datasets")
    groups: dict[tuple, list] = {}
    for ds in datasets:
        if "rule_distance" not in ds or "side" not in ds.attrs:
            raise InputError(
                "rule_error: needs direct-solve Datasets of L^d grids "
                "(rgflow.homogenize.homogenize_ensemble)"
            )
        groups.setdefault(_series_key(ds), []).append(ds)
    series = []
    for group in groups.values():
        group = sorted(group, key=lambda d: int(d.attrs["side"]))
        sums = [rule_error_summary(d) for d in group]
        first = group[0].attrs
        label = str(first.get("label", ""))
        if int(first.get("refine", 1)) != 1:
            label += f" refine={int(first['refine'])}"
        series.append(
            {
                "label": label,
                "side": np.array([int(d.attrs["side"]) for d in group]),
                "mean": np.array([s["mean"] for s in sums]),
                "se": np.array([s["se"] for s in sums]),
                "n": np.array([s["n"] for s in sums]),
                "n_excluded": np.array([s["n_excluded"] for s in sums]),
            }
        )
    return series


@styled
def rule_error(data, *, ax=None):
    """Error of the 2x1 rule against L: projector distance to the direct solve, log-log.

    Parameters
    ----------
    data : xarray.Dataset or sequence of them
        Results of :func:`rgflow.homogenize.batch.homogenize_ensemble` (one per side and
        ensemble), or of :func:`rgflow.homogenize.dataset.combine_sides` (a ``side``
        dimension, as ``rgflow homogenize --side 4 8 16`` writes); batches with the same
        ensemble, parameters and solver options form one line.
    ax : matplotlib axes, optional

    Returns
    -------
    (fig, ax)
        ``ax.rgflow_series`` holds what was drawn (:func:`rule_error_series`).  Error bars are
        standard errors over replicas (none with one replica); replicas whose effective
        constraint is no block constraint are left out and their count is in the legend.
    """
    fig, ax = new_axes(ax)
    series = rule_error_series(data)
    for s in series:
        excluded = int(s["n_excluded"].sum())
        label = s["label"] + (f" ({excluded} replicas excluded: n_eff != c)" if excluded else "")
        ax.errorbar(s["side"], s["mean"], yerr=s["se"], marker="o", capsize=3, label=label)
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel("side L (cells per axis)")
    ax.set_ylabel(r"$|P_{\mathrm{rule}} - P_{\mathrm{eff}}|$ (replica mean $\pm$ s.e.)")
    ax.set_title("hierarchical 2x1 rule against the direct solve")
    ax.legend(fontsize=8)
    ax.rgflow_series = series
    return fig, ax


@styled
def solution_map(result, *, component: int = 0, index: int = 0, ax=None):
    """Map of one realisation: Airy weights ``w(x)``, else a component of the solution stress.

    Parameters
    ----------
    result : rgflow.homogenize.Homogenized
    component : int
        Mandel component of ``result.fluctuation`` (staggered grid only).
    index : int
        d = 3: the slice ``z = index`` of the grid.
    ax : matplotlib axes, optional

    Returns
    -------
    (fig, ax)
        ``ax.rgflow_image`` is the drawn array (axis 0 of the grid along x, horizontal).
    """
    fig, ax = new_axes(ax, figsize=(5.0, 4.2))
    dim = result.dim
    if result.weights is not None:
        grid = np.asarray(result.weights, float)
        what = "solvability weight w(x)"
    elif result.fluctuation is not None:
        m = result.fluctuation.shape[0]
        if not 0 <= component < m:
            raise InputError(f"component: must be in 0..{m - 1}, got {component}")
        grid = np.asarray(result.fluctuation[component], float)
        what = f"solution stress s_{MANDEL_NAMES[dim][component]} (Mandel)"
    else:
        raise InputError(
            "result: has neither weights (Airy, nullity 1) nor a solution stress (staggered "
            "grid, an admissible stress): nothing to map"
        )
    if dim == 3:
        if not 0 <= index < grid.shape[2]:
            raise InputError(f"index: must be in 0..{grid.shape[2] - 1}, got {index}")
        grid = grid[:, :, index]
        what += f", slice z = {index}"
    image = grid.T  # rows of the image: y
    if image.min() < 0:  # signed: a diverging map centred on zero
        top = float(np.abs(image).max()) or 1.0
        style = {"cmap": "RdBu_r", "vmin": -top, "vmax": top}
    else:
        style = {"cmap": "viridis"}
    im = ax.imshow(image, origin="lower", interpolation="nearest", **style)
    fig.colorbar(im, ax=ax, label=what)
    ax.set_xlabel("x (cell)")
    ax.set_ylabel("y (cell)")
    shape = "x".join(map(str, result.shape))
    ax.set_title(f"d = {dim}, {shape} cells, {result.method}, n_eff = {result.n_effective}")
    ax.rgflow_image = image
    return fig, ax
