"""The result of a pool run: per-generation statistics as a labelled Dataset, and the final
population (pure numerics)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from rgflow import representation as rep
from rgflow.pool.statistics import QUANTILES

#: Index of the median in :data:`rgflow.pool.statistics.QUANTILES`.
QUANTILE_MEDIAN = int(np.flatnonzero(QUANTILES == 0.5)[0])
QUANTILE_VARIABLES = (
    "chi",
    "one_minus_chi",
    "distance_fpa",
    "distance_pressureless",
    "distance_median",
    "chart_spread",
    "next_chart_spread",
)
SCALAR_VARIABLES = ("parent_chart_spread", "n_members", "n_reference", "n_redrawn")
D2_VARIABLES = ("hyperbolic_fraction", "compressive_fraction")


@dataclass
class PoolResult:
    """Result of :func:`run_pool`.

    Attributes
    ----------
    stats : xarray.Dataset
        Per-generation statistics, dims ``generation`` x ``quantile`` (and ``axis`` for the
        joining normal); provenance in ``attrs``.
    rows : numpy.ndarray
        Final population as canonical Mandel rows ``(N, c, m)`` (lattice: grid shape + (c, m)).
    """

    stats: xr.Dataset
    rows: np.ndarray
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def population(self) -> np.ndarray:
        """Final population as full ``p_ijkl`` tensors (computed on access)."""
        return rep.rows_to_p(self.rows)

    @property
    def contraction(self) -> xr.DataArray:
        """Per-generation contraction factor of the chart spread (child / parent, same chart)."""
        return self.stats["chart_spread"].sel(quantile=0.5) / self.stats["parent_chart_spread"]


def statistics_dataset(records: dict[str, list], provenance: dict, dim: int) -> xr.Dataset:
    """The per-generation records of a run as a Dataset (generation x quantile), with the
    run's provenance in ``attrs`` and a description of every variable."""
    n_gen = len(records["chi"])
    coords = {"generation": np.arange(n_gen), "quantile": QUANTILES, "axis": list("xyz"[:dim])}
    data = {}
    for name in QUANTILE_VARIABLES:
        data[name] = (("generation", "quantile"), np.stack(records[name]))
    for name in SCALAR_VARIABLES + (D2_VARIABLES if dim == 2 else ()):
        data[name] = (("generation",), np.asarray(records[name], dtype=float))
    data["normal"] = (("generation", "axis"), np.stack(records["normal"]))
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update(
        {
            k: json.dumps(v) if isinstance(v, (dict, list)) or v is None else v
            for k, v in provenance.items()
        }
    )
    descriptions = {
        "chi": "isotropic fraction |P_q (I/sqrt d)|^2 (0 on FPA, 1 on pressureless)",
        "one_minus_chi": "1 - chi, computed without cancellation",
        "distance_fpa": "projector distance to the FPA set, sqrt(2 chi)",
        "distance_pressureless": "projector distance to the pressureless set, sqrt(2 (1-chi))",
        "distance_median": "projector distance to the population's median constraint",
        "chart_spread": "|X - X_med| in the chart Q_tt = I of this generation's normal",
        "next_chart_spread": "|X - X_med| in the chart of the next generation's normal",
        "parent_chart_spread": "median |X - X_med| of the parent generation in this "
        "generation's chart (NaN at generation 0)",
        "hyperbolic_fraction": "fraction with det q < 0 (hyperbolic stress propagation)",
        "compressive_fraction": "fraction admitting a positive-definite stress (= det q < 0)",
        "n_members": "population size",
        "n_reference": "pairs with both blocks degenerate, joined by first principles",
        "n_redrawn": "rank-changing pairs replaced by a fresh pair",
        "normal": "joining normal that produced this generation (generation 0: the first)",
    }
    for name, text in descriptions.items():
        if name in ds:
            ds[name].attrs["description"] = text
    ds["quantile"].attrs["description"] = "nearest-rank quantile level"
    return ds
