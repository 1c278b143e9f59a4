"""Figures of growth rates (:mod:`rgflow.stability`).

* :func:`plot_stability_table` -- the stability table at a glance: one row per fixed point x
  perturbation, one column per joining schedule, colour = growth rate per generation, mark =
  the verdict of :func:`rgflow.verdicts.rate_verdict` (read from the table, never re-decided).
* :func:`plot_growth` -- the log median observable per generation of a
  :func:`rgflow.stability.growth_rates` result, one line per kick, with the fitted slope on
  its window and the trusted horizon.

Both take ``ax=`` and return ``(fig, ax)``.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from matplotlib.colors import SymLogNorm

from rgflow.errors import InputError
from rgflow.plot._style import CATEGORY_CYCLE, new_axes, styled

#: Mark drawn in a cell per verdict (distinct in greyscale and without colour).
VERDICT_MARKS = {
    "stable": "v",
    "neutral": "o",
    "unstable": "^",
    "pool-limited": "x",
    "undecided": "x",
}
#: Rates below this (per generation) are drawn on a linear colour scale, above it on a log one:
#: the table's rates span 1e-4 (the verdict resolution) to 0.35 (ln sqrt 2).
LINEAR_RATE: Final = 1e-3


def _table_axes(ds):
    for name in ("rate", "verdict", "schedule", "fixed_point", "perturbation", "dim"):
        if name not in ds:
            raise InputError(f"table: expected a rgflow.stability.stability_table Dataset "
                             f"(missing {name!r})")
    rows = []
    for i in range(ds.sizes["row"]):
        key = (int(ds.dim[i]), str(ds.fixed_point[i].values), str(ds.perturbation[i].values))
        if key not in rows:
            rows.append(key)
    schedules = list(dict.fromkeys(str(s) for s in ds.schedule.values))
    return rows, schedules


@styled
def plot_stability_table(ds, *, ax=None, vmax: float | None = None):
    """Growth rate (colour) and verdict (mark) of every row x schedule of a stability table.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`rgflow.stability.stability_table`.
    ax : matplotlib axes, optional
    vmax : float, optional
        Largest absolute rate of the colour scale (default: the table's).

    Returns
    -------
    (fig, ax)
        Cells with no measurement (a schedule not run in that dimension) are blank.
    """
    rows, schedules = _table_axes(ds)
    grid = np.full((len(rows), len(schedules)), np.nan)
    marks: dict[tuple[int, int], str] = {}
    for i in range(ds.sizes["row"]):
        key = (int(ds.dim[i]), str(ds.fixed_point[i].values), str(ds.perturbation[i].values))
        r, c = rows.index(key), schedules.index(str(ds.schedule[i].values))
        grid[r, c] = float(ds.rate[i])
        marks[(r, c)] = str(ds.verdict[i].values)
    finite = np.abs(grid[np.isfinite(grid)])
    top = vmax if vmax is not None else (float(finite.max()) if finite.size else 1.0)
    top = max(top, 10 * LINEAR_RATE)
    fig, ax = new_axes(ax, figsize=(4.0 + 1.2 * len(schedules), 1.6 + 0.3 * len(rows)))
    norm = SymLogNorm(linthresh=LINEAR_RATE, vmin=-top, vmax=top, base=10)
    image = ax.imshow(np.ma.masked_invalid(grid), cmap="RdBu_r", norm=norm, aspect="auto")
    for (r, c), verdict in marks.items():
        ax.plot(c, r, VERDICT_MARKS.get(verdict, "x"), color="black", markersize=6,
                markerfacecolor="none" if verdict == "neutral" else "black")
    ax.set_xticks(range(len(schedules)), [s.replace("_", " ") for s in schedules])
    ax.set_yticks(range(len(rows)), [f"d={d} {p}: {q}" for d, p, q in rows])
    colourbar = fig.colorbar(image, ax=ax, shrink=0.8)
    colourbar.set_label("growth rate per generation")
    for verdict, mark in VERDICT_MARKS.items():
        if verdict in marks.values():
            ax.plot([], [], mark, color="black", label=verdict,
                    markerfacecolor="none" if verdict == "neutral" else "black")
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), fontsize=7,
              ncol=len(VERDICT_MARKS), frameon=False)
    ax.set_title("growth rate (colour), verdict by rgflow.verdicts.rate_verdict (mark)",
                 fontsize=9, pad=18)
    return fig, ax


@styled
def plot_growth(ds, *, ax=None):
    """Log median observable against generation, per kick, with the fitted rate.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`rgflow.stability.growth_rates`.
    ax : matplotlib axes, optional

    Returns
    -------
    (fig, ax)
    """
    for name in ("log_observable", "rate", "window_start", "window_stop", "horizon"):
        if name not in ds:
            raise InputError(f"ds: expected a rgflow.stability.growth_rates Dataset "
                             f"(missing {name!r})")
    fig, ax = new_axes(ax, figsize=(5.5, 4.0))
    gens = ds.generation.values
    for i, kick in enumerate(ds.kick.values):
        colour = CATEGORY_CYCLE[i % len(CATEGORY_CYCLE)]
        logs = ds.log_observable.values[i]
        rate = float(ds.rate[i])
        ax.plot(gens, logs, "o-", color=colour, markersize=3,
                label=f"kick {kick:.0e}: {rate:+.4f}/gen" if math.isfinite(rate)
                else f"kick {kick:.0e}: no rate")
        start, stop = int(ds.window_start[i]), int(ds.window_stop[i])
        if math.isfinite(rate) and stop > start:
            window = (gens >= start) & (gens <= stop)
            centre = float(np.mean(logs[window]))
            mid = 0.5 * (start + stop)
            ax.plot([start, stop], [centre + rate * (start - mid), centre + rate * (stop - mid)],
                    "-", color="black", linewidth=1.5)
        ax.axvline(int(ds.horizon[i]), color=colour, linestyle=":", linewidth=0.8)
    ax.set_xlabel("generation")
    ax.set_ylabel(f"log median {ds.attrs.get('observable', 'observable')}")
    ax.set_title(f"d={ds.attrs.get('dim')} {ds.attrs.get('ensemble')} "
                 f"{ds.attrs.get('schedule')} (dotted: trusted horizon)", fontsize=9)
    ax.legend(fontsize=7)
    return fig, ax
