"""Build a small scan result of format ``rgflow-scan-1`` from real ``run_pool`` results.

This mirrors the schema the scan CLI writes (see the brief of issue 6), so the plot tests do not
depend on the CLI.  The fitted variables use simple, documented estimators: they only have to
be consistent with the per-generation statistics stored next to them.
"""

from __future__ import annotations

import json
import math

import numpy as np
import xarray as xr

import rgflow as rg
from rgflow.pool import statistics as pst
from rgflow.pool.history import population_history
from rgflow.scan import spec as scan_spec
from rgflow.scan import tasks as scan_tasks

# the schema's names come from the scan module, so builder and CLI cannot drift apart
QUANTITY_VARS = scan_tasks.QUANTILE_VARIABLES
SCALAR_VARS = scan_tasks.GENERATION_VARIABLES
SAMPLE_MAX = scan_spec.SAMPLE_MEMBERS

DEFAULT_POINTS = (
    {"dim": 2, "ensemble": "near_fpa", "eps": 0.05, "isotropic": 0.05, "angle": 0.3},
    {"dim": 2, "ensemble": "near_fpa", "eps": 0.1, "isotropic": 0.05, "angle": 0.3},
    {"dim": 2, "ensemble": "near_pressureless", "eps": 0.1},
    {"dim": 3, "ensemble": "near_fpa", "eps": 0.05, "isotropic": 0.05},
)


def _fit_contraction(stats: xr.Dataset) -> float:
    ratio = stats["chart_spread"].sel(quantile=0.5).values / stats["parent_chart_spread"].values
    return float(np.nanmedian(ratio))


def _fit_drift(stats: xr.Dataset) -> float:
    y = np.log(np.maximum(stats["chi"].sel(quantile=0.5).values, 1e-300))
    g = stats["generation"].values
    return float(np.polyfit(g, y, 1)[0])


def build_scan(
    points=DEFAULT_POINTS,
    n: int = 1024,
    generations: int = 5,
    replicas: int = 2,
    seed: int = 11,
) -> xr.Dataset:
    n_points = len(points)
    n_gen = generations + 1
    q = pst.QUANTILES.size
    pools = ("N", "N/4")
    qvars = {v: np.full((n_points, 2, replicas, n_gen, q), np.nan) for v in QUANTITY_VARS}
    svars = {v: np.full((n_points, 2, replicas, n_gen), np.nan) for v in SCALAR_VARS}
    sample = np.full((n_points, n_gen, min(n, SAMPLE_MAX), 3, 6), np.nan)
    fitted = {
        k: np.full(n_points, np.nan)
        for k in (
            "contraction",
            "contraction_lo",
            "contraction_hi",
            "contraction_predicted",
            "drift_chi",
            "drift_chi_lo",
            "drift_chi_hi",
            "distance_final",
        )
    }
    pool_limited = np.zeros(n_points, dtype=np.int8)
    verdict = []
    verdict_class = []
    coords = {k: [] for k in ("dim", "ensemble", "eps", "n", "schedule", "mode", "label")}
    for i, spec in enumerate(points):
        spec = dict(spec)
        dim = spec.pop("dim")
        ensemble = spec.pop("ensemble")
        contractions, drifts = [], []
        for p, size in enumerate((n, n // 4)):
            for r in range(replicas):
                res = rg.run_pool(dim, ensemble, size, generations, seed=seed + 1000 * r, **spec)
                st = res.stats
                for v in QUANTITY_VARS:
                    qvars[v][i, p, r] = st[v].values
                svars["parent_chart_spread"][i, p, r] = st["parent_chart_spread"].values
                svars["n_members"][i, p, r] = st["n_members"].values
                if dim == 2:
                    svars["hyperbolic_fraction"][i, p, r] = st["hyperbolic_fraction"].values
                if p == 0:
                    contractions.append(_fit_contraction(st))
                    drifts.append(_fit_drift(st))
        history = population_history(dim, ensemble, n, generations, seed=seed, **spec)
        stride = max(1, n // SAMPLE_MAX)
        c, m = (1, 3) if dim == 2 else (3, 6)
        for g, rows in history.items():
            part = rows[::stride][:SAMPLE_MAX]
            sample[i, g, : part.shape[0], :c, :m] = part
        for name, values in (("contraction", contractions), ("drift_chi", drifts)):
            mean = float(np.mean(values))
            half = 1.96 * float(np.std(values, ddof=1)) / math.sqrt(len(values)) + 1e-3
            fitted[name][i] = mean
            fitted[f"{name}_lo"][i] = mean - half
            fitted[f"{name}_hi"][i] = mean + half
        fitted["contraction_predicted"][i] = 1 / math.sqrt(2) if dim == 2 else np.nan
        key = "distance_fpa" if "fpa" in ensemble else "distance_pressureless"
        fitted["distance_final"][i] = qvars[key][i, 0, 0, -1, 3]
        lo, hi = fitted["contraction_lo"][i], fitted["contraction_hi"][i]
        verdict.append(
            "stable"
            if hi < 1 and ensemble == "near_pressureless"
            else "neutral"
            if hi < 1
            else "undecided"
        )
        verdict_class.append("pressureless" if ensemble == "near_pressureless" else "fpa")
        pool_limited[i] = int(lo > 0.95)
        coords["dim"].append(dim)
        coords["ensemble"].append(ensemble)
        coords["eps"].append(float(spec.get("eps", 0.0)))
        coords["n"].append(n)
        coords["schedule"].append("alternating")
        coords["mode"].append("pool")
        coords["label"].append(f"d={dim} {ensemble} eps={spec.get('eps', 0.0):g}")

    dims5 = ("point", "pool", "replica", "generation", "quantile")
    dims4 = ("point", "pool", "replica", "generation")
    data = {v: (dims5, a) for v, a in qvars.items()}
    data.update({v: (dims4, a) for v, a in svars.items()})
    data.update({k: (("point",), v) for k, v in fitted.items()})
    data["pool_limited"] = (("point",), pool_limited)
    data["verdict"] = (("point",), np.array(verdict, dtype=object))
    data["verdict_class"] = (("point",), np.array(verdict_class, dtype=object))
    data["sample_rows"] = (("point", "generation", "member", "row", "component"), sample)
    ds = xr.Dataset(
        data,
        coords={
            "point": np.arange(n_points),
            "pool": list(pools),
            "replica": np.arange(replicas),
            "generation": np.arange(n_gen),
            "quantile": pst.QUANTILES,
            "axis": ["x", "y", "z"],
            "dim": ("point", np.array(coords["dim"], dtype=np.int64)),
            "ensemble": ("point", np.array(coords["ensemble"], dtype=object)),
            "eps": ("point", np.array(coords["eps"])),
            "n": ("point", np.array(coords["n"], dtype=np.int64)),
            "schedule": ("point", np.array(coords["schedule"], dtype=object)),
            "mode": ("point", np.array(coords["mode"], dtype=object)),
            "label": ("point", np.array(coords["label"], dtype=object)),
        },
    )
    ds.attrs.update(
        {
            "scan_format": "rgflow-scan-1",  # the content is format 1 (older files stay readable),
            "provenance": json.dumps({"builder": "tests/plot/scan_builder.py", "seed": seed}),
            "seed": seed,
            "rgflow_version": rg.__version__,
        }
    )
    return ds
