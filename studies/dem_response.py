# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Point-load response of a DEM slab against `rgflow.response` (issue 26, item 6)
#
# A 2-D slab of polydisperse frictional disks (LAMMPS, `rgflow.packings.slab`: periodic in x,
# rigid rough floor of frozen disks, free top, held by gravity g = 1e-3 in units k_n = 1,
# mean diameter 1, unit-disk mass 1, balanced to 1e-6 of the mean contact force on every
# disk) is loaded by a small downward force on one surface disk near the middle; the change
# of every disk's force moment (Love-Weber stress times area), split along its arms among
# bins of columns x depth rows, is the measured response.  Measured: the vertical response
# profile at several depths, its width against depth (from M2(z)), and its comparison with
# `rgflow.response.point_load` on the same packing's constraint field (grain constraints of
# eq. 2, `rgflow.grains.grain_constraints`, 'even' signs, summed per bin, in the frame
# (x, z = depth)) and on coarse-grained fields: the 2x1 rule (`block_rule`, k = 1, 2) and
# naive averaging (`block_naive`, and the whole slab's mean constraint).  `point_load`
# refuses mixed-type fields (`MixedTypeFieldError`); each refusal is recorded as a result.
#
# Verdict rule (`verdict`, per prediction): the L1 distance between unit-sum profiles
# (prediction vs the replica's own DEM profile, rows 1..H-1) against the replica spread
# (the replica's DEM profile vs the mean of the other replicas): "matches the DEM" if the
# mean excess over the spread is below 2 SE (over replicas) and the prediction is closer than
# a flat (uniform) profile on average; "partial" if the excess is above 2 SE, but
# the prediction is closer than a flat (uniform) profile by more than 3 SE; else "fails";
# "refused" if `point_load` refused the field (or a 2x1 join was degenerate) in every replica;
# "undecided" if fewer than two replicas could be compared.
# The rule is applied to rows 1..H-1 and, separately, to the shallow rows only (while the DEM
# width is below half that of a uniform profile, before the response wraps round the period;
# deep rows tend to uniform, where the flat control is close by construction).
#
# Run: `python studies/dem_response.py [--fast|--full] [--out DIR]`.
# Time: 138 s in full mode (`elapsed_s` in the provenance of the committed result,
# commit 6f882d7, on the 2-core vm); 11 s in fast mode (commit 4ba6a30, the vm shared).

# %%
import math
import time

import numpy as np
from _common import Study, mean_se, plt
from _rules import DEM_FLAT_SE, DEM_RULE, DEM_SPREAD_SE, dem_class

import rgflow
from rgflow import representation as rep
from rgflow.errors import MixedTypeFieldError, NotConvergedError
from rgflow.grains import PackingError, grain_constraints
from rgflow.grains.ground_state import exact_signs
from rgflow.packings.slab import slab_response
from rgflow.response import point_load
from rgflow.response.coarse import block_naive, block_rule

study = Study("dem_response", "point-load response of a LAMMPS slab against rgflow.response")
N_GRAINS = study.pick(400, 1500)
WIDTH = study.pick(24.0, 48.0)
REPLICAS = study.pick(2, 5)
FRICTION = 0.5
GRAVITY = 1e-3
FORCE = (0.0, 2e-3)  # two unit-disk weights, downward
TOL = 1e-6  # balance of every disk, relative to the mean contact force
N_COLS = study.pick(8, 16)  # cells of WIDTH / N_COLS = 3 diameters
ROW_H = WIDTH / N_COLS
N_ROWS = study.pick(4, 8)
LEVELS = [1, 2]
LINEARITY = study.pick(False, True)  # one replica at twice the load

#: Verdict thresholds (module text).
SPREAD_SE, FLAT_SE = DEM_SPREAD_SE, DEM_FLAT_SE  # studies/_rules.py (shared with claim N18)


def unit_rows(prof: np.ndarray) -> np.ndarray:
    """Rows of ``(n_rows, n_cols)`` normalised to unit sum."""
    return prof / prof.sum(axis=1, keepdims=True)


def l1(a: np.ndarray, b: np.ndarray, rows=slice(1, None)) -> float:
    """Mean over rows (default 1..H-1) of the L1 distance of unit-sum profiles."""
    return float(np.mean(np.abs(unit_rows(a)[rows] - unit_rows(b)[rows]).sum(axis=1)))


