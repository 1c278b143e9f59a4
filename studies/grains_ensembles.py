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
# # Grain-level ensembles from packings (rgflow.grains)
#
# From packings of rough 2D grains (periodic brick lattice, perturbed lattices, Poisson and
# Lloyd-relaxed Voronoi networks; generators of ``studies/grains_flow.py``) to the constraint of
# every grain (paper eq. 2), the sign dilemma, and where these real-geometry ensembles flow under
# the RG (pool mode with the core engine, lattice mode on binned grids).
#
# Run: `python studies/grains_ensembles.py [--fast|--full]`.
# Time: 234 s in full mode (`elapsed_s` in the provenance of the committed result,
# commit 1083560, on the 2-core vm).

# %%
import numpy as np
from _common import Study, fmt, mean_se, plt
from grains_flow import KINDS, packings

from rgflow.grains import (
    PackingError,
    flow_report,
    frustration,
    grain_constraints,
    grain_ensemble,
    grain_grid,
    honeycomb_packing,
    rigidity_count,
    spatial_average_decay,
)

study = Study("grains_ensembles", "grain-level ensembles from packings")
SIZE = study.pick(24, 48)
REPLICAS = study.pick(2, 4)
POOL_GENERATIONS = study.pick(20, 40)
GRID_K = study.pick(3, 4)

# %% [markdown]
# ## Rigidity count and the paper's "equal results but of opposite sign"

# %%
rigidity = {}
for kind in KINDS:
    rc = rigidity_count(packings(kind, 0, 16))
    rigidity[kind] = {"grains": rc.n_grains, "contacts": rc.n_contacts,
                      "mean_coordination": rc.mean_coordination,
                      "critical_coordination": rc.critical_coordination, "verdict": rc.verdict}
    print(kind, rigidity[kind])

rng = np.random.default_rng(0)
worst = 0.0
n_geom = study.pick(5, 20)
for _ in range(n_geom):
    base = np.array([[0.0, 1.0], [-0.87, -0.5], [0.87, -0.5]])
    pk = honeycomb_packing(3, 4, bonds=base + 0.15 * rng.normal(size=(3, 2)),
                           contact_fraction=rng.uniform(0.3, 0.7, 3),
                           contact_offset=rng.uniform(-0.1, 0.1, 3))
    q = grain_constraints(pk).q
    worst = max(worst, float(np.max(np.abs(q[0::2] + q[1::2])) / np.max(np.abs(q[0::2]))))
lattice_sign_check = {"n_geometries": n_geom, "max_relative_sum": worst}
print("q_A + q_B relative:", worst)

# %% [markdown]
# ## Sign dilemma and the spatial average

# %%
signs, spatial = {}, {}
sizes = np.geomspace(2.5, 0.4 * SIZE, 6)
for kind in KINDS:
    pks = [packings(kind, s, SIZE) for s in range(REPLICAS)]
    qs = [grain_constraints(pk).q for pk in pks]
    fr = [frustration(pk, q) for pk, q in zip(pks, qs, strict=True)]
    signs[kind] = {attr: mean_se([getattr(f, attr) for f in fr]) for attr in (
        "nn_correlation_raw", "odd_loop_fraction", "frustrated_fraction", "signed_average")}
    if kind in ("perturbed-0.15", "voronoi"):
        scale = 1.0 if "voronoi" in kind else 1.65
        fit = spatial_average_decay(pks, qs, sizes * scale, n_windows=100, seed=1)
        shuffle = np.random.default_rng(2)
        ctrl = spatial_average_decay(pks, [q[shuffle.permutation(q.shape[0])] for q in qs],
                                     sizes * scale, n_windows=100, seed=1)
        spatial[kind] = {"exponent": fit.exponent, "exponent_error": fit.exponent_error,
                         "reduced_chi2": fit.reduced_chi2, "control_exponent": ctrl.exponent,
                         "control_exponent_error": ctrl.exponent_error}
    print(kind, {k: fmt(v) for k, v in signs[kind].items()}, spatial.get(kind))

