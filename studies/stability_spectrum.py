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
# # Stability spectrum: growth rates of perturbations of the fixed points and laws
#
# Growth rate per generation of the log median of an observable (distance to the invariant
# set, width, mean offset) for kicked ensembles (`rgflow.stability.growth_rates`), with its
# standard error over replicas, the N vs N/4 trusted horizon and the linear-regime rule.
# Part A: d = 3 FPA with random frames under `random_direction` joining at N = 4096, 16384,
# 65536 and two kicks.  Part B: two single-step routes (fresh parents from the kicked law;
# fresh pairs from the evolved pool population with many normals).  Part C: a table over
# fixed points x perturbations x schedules, with a verdict by rule.  Part D: the exact
# symmetries that make some entries one measurement (`symbolic.symmetries`).
# Run: `python studies/stability_spectrum.py [--fast|--full]`.

# %%
from __future__ import annotations

import math

import numpy as np
from _common import Study, jsonable

import rgflow as rg
from rgflow import verdicts as vd
from rgflow.stability import (
    HORIZON_Z,
    fresh_parent_rate,
    growth_rates,
    replica_seed,
)
from symbolic.symmetries import SCHEDULES, schedule_symmetries

study = Study("stability_spectrum", __doc__ or "")
SEED = 20261218
#: Two rates agree iff |r1 - r2| <= AGREE_Z sqrt(se1^2 + se2^2).
AGREE_Z = 3.0
#: A rate's verdict: rgflow.verdicts.rate_verdict (its rule: RATE_VERDICT_RULE there).
verdict = vd.rate_verdict
VERDICT_RULE = vd.RATE_VERDICT_RULE


def agree(a: dict, b: dict) -> bool:
    """Rule AGREE_Z applied to two {rate, rate_error} dicts."""
    return bool(abs(a["rate"] - b["rate"]) <= AGREE_Z * math.hypot(a["rate_error"],
                                                                   b["rate_error"]))


def summarise(ds) -> list[dict]:
    return [{
        "kick": float(k), "rate": float(ds.rate[i]), "rate_error": float(ds.rate_error[i]),
        "window": [int(ds.window_start[i]), int(ds.window_stop[i])],
        "horizon": int(ds.horizon[i]),
        "agrees_with_smallest_kick": bool(ds.agrees_with_smallest_kick[i]),
        "verdict": verdict(float(ds.rate[i]), float(ds.rate_error[i])),
    } for i, k in enumerate(ds.kick.values)]


# %% [markdown]
# ## A. d = 3 FPA with random frames, `random_direction` joining

# %%
SIZES = study.pick((4096, 16384), (4096, 16384, 65536))
KICKS_A = (1e-8, 1e-5)
GEN_A = study.pick(40, 70)
REPL_A = study.pick(3, 4)
WINDOW_A = (20, GEN_A)
part_a = {}
for n in SIZES:
    ds = growth_rates(3, "fpa_random_axes", "random_direction", list(KICKS_A), n=n,
                      generations=GEN_A, replicas=REPL_A, seed=SEED, observable="distance",
                      window=WINDOW_A)
    part_a[str(n)] = {"kicks": summarise(ds), "linear": bool(ds.linear),
                      "linear_rule": ds.attrs["linear_rule"],
                      "horizon_rule": ds.attrs["horizon_rule"], "rate_rule": ds.attrs["rate_rule"],
                      "log_observable": ds.log_observable.values}
    for row in part_a[str(n)]["kicks"]:
        print(f"N = {n:6d} kick {row['kick']:.0e}: rate {row['rate']:+.4f} +- "
              f"{row['rate_error']:.4f} /gen, window {row['window']}, horizon {row['horizon']}, "
              f"{row['verdict']}")
    print(f"  linear (rule): {part_a[str(n)]['linear']}")
rates_a = [r for n in SIZES for r in part_a[str(n)]["kicks"]]
spread_a = {
    "min": min(r["rate"] for r in rates_a), "max": max(r["rate"] for r in rates_a),
    "independent_of_n_and_kick": all(agree(a, b) for a in rates_a for b in rates_a),
    "rule": f"all pairs agree within {AGREE_Z:g} combined standard errors",
}
print(f"spread over N and kick: {spread_a['min']:+.4f} .. {spread_a['max']:+.4f}; "
      f"independent of N and kick (rule): {spread_a['independent_of_n_and_kick']}")

# %% [markdown]
# ## A2. More replicas and a larger pool (full mode): is the rate N-dependent?

# %%
part_a2 = {}
if not study.fast:
    for n in (4096, 16384, 65536, 262144):
        ds = growth_rates(3, "fpa_random_axes", "random_direction", [KICKS_A[0]], n=n,
                          generations=GEN_A, replicas=8, seed=SEED + 1, observable="distance",
                          window=WINDOW_A)
        part_a2[str(n)] = summarise(ds)[0]
        row = part_a2[str(n)]
        print(f"A2 N = {n:6d}: rate {row['rate']:+.4f} +- {row['rate_error']:.4f} /gen, "
              f"window {row['window']}, horizon {row['horizon']}")