def widths(prof: np.ndarray, x0: int, cell: float) -> np.ndarray:
    """sqrt(M2 / M0) per row, in diameters (M2 about the load column, periodic distance)."""
    n = prof.shape[1]
    dx = ((np.arange(n) - x0 + n // 2) % n - n // 2) * cell
    m0 = prof.sum(axis=1)
    return np.sqrt(np.maximum(prof @ (dx * dx) / m0, 0.0))


def constraint_field(res) -> tuple[np.ndarray, dict]:
    """p field ``(N_COLS, N_ROWS, 2, 2, 2, 2)`` of the reference packing (frame x, z)."""
    pk = res.reference.packing()
    n = res.reference.n_grains
    q = grain_constraints(pk).q
    signs = exact_signs(pk).signs
    q = q * signs[:, None, None]
    mid = (pk.grain_ids >= n) & (pk.grain_ids < 2 * n) & pk.interior
    x = pk.centroids[mid]
    xl = res.reference.positions[res.loaded_grain, 0]
    col = (np.floor((x[:, 0] - xl + 0.5 * ROW_H) / ROW_H).astype(int) + N_COLS // 2) % N_COLS
    row = np.floor((res.load_top - x[:, 1]) / ROW_H).astype(int)
    ok = (row >= 0) & (row < N_ROWS)
    R = np.diag([1.0, -1.0])  # (x, y) -> (x, z = -y)
    qz = np.einsum("ij,gjk,kl->gil", R, q[mid][ok], R)
    sums = np.zeros((N_COLS, N_ROWS, 2, 2))
    np.add.at(sums, (col[ok], row[ok]), qz)
    counts = np.zeros((N_COLS, N_ROWS), dtype=int)
    np.add.at(counts, (col[ok], row[ok]), 1)
    info = {"interior_grains": int(ok.sum()), "empty_cells": int(np.sum(counts == 0)),
            "min_grains_per_cell": int(counts.min()),
            "pruned_grains": int(pk.provenance.get("rattlers", 0))}
    if info["empty_cells"]:
        # an empty cell (no interior grain) takes the mean of its column's other cells
        for i, j in zip(*np.nonzero(counts == 0), strict=True):
            sums[i, j] = sums[i][counts[i] > 0].mean(axis=0)
    p = rgflow.q_to_p(sums.reshape(N_COLS, N_ROWS, 1, 2, 2))
    types = rep.propagation_type(p)
    info["fraction_hyperbolic"] = float(np.mean(types == rep.HYPERBOLIC))
    info["fraction_elliptic"] = float(np.mean(types == rep.ELLIPTIC))
    return p, info


def _mean(p: np.ndarray) -> np.ndarray:
    """The whole field's sign-aligned mean constraint, on every cell."""
    rows = rep.canonical_rows(rep.p_to_rows(p))[..., 0, :].reshape(-1, 3)
    ref = rows[0]
    for _ in range(3):
        ref = (rows * np.sign(rows @ ref)[:, None]).mean(0)
    q = rep.from_mandel(ref, 2)
    return np.broadcast_to(rgflow.q_to_p(q[None]), p.shape).copy()


def predict(p: np.ndarray, x0: int) -> dict:
    """point_load on the field: row-averaged s_zz ``(N_ROWS, N_COLS)`` or the refusal."""
    try:
        r = point_load(p, x0, force=(0.0, 1.0))
    except MixedTypeFieldError as exc:
        return {"refused": str(exc).split(";")[0][:160]}
    except (ValueError, ArithmeticError) as exc:  # NearHorizontal..., degenerate joins
        return {"refused": f"{type(exc).__name__}: {str(exc)[:160]}"}
    szz = r.stress[..., 1, 1]
    return {"profile": 0.5 * (szz[:-1] + szz[1:]), "method": r.method}


# %% [markdown]
# ## Slabs and predictions

# %%
runs, dem, preds = [], [], []
t0 = time.time()
for rep_i in range(REPLICAS):
    seed = 100 + rep_i
    try:
        res = slab_response(N_GRAINS, FRICTION, seed=seed, force=FORCE, width=WIDTH,
                            gravity=GRAVITY, force_tolerance=TOL)
    except NotConvergedError as exc:  # also EngineError
        runs.append({"seed": seed, "error": str(exc)})
        continue
    prof, x0 = res.binned(N_COLS, ROW_H, N_ROWS)
    depths = ROW_H * (np.arange(1, N_ROWS) + 0.0)
    exact = res.plane_force_change(depths)
    expected = res.expected_plane_force(depths)
    row_exp = res.expected_row_force(ROW_H, N_ROWS)
    run = {"seed": seed, "protocol": res.protocol, "loaded_grain": res.loaded_grain,
           "load_depth_below_surface": res.surface - res.load_top,
           "slab_depth": res.load_top - res.floor_top,
           "sum_rule_plane": {"depths": depths, "force_change": exact, "expected": expected,
                              "max_rel_error": float(np.max(np.abs(exact - expected))
                                                     / abs(FORCE[1]))},
           "sum_rule_rows": {"row_sums": prof.sum(axis=1), "expected": row_exp,
                             "max_rel_error": float(np.max(np.abs(prof.sum(axis=1) - row_exp))
                                                    / abs(FORCE[1]))}}
    szz = prof[..., 1]
    fields = {}
    try:
        p, info = constraint_field(res)
        run["field"] = info
        fields["fine"] = p
        for k in LEVELS:
            try:
                fields[f"rule_k{k}"] = block_rule(p, k)
            except (ValueError, ArithmeticError) as exc:
                fields[f"rule_k{k}"] = f"{type(exc).__name__}: {str(exc)[:160]}"
            fields[f"naive_k{k}"] = block_naive(p, k)
        fields["mean"] = _mean(p)
    except (PackingError, ValueError) as exc:
        run["field"] = {"error": str(exc)[:200]}
    pr = {}
    for name, f in fields.items():
        if isinstance(f, str):
            pr[name] = {"refused": f}
            continue
        out = predict(f, x0)
        t = rep.propagation_type(f)
        out["fraction_hyperbolic"] = float(np.mean(t == rep.HYPERBOLIC))
        pr[name] = out
    runs.append(run)
    dem.append(szz)
    preds.append(pr)
    print(f"seed {seed}: {res.protocol['wall_seconds']:.1f} s, sum rule "
          f"{run['sum_rule_plane']['max_rel_error']:.2e}, field {run.get('field')}, "
          + ", ".join(f"{k}: {v.get('method', 'refused')}" for k, v in pr.items()))
sim_seconds = time.time() - t0

# %% [markdown]
# ## Linearity: one replica at twice the load

# %%
linearity = None
if LINEARITY and dem:
    res2 = slab_response(N_GRAINS, FRICTION, seed=100, force=(0.0, 2 * FORCE[1]), width=WIDTH,
                         gravity=GRAVITY, force_tolerance=TOL)
    p2, _ = res2.binned(N_COLS, ROW_H, N_ROWS)
    linearity = {"l1_unit_profiles_2F_vs_F": l1(p2[..., 1], dem[0]),
                 "same_loaded_grain": bool(res2.loaded_grain == runs[0]["loaded_grain"])}

# %% [markdown]
# ## Comparison and verdicts

# %%
dem_arr = np.array(dem)  # (R, N_ROWS, N_COLS)
n_ok = dem_arr.shape[0]
x0 = N_COLS // 2
dem_width = np.array([widths(d, x0, ROW_H) for d in dem_arr])
depth_mid = ROW_H * (np.arange(N_ROWS) + 0.5)
#: Width of a uniform profile over the period: the wrap-around limit of sqrt(M2 / M0).
UNIFORM_WIDTH = WIDTH / math.sqrt(12.0)
#: Shallow rows: 1.. while the mean DEM width is below half the uniform limit (before the
#: response wraps round the period); the second verdict uses these rows only.
_w = dem_width.mean(axis=0) if n_ok else np.zeros(N_ROWS)
SHALLOW = slice(1, max(2, int(np.argmax(np.append(_w[1:], np.inf) >= 0.5 * UNIFORM_WIDTH)) + 1))


def spreads(rows):
    out = []
    for i in range(n_ok):
        others = np.delete(dem_arr, i, axis=0)
        out.append(l1(dem_arr[i], others.mean(axis=0), rows) if n_ok > 1 else math.nan)
    return out


spread = spreads(slice(1, None))
flat = [l1(d, np.ones_like(d)) for d in dem_arr]


def verdict(name: str, rows=slice(1, None)) -> dict:
    spread = spreads(rows)
    flat = [l1(d, np.ones_like(d), rows) for d in dem_arr]
    dist, refused = [], []
    for i in range(n_ok):
        pr = preds[i].get(name, {"refused": "no field"})
        if "profile" in pr:
            dist.append((i, l1(pr["profile"], dem_arr[i], rows)))
        else:
            refused.append(pr["refused"])
    rule = DEM_RULE
    if not dist:
        return {"verdict": "refused", "rule": rule, "refusals": refused[:2]}
    idx = [i for i, _ in dist]
    d = np.array([v for _, v in dist])
    excess = mean_se(d - np.array(spread)[idx])
    gain = mean_se(np.array(flat)[idx] - d)
    se_e = excess["se"] if math.isfinite(excess["se"]) else 0.0
    se_g = gain["se"] if math.isfinite(gain["se"]) else 0.0
    v = dem_class(excess["mean"], se_e, gain["mean"], se_g,
                  bool(d.mean() < np.mean(np.array(flat)[idx])), len(idx))
    pw = np.array([widths(np.maximum(preds[i][name]["profile"], 0.0), x0, ROW_H)
                   for i in idx])
    return {"verdict": v, "rule": rule, "rows": [rows.start, rows.stop],
            "replicas_compared": len(idx),
            "refused_replicas": len(refused), "l1": mean_se(d), "excess_over_spread": excess,
            "gain_over_flat": gain, "width_mean": pw.mean(axis=0),
            "refusals": refused[:2]}


names = ["fine"] + [f"rule_k{k}" for k in LEVELS] + [f"naive_k{k}" for k in LEVELS] + ["mean"]
verdicts = {name: verdict(name) for name in names} if n_ok else {}
verdicts_shallow = {name: verdict(name, SHALLOW) for name in names} if n_ok else {}
slope = float(np.polyfit(np.log(depth_mid[1:]), np.log(dem_width.mean(axis=0)[1:]), 1)[0]) \
    if n_ok else math.nan
slope_shallow = float(np.polyfit(np.log(depth_mid[SHALLOW]), np.log(_w[SHALLOW]), 1)[0]) \
    if n_ok and len(range(N_ROWS)[SHALLOW]) >= 2 else math.nan
for name, v in verdicts.items():
    print(f"{name:9s} {v['verdict']:16s} L1 {v.get('l1', {}).get('mean', math.nan):.3f} "
          f"refused {v.get('refused_replicas', n_ok)}")
for name, v in verdicts_shallow.items():
    print(f"shallow {name:9s} {v['verdict']:16s} L1 {v.get('l1', {}).get('mean', math.nan):.3f}")
print(f"DEM spread L1 {np.nanmean(spread):.3f}, flat L1 {np.mean(flat):.3f}, "
      f"width exponent {slope:.2f} (shallow rows {SHALLOW}: {slope_shallow:.2f})")

# %% [markdown]
# ## Figures

# %%
if n_ok:
    mpl = plt()
    fig, axes = mpl.subplots(1, 2, figsize=(10, 4))
    xs = (np.arange(N_COLS) - x0) * ROW_H
    mean_unit = np.mean([unit_rows(d) for d in dem_arr], axis=0)
    for j in range(1, N_ROWS, max(1, N_ROWS // 4)):
        axes[0].plot(xs, mean_unit[j], "-o", label=f"depth {depth_mid[j]:.1f}")
        for name, style in (("rule_k1", "--"), ("mean", ":")):
            ok = [unit_rows(p[name]["profile"])[j] for p in preds if "profile" in p.get(name, {})]
            if ok:
                axes[0].plot(xs, np.mean(ok, axis=0), style, color=axes[0].lines[-1].get_color())
    axes[0].set_xlabel("x - x_load (diameters)")
    axes[0].set_ylabel("unit-sum delta sigma_zz per column")
    axes[0].legend(fontsize=7)
    axes[1].errorbar(depth_mid, dem_width.mean(axis=0), yerr=dem_width.std(axis=0), fmt="o-",
                     label="DEM")
    for name, v in verdicts.items():
        if "width_mean" in v:
            axes[1].plot(depth_mid, v["width_mean"], "--", label=name)
    axes[1].set_xlabel("depth (diameters)")
    axes[1].set_ylabel("width sqrt(M2/M0)")
    axes[1].legend(fontsize=7)
    study.save_figure(fig, "profiles")

# %%
parameters = {"n_grains": N_GRAINS, "width": WIDTH, "replicas": REPLICAS, "friction": FRICTION,
              "gravity": GRAVITY, "force": FORCE, "force_tolerance": TOL, "n_cols": N_COLS,
              "row_height": ROW_H, "n_rows": N_ROWS, "levels": LEVELS,
              "units": "k_n = 1, mean diameter = 1, unit-disk mass = 1",
              "spread_se": SPREAD_SE, "flat_se": FLAT_SE}
results = {
    "runs": runs,
    "dem_profiles": dem_arr if n_ok else [],  # (replica, row, column) t_zz per column
    "dem_profiles_unit_mean": np.mean([unit_rows(d) for d in dem_arr], axis=0) if n_ok else [],
    "dem_width": {"depth": depth_mid, "mean": dem_width.mean(axis=0) if n_ok else [],
                  "sd": dem_width.std(axis=0) if n_ok else [], "log_slope": slope,
                  "uniform_limit": UNIFORM_WIDTH, "shallow_rows": [SHALLOW.start, SHALLOW.stop],
                  "log_slope_shallow": slope_shallow},
    "spread_l1": mean_se(spread) if n_ok > 1 else None,
    "flat_l1": mean_se(flat) if n_ok else None,
    "verdicts": verdicts,
    "verdicts_shallow": verdicts_shallow,
    "predictions": [{k: {kk: vv for kk, vv in v.items()} for k, v in pr.items()} for pr in preds],
    "linearity": linearity,
    "sum_rule_worst": {
        "plane": max((r["sum_rule_plane"]["max_rel_error"] for r in runs if "sum_rule_plane" in r),
                     default=math.nan),
        "rows": max((r["sum_rule_rows"]["max_rel_error"] for r in runs if "sum_rule_rows" in r),
                    default=math.nan)},
    "simulation_seconds": sim_seconds,
}
study.write(parameters, results)
