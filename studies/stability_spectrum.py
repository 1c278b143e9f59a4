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
# standard error over replicas, the trusted horizon (`rgflow.trust`: N vs N/4 of the
# observable and of the whole law, and the genealogy bound of heavy-tailed laws) and the
# linear-regime rule.  Part A: d = 3 FPA with random frames under `random_direction` joining
# at N = 4096, 16384, 65536 and two kicks; its frame law is heavy-tailed, so the pool's
# horizon is the genealogy bound (about log2 N - 8) and the asymptotic pool rate is read past
# it (pool-limited by rule).  Part A3: the tree route (`rgflow.stability.tree_rates`: no
# resampling, no shared ancestry) decides the verdict.  Part B: two single-step routes (fresh
# parents from the kicked law; fresh pairs from the evolved pool population with many
# normals).  Part C: a table over fixed points x perturbations x schedules, with a verdict by
# rule (the tree route where the pool's horizon is the genealogy bound).  Part D: the exact
# symmetries that make some entries one measurement (`symbolic.symmetries`).  Part E: the
# broad laws of row P19n, unkicked: does each hold its width (a fixed law), flow to a point,
# or leave its set (`rgflow.stability.law_rates`, verdict `rgflow.verdicts.law_verdict`).
# Run: `python studies/stability_spectrum.py [--fast|--full]`.

# %%
from __future__ import annotations

import math

import numpy as np
from _common import Study, jsonable

import rgflow as rg
from rgflow import verdicts as vd
from rgflow.stability import (
    fresh_parent_rate,
    growth_rates,
    law_rates,
    replica_seed,
    tree_law_rates,
    tree_rates,
)
from rgflow.stability.table import TABLE_RULE, TREE_GENERATIONS, TREE_MEMBERS, stability_table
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
        "window_trusted": bool(ds.window_trusted[i]),
        "horizon": int(ds.horizon[i]),
        "horizon_parts": {part: int(ds[f"horizon_{part}"][i])
                          for part in ("distance", "law", "genealogy")},
        "horizon_limited_by": str(ds.horizon_limited_by[i].values),
        "agrees_with_smallest_kick": bool(ds.agrees_with_smallest_kick[i]),
        "replicas": int(ds.attrs["replicas"]),
        "verdict": verdict(float(ds.rate[i]), float(ds.rate_error[i]),
                           bool(ds.window_trusted[i]), int(ds.attrs["replicas"])),
    } for i, k in enumerate(ds.kick.values)]


def summarise_tree(ds) -> dict:
    return {"route": "tree", "kick": float(ds.attrs["kick"]), "rate": float(ds.rate),
            "rate_error": float(ds.rate_error), "window_trusted": True,
            "window": [int(ds.window_start), int(ds.window_stop)],
            "members_final": int(ds.members[-1]), "generations": int(ds.attrs["generations"]),
            "replicas": int(ds.attrs["replicas"]), "dropped": int(ds.dropped.sum()),
            "log_observable": ds.log_observable.values.mean(axis=0),
            "verdict": verdict(float(ds.rate), float(ds.rate_error),
                               replicas=int(ds.attrs["replicas"]))}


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
    # the window lies past the genealogy bound: fitted anyway (cut_at_horizon=False), each
    # rate's verdict is then pool-limited by rule; part A3 gives the verdict
    ds = growth_rates(3, "fpa_random_axes", "random_direction", list(KICKS_A), n=n,
                      generations=GEN_A, replicas=REPL_A, seed=SEED, observable="distance",
                      window=WINDOW_A, cut_at_horizon=False)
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
                          window=WINDOW_A, cut_at_horizon=False)
        part_a2[str(n)] = summarise(ds)[0]
        row = part_a2[str(n)]
        print(f"A2 N = {n:6d}: rate {row['rate']:+.4f} +- {row['rate_error']:.4f} /gen, "
              f"window {row['window']}, horizon {row['horizon']}")

# %% [markdown]
# ## A3. The tree route: no resampling, so no genealogy bound
#
# `tree_rates` joins 2^G M fresh draws in disjoint pairs (one random normal per generation),
# so that every generation is an exact sample of the map's law.  Its rate on [6, G] is the
# verdict; the pool's rate on the same window, at each N, is compared with it (the pool's
# window lies past its genealogy bound, so agreement says whether the pool's shared ancestry
# matters for this observable).

# %%
G_TREE = study.pick(11, 14)
M_TREE = study.pick(128, 256)
REPL_TREE = study.pick(3, 4)
WINDOW_TREE = (6, G_TREE)
part_a3 = {"tree": {}, "pool_same_window": {}}
for i, kick in enumerate(KICKS_A):
    tr = tree_rates(3, "fpa_random_axes", "random_direction", kick, generations=G_TREE,
                    members=M_TREE, replicas=REPL_TREE, seed=SEED + 10 + i, window=WINDOW_TREE)
    part_a3["tree"][f"{kick:g}"] = summarise_tree(tr)
    row = part_a3["tree"][f"{kick:g}"]
    print(f"A3 tree kick {kick:.0e}: rate {row['rate']:+.4f} +- {row['rate_error']:.4f} /gen on "
          f"{row['window']} ({row['members_final']} members at g = {G_TREE}): {row['verdict']}")