# %% [markdown]
# ## RG flow of real-geometry ensembles

# %%
flows = {}
for kind in KINDS:
    reports = [flow_report(grain_ensemble(packings(kind, s, SIZE)), POOL_GENERATIONS,
                           label=kind, seed=3 + s) for s in range(REPLICAS)]
    flows[f"{kind}|pool"] = {
        "mode": "pool", "n_members": reports[0].n_members, "replicas": REPLICAS,
        "generations": POOL_GENERATIONS,
        "chi_initial": np.mean([r.chi[0] for r in reports], axis=0),
        "chi_final": np.mean([r.chi[-1] for r in reports], axis=0),
        "chi_median_final": mean_se([r.chi[-1][1] for r in reports]),
        "hyperbolic_initial": mean_se([r.hyperbolic_fraction[0] for r in reports]),
        "hyperbolic_final": mean_se([r.hyperbolic_fraction[-1] for r in reports]),
        "verdicts": [r.verdict for r in reports],
    }
    for sign in ("raw", "even"):
        try:
            grids = [grain_grid(packings(kind, s, SIZE), GRID_K, signs=sign)
                     for s in range(REPLICAS)]
        except PackingError as exc:
            flows[f"{kind}|lattice-{sign}"] = {"mode": "lattice", "error": str(exc)}
            continue
        rep = flow_report(grids, 2 * GRID_K - 2, label=kind, mode="lattice")
        flows[f"{kind}|lattice-{sign}"] = {
            "mode": "lattice", "signs": sign, "n_members": rep.n_members,
            "chi_initial": rep.chi[0], "chi_final": rep.chi[-1],
            "hyperbolic_initial": rep.hyperbolic_fraction[0],
            "hyperbolic_final": rep.hyperbolic_fraction[-1], "verdicts": [rep.verdict]}
    for key in [k for k in flows if k.startswith(kind)]:
        f = flows[key]
        print(key, f.get("verdicts"), f.get("error", ""),
              np.round(f.get("chi_final", []), 3))

# %%
pyplot = plt()
fig, ax = pyplot.subplots(figsize=(5, 3.2))
for kind in KINDS:
    r = flow_report(grain_ensemble(packings(kind, 0, SIZE)), POOL_GENERATIONS, seed=3)
    ax.plot(r.chi[:, 1], label=kind, lw=1)
    ax.fill_between(np.arange(r.chi.shape[0]), r.chi[:, 0], r.chi[:, 2], alpha=0.15)
ax.set_xlabel("generation (pool)")
ax.set_ylabel("chi (median, 10-90 %)")
ax.legend(fontsize=6)
fig.tight_layout()
study.save_figure(fig, "chi_flow")

# %%
pool_flows = {k: v for k, v in flows.items() if k.endswith("|pool")}
text = (f"pool, {POOL_GENERATIONS} generations, {REPLICAS} packings of ~{2 * SIZE**2} grains: "
        + "; ".join(f"{k.split('|')[0]}: chi median {fmt(v['chi_median_final'], 2)}, "
                    f"hyperbolic {fmt(v['hyperbolic_initial'], 2)} -> "
                    f"{fmt(v['hyperbolic_final'], 2)}, verdicts {sorted(set(v['verdicts']))}"
                    for k, v in pool_flows.items()))
all_v = sorted({v for f in pool_flows.values() for v in f["verdicts"]})
summary = {"text": text, "verdict": "new: real-geometry ensembles flow to " + ", ".join(all_v)
           + " (pool); lattice mode: see flows"}
print(text)
study.write({"size": SIZE, "replicas": REPLICAS, "pool_generations": POOL_GENERATIONS,
             "grid_k": GRID_K, "kinds": KINDS},
            {"rigidity": rigidity, "lattice_sign_check": lattice_sign_check, "signs": signs,
             "spatial_average": spatial, "flows": flows, "flow_summary": summary})