# %% [markdown]
# ## B. Independent single-step routes
#
# (i) fresh parents drawn from the kicked law, joined once (`fresh_parent_rate`); this sees
# the kicked law's own shape, not yet the growing one.  (ii) the pool population at a
# generation past the transient, joined once with many fresh random normals: the average of
# the one-step log ratio over the law of normals, where the pool takes one normal per
# generation.

# %%
N_B = SIZES[-1]
NORMALS_B = study.pick(8, 32)
fresh = fresh_parent_rate(3, "fpa_random_axes", "random_direction", KICKS_A[0], n=N_B,
                          normals=NORMALS_B, seed=SEED, observable="distance")
G_EVOLVED = (WINDOW_A[0] + 5, (WINDOW_A[0] + GEN_A) // 2, GEN_A - 5)
rng = np.random.default_rng(np.random.SeedSequence([SEED, 5]))


def median_distance_fpa(rows: np.ndarray) -> float:
    return float(np.median(np.sqrt(2.0 * rg.isotropic_fraction(rg.rows_to_p(rows)))))


def one_step_log_ratio(parents: np.ndarray) -> float:
    """Mean over NORMALS_B fresh random normals of log(median child / median parent)."""
    p_par = rg.rows_to_p(parents)
    d_par = median_distance_fpa(parents)
    out = []
    for _ in range(NORMALS_B):
        vec = rng.standard_normal(3)
        a, b = rng.integers(0, N_B, N_B), rng.integers(0, N_B, N_B)
        joined = rg.combine(p_par[a], p_par[b], vec / np.linalg.norm(vec))
        out.append(math.log(median_distance_fpa(rg.canonical_rows(rg.p_to_rows(joined)))
                            / d_par))
    return float(np.mean(out))


# one value per (replica, generation): the population-to-population spread is in the error
values = []
for r in range(REPL_A):
    kept: dict[int, np.ndarray] = {}
    rg.run_pool(3, "fpa_random_axes", N_B, G_EVOLVED[-1], seed=replica_seed(SEED, 99, r),
                schedule="random_direction", eps=KICKS_A[0], progress=False,
                on_generation=lambda g, rows, kept=kept: kept.__setitem__(g, rows.copy())
                if g in G_EVOLVED else None)
    values.extend(one_step_log_ratio(kept[g]) for g in G_EVOLVED)
evolved = {"rate": float(np.mean(values)),
           "rate_error": float(np.std(values, ddof=1) / math.sqrt(len(values))),
           "generations": G_EVOLVED, "replicas": REPL_A, "normals": NORMALS_B, "n": N_B}
pool_ref = part_a[str(N_B)]["kicks"][0]
part_b = {
    "kicked_law_single_step": fresh,
    "evolved_law_single_step": evolved,
    "pool_rate": pool_ref,
    "kicked_law_agrees_with_pool": agree(fresh, pool_ref),
    "evolved_law_agrees_with_pool": agree(evolved, pool_ref),
    "rule": f"agree iff |r1 - r2| <= {AGREE_Z:g} sqrt(se1^2 + se2^2)",
}
print(f"single step, kicked law: {fresh['rate']:+.4f} +- {fresh['rate_error']:.4f}; evolved law "
      f"(generations {G_EVOLVED}): {evolved['rate']:+.4f} +- {evolved['rate_error']:.4f}; pool "
      f"{pool_ref['rate']:+.4f} +- {pool_ref['rate_error']:.4f}")
print(f"agree with the pool (rule): kicked {part_b['kicked_law_agrees_with_pool']}, evolved "
      f"{part_b['evolved_law_agrees_with_pool']}")

# %% [markdown]
# ## C. Table: fixed point x perturbation x schedule
#
# Kicks: `eps` for the width and the distance to the set (noise around the base); a mean
# `isotropic` / `offset` part with a narrow cloud (`eps` 1e-8, far below every kick) for
# the distance to the set carried by a mean transverse offset; the mean `angle` / `offset`
# for the offset observable (distance of the median projector from the unkicked base).  Two
# kicks three decades apart, so that the linear rule can be applied.
#
# Caveat (measured): for `eps` kicks of a point the distance to the set falls with the width
# until the cloud has collapsed onto its mean, whose distance ~ eps / sqrt(N) is a finite-N
# plateau; with few replicas the N vs N/4 rule does not always cut it (the plateau level
# varies from replica to replica), so these rows are fitted on generations 1..8, before the
# plateau (N = 8192: the width reaches eps / sqrt(N) after about ln(sqrt N) / 0.35 = 13
# generations).

# %%
N_C = study.pick(2048, 8192)
GEN_C = study.pick(16, 30)
REPL_C = study.pick(3, 4)
CASES = [
    # (dim, fixed point, ensemble, observable, kick parameter, kicks, fixed params); the
    # kick parameter None is the default of rgflow.stability.KICK_PARAMETERS
    (2, "pressureless", "near_pressureless", "width", None, (1e-6, 1e-3), {}),
    (2, "pressureless", "near_pressureless", "distance", None, (1e-6, 1e-3), {}),
    (2, "pressureless", "near_pressureless", "offset", None, (1e-5, 1e-2), {"eps": 1e-8}),
    (2, "fpa_lab", "near_fpa", "width", None, (1e-6, 1e-3), {}),
    (2, "fpa_lab", "near_fpa", "distance", None, (1e-6, 1e-3), {}),
    (2, "fpa_lab", "near_fpa", "distance", "isotropic", (1e-5, 1e-2), {"eps": 1e-8}),
    (2, "fpa_lab", "near_fpa", "offset", None, (1e-5, 1e-2), {"eps": 1e-8}),
    (2, "fpa_rotated", "near_fpa", "width", None, (1e-6, 1e-3), {"angle": 0.4}),
    (2, "fpa_rotated", "near_fpa", "distance", "isotropic", (1e-5, 1e-2),
     {"angle": 0.4, "eps": 1e-8}),
    (2, "fpa_random_axes", "fpa_random_axes", "distance", None, (1e-6, 1e-3), {}),
    (2, "fpa_random_axes", "fpa_random_axes", "distance", "isotropic", (1e-5, 1e-2), {}),
    (3, "pressureless", "near_pressureless", "width", None, (1e-6, 1e-3), {}),
    (3, "pressureless", "near_pressureless", "distance", None, (1e-6, 1e-3), {}),
    (3, "pressureless", "near_pressureless", "distance", "offset", (1e-5, 1e-2), {"eps": 1e-8}),
    (3, "fpa", "near_fpa", "width", None, (1e-6, 1e-3), {}),
    (3, "fpa", "near_fpa", "distance", None, (1e-6, 1e-3), {}),
    (3, "fpa", "near_fpa", "distance", "isotropic", (1e-5, 1e-2), {"eps": 1e-8}),
    (3, "fpa_random_frames", "fpa_random_axes", "distance", None, (1e-8, 1e-5), {}),
    (3, "fpa_random_frames", "fpa_random_axes", "distance", "isotropic", (1e-8, 1e-5), {}),
]
SCHEDULES_C = ("alternating", "random_axis", "random_direction")
table = []
for dim, label, ensemble, observable, kick_parameter, kicks, fixed in CASES:
    for schedule in SCHEDULES_C:
        if dim == 3 and schedule == "random_axis":
            continue
        # eps-kicked distance of a point: fit before the finite-N plateau (see above)
        plateau = observable == "distance" and kick_parameter is None and "random" not in label
        ds = growth_rates(dim, ensemble, schedule, list(kicks), n=N_C, generations=GEN_C,
                          replicas=REPL_C, seed=SEED, observable=observable,
                          kick_parameter=kick_parameter, window=(1, 8) if plateau else None,
                          **fixed)
        rows = summarise(ds)
        table.append({"dim": dim, "fixed_point": label, "ensemble": ensemble,
                      "observable": observable, "kick_parameter": ds.attrs["kick_parameter"],
                      "schedule": schedule, "params": fixed,
                      "linear": bool(ds.linear), "kicks": rows,
                      "verdict_smallest_kick": rows[0]["verdict"]})
        print(f"d={dim} {label:17s} {observable:8s} {ds.attrs['kick_parameter']:9s} "
              f"{schedule:16s} " + "; ".join(
            f"{r['kick']:.0e}: {r['rate']:+.4f}+-{r['rate_error']:.4f}" for r in rows)
            + f"  linear {bool(ds.linear)}  {rows[0]['verdict']}")

# %% [markdown]
# ## D. Symmetries that make entries one measurement (exact)

# %%
symmetry = {f"d2_{s}": schedule_symmetries(2, s) for s in SCHEDULES}
if not study.fast:
    for s in ("alternating", "random_direction"):
        symmetry[f"d3_{s}"] = schedule_symmetries(3, s)
for key, entry in symmetry.items():
    for cmp in entry["trivial_comparisons"]:
        print(f"{key}: {cmp['a']} ~ {cmp['b']} by {cmp['map']} (orthogonal {cmp['orthogonal']})")

# %%
study.write(
    {"seed": SEED, "sizes": SIZES, "kicks_a": KICKS_A, "generations_a": GEN_A,
     "replicas_a": REPL_A, "window_a": WINDOW_A, "n_c": N_C, "generations_c": GEN_C,
     "replicas_c": REPL_C, "verdict_rule": VERDICT_RULE, "horizon_z": HORIZON_Z},
    jsonable({"part_a_d3_fpa_random_frames_random_direction": part_a, "spread_a": spread_a,
              "part_a2_replicas_8": part_a2,
              "part_b_single_step": part_b, "table": table, "symmetries": symmetry}),
)