for n in SIZES:
    ds = growth_rates(3, "fpa_random_axes", "random_direction", [KICKS_A[0]], n=n,
                      generations=G_TREE, replicas=REPL_A, seed=SEED + 2, observable="distance",
                      window=WINDOW_TREE, cut_at_horizon=False)
    part_a3["pool_same_window"][str(n)] = summarise(ds)[0]
tree_ref = part_a3["tree"][f"{KICKS_A[0]:g}"]
part_a3["pool_agrees_with_tree"] = {
    n: agree(row, tree_ref) for n, row in part_a3["pool_same_window"].items()}
part_a3["kicks_agree"] = agree(*part_a3["tree"].values())
part_a3["rule"] = (f"tree verdict: rgflow.verdicts.rate_verdict; agree iff |r1 - r2| <= "
                   f"{AGREE_Z:g} sqrt(se1^2 + se2^2)")
for n, row in part_a3["pool_same_window"].items():
    print(f"A3 pool N = {n:>6s} on {row['window']}: {row['rate']:+.4f} +- {row['rate_error']:.4f}"
          f" (horizon {row['horizon']}, {row['horizon_limited_by']}); agrees with the tree: "
          f"{part_a3['pool_agrees_with_tree'][n]}")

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
# `rgflow.stability.stability_table` (cases `TABLE_CASES`, rule `TABLE_RULE`; the command
# line's `rgflow stability` is the same call).  Kicks: `eps` for the width and the distance
# to the set (noise around the base); a mean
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
#: the tree route of the table: to the physical range (g = 24 in d = 2, 22 in d = 3: 1.7e7
#: and 4.2e6 grains per block) in the full study, one run of 64 members, its error the
#: jackknife over members (rgflow.stability.table.TREE_GENERATIONS, TREE_MEMBERS)
G_TREE_C = study.pick(10, None)
tab = stability_table(n=N_C, generations=GEN_C, replicas=REPL_C, seed=SEED,
                      tree_generations=G_TREE_C)
table = []
for i in range(tab.sizes["row"]):
    r = tab.isel(row=i)

    def num(name, r=r):
        return r[name].item()

    kicks = [{"kick": num("kick"), "rate": num("pool_rate"), "rate_error": num("pool_rate_error"),
              "window": [num("window_start"), num("window_stop")] if num("route") == "pool"
              else None, "window_trusted": True, "horizon": num("horizon"),
              "horizon_limited_by": num("horizon_limited_by"), "replicas": REPL_C},
             {"kick": num("kick_large"), "rate": num("rate_large_kick"),
              "rate_error": num("rate_error_large_kick"), "window_trusted": True,
              "replicas": REPL_C}]
    entry = {"dim": num("dim"), "fixed_point": num("fixed_point"),
             "perturbation": num("perturbation"), "observable": num("observable"),
             "kick_parameter": num("kick_parameter"), "schedule": num("schedule"),
             "linear": bool(num("linear")), "kicks": kicks,
             "verdict_smallest_kick": num("verdict"), "verdict_route": num("route")}
    if num("route") == "tree":
        entry["tree"] = {"route": "tree", "kick": num("kick"), "rate": num("rate"),
                         "rate_error": num("rate_error"), "window_trusted": True,
                         "window": [num("window_start"), num("window_stop")],
                         "replicas": num("verdict_replicas"),
                         "error": "jackknife over groups of members (replicas: the groups)",
                         "generations": G_TREE_C or TREE_GENERATIONS[num("dim")],
                         "members_final": TREE_MEMBERS,
                         "grains": num("grains")}
    table.append(entry)
    print(f"d={entry['dim']} {entry['fixed_point']:17s} {entry['perturbation']:22s} "
          f"{entry['schedule']:16s} " + "; ".join(
              f"{k['kick']:.0e}: {k['rate']:+.4f}+-{k['rate_error']:.4f}" for k in kicks)
          + f"  linear {entry['linear']}  {entry['verdict_smallest_kick']} ({num('route')}"
          + (f" {num('rate'):+.4f}+-{num('rate_error'):.4f}" if num("route") == "tree" else "")
          + ")")

# %%
# the table at a glance: fixed point x perturbation x schedule, colour = rate, mark = verdict
from rgflow.plot import plot_stability_table  # noqa: E402  (figures after the numbers)

fig, _ = plot_stability_table(tab)
study.save_figure(fig, "table")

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

# %% [markdown]
# ## E. The broad laws of row P19n: fixed law, flow to a point, or leaving the set?
#
# Unkicked laws by the tree route (`tree_law_rates`: no resampling, so no genealogy bound on
# these heavy-tailed laws): the growth rate of the log median pair distance (the projector
# distance between independent members: a width with no reference point, so no estimator
# bias; the chart spread grows near the degenerate charts of the d = 3 lab-aligned FPA point
# while the population contracts onto it, and the width to the median constraint drifts by
# 0.002/gen on the exact d = 2 Cauchy law as the member count falls), of the chart spread,
# of the width to the median constraint and of the distances to the FPA and pressureless
# sets.  Verdict: `rgflow.verdicts.law_verdict` on the pair distance (a named view of
# `rate_verdict`, Student-t
# over the replicas), and `rate_verdict` on each distance.  The pool's `law_rates` on its own
# trusted window are recorded beside it (its horizon is the genealogy bound, about log2 N - 8).

# %%
G_E = study.pick(9, 12)
# a 'fixed law' needs |rate| + t se <= 0.01/gen: M = 1024 members at g = 12 and 6 replicas
# give se ~ 0.001 on the d = 2 Cauchy law (t = 4.03)
M_E = study.pick(128, 1024)
REPL_E = study.pick(3, 6)
N_E = study.pick(4096, 16384)
LAWS = {
    "gaussian": ("gaussian", {}),
    "fpa_random_axes(iso=0.3,eps=0.3)": ("fpa_random_axes", {"isotropic": 0.3, "eps": 0.3}),
    "fpa_random_axes(iso=0,eps=0)": ("fpa_random_axes", {"isotropic": 0.0, "eps": 0.0}),
    "near_pressureless(eps=0.5)": ("near_pressureless", {"eps": 0.5}),
}
laws = []
for dim in (2, 3):
    for label, (ensemble, params) in LAWS.items():
        for schedule in ("alternating", "random_direction"):
            ds = tree_law_rates(dim, ensemble, schedule, generations=G_E, members=M_E,
                                replicas=REPL_E, seed=SEED, **params)
            obs = {str(o): {"rate": float(ds.rate.sel(observable=o)),
                            "rate_error": float(ds.rate_error.sel(observable=o)),
                            "final": float(ds.final.sel(observable=o)),
                            "window": [int(ds.window_start),
                                       int(ds.window_stop.sel(observable=o))],
                            "verdict": verdict(float(ds.rate.sel(observable=o)),
                                               float(ds.rate_error.sel(observable=o)),
                                               replicas=REPL_E)}
                   for o in ds.observable.values}
            pool = law_rates(dim, ensemble, schedule, n=N_E, generations=G_E,
                             replicas=REPL_E, seed=SEED, **params)
            spread = obs["pair_distance"]
            entry = {"dim": dim, "law": label, "ensemble": ensemble, "params": params,
                     "schedule": schedule, "route": "tree", "members_final": M_E,
                     "generations": G_E, "replicas": REPL_E, "observables": obs,
                     "log_observable": {str(o): ds.log_observable.sel(observable=o).values
                                        for o in ds.observable.values},
                     "law_verdict": vd.law_verdict(
                         spread["rate"], spread["rate_error"],
                         width_final=obs["distance_median"]["final"], replicas=REPL_E),
                     "pool": {"n": N_E, "horizon": int(pool.horizon),
                              "horizon_limited_by": str(pool.horizon_limited_by.values),
                              "window": [int(pool.window_start), int(pool.window_stop)],
                              "rates": {str(o): [float(pool.rate.sel(observable=o)),
                                                 float(pool.rate_error.sel(observable=o))]
                                        for o in pool.observable.values}}}
            laws.append(entry)
            dfpa = obs["distance_fpa"]
            print(f"E d={dim} {label:34s} {schedule:16s} pair distance {spread['rate']:+.4f}+-"
                  f"{spread['rate_error']:.4f} on {spread['window']} -> {entry['law_verdict']}; "
                  f"distance to FPA {dfpa['rate']:+.4f}+-{dfpa['rate_error']:.4f} "
                  f"{dfpa['verdict']} (final {dfpa['final']:.3g}); pool horizon "
                  f"{entry['pool']['horizon']}")

# %%
study.write(
    {"seed": SEED, "sizes": SIZES, "kicks_a": KICKS_A, "generations_a": GEN_A,
     "replicas_a": REPL_A, "window_a": WINDOW_A, "n_c": N_C, "generations_c": GEN_C,
     "replicas_c": REPL_C, "verdict_rule": VERDICT_RULE, "table_rule": TABLE_RULE,
     "law_verdict_rule": vd.LAW_VERDICT_RULE, "tree": [G_TREE, M_TREE, REPL_TREE],
     "n_e": N_E, "generations_e": G_E, "members_e": M_E, "replicas_e": REPL_E},
    jsonable({"part_a_d3_fpa_random_frames_random_direction": part_a, "spread_a": spread_a,
              "part_a2_replicas_8": part_a2, "part_a3_tree": part_a3,
              "part_b_single_step": part_b, "table": table, "symmetries": symmetry,
              "laws": laws}),
)
