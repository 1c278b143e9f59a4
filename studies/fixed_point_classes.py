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
# # The three fixed-point classes and their analytic stability
#
# Paper, "Renormalisation of Stress Constraints": (1) constant fixed points, (2) pressureless
# fixed points, "linearly stable to fluctuations in d = 2", (3) Fixed Principal Axes (FPA),
# "neutrally stable with respect to the perturbation of small isotropic parts ... in d = 2".
#
# Exact results from ``symbolic``: invariance identities of every class (every normal, d = 2, 3)
# and the second-order ensemble recursion (``symbolic.stability``): per join the covariance of
# iid block perturbations halves (spread x 1/sqrt 2) and the mean moves by ``K_a : C``; the
# accumulated transverse drift says whether an ensemble centred on the set stays on it.
#
# Run: `python studies/fixed_point_classes.py [--fast|--full]` (both modes identical).
# Time: 50 s in full mode (`elapsed_s` in the provenance of the committed result,
# commit 1083560, on the 2-core vm).

# %%
import numpy as np
import sympy as sp
from _common import Study, plt

from symbolic.fixed_points import FINDINGS, invariance_table
from symbolic.stability import (
    accumulated_drift,
    expand_join,
    stability_summary,
    standard_charts,
    symbolic_covariance,
)

study = Study("fixed_point_classes", "fixed-point classes and analytic stability")

# %% [markdown]
# ## Invariance identities (True = the residual is the zero polynomial)

# %%
table = invariance_table()
for key, row in table.items():
    print(key, row)
all_hold = {name: all(row[name] for row in table.values())
            for name in next(iter(table.values()))}
print("hold for every d and normal:", all_hold)

# %% [markdown]
# ## Second-order ensemble stability

# %%
summary = stability_summary()
verdicts = {}
for name in ("d2_pressureless", "d2_fpa", "d3_pressureless", "d3_fpa"):
    res = summary[name]
    linear_half = all(v["linear_is_half_identity"] for v in res["per_step"].values())
    verdicts[name] = {
        "linear_part_is_half_identity": linear_half,
        "spread_factor_per_step": res["spread_factor_per_step"],
        "transverse_coordinates": res["transverse_coordinates"],
        "types": {k: {"accumulated_transverse": v.get("accumulated_transverse"),
                      "per_step_transverse": v.get("per_step_transverse"),
                      "verdict": v["verdict"]} for k, v in res["types"].items()},
    }
    print(f"--- {name}: linear part I/2 at every normal: {linear_half}")
    for kind, v in verdicts[name]["types"].items():
        print(f"   {kind:10s} {v['accumulated_transverse']}  {v['verdict']}")

# %% [markdown]
# ## The d = 2 mean recursion, FPA with an isotropic perturbation and pressureless
# $m_{n+1} = m_n + K_{a_n} : C_0 / 2^n$ with unit variance in the perturbed coordinate
# (FPA base $q^* = (a, -a, b)$ with $a = 1$, $b = 0$).

# %%
charts = standard_charts()
trajectories = {}
for name, kind_index in (("d2_fpa", 0), ("d2_pressureless", 0)):
    ch = charts[name]
    cov = sp.zeros(ch.n_coords, ch.n_coords)
    cov[kind_index, kind_index] = 1
    subs = {sp.Symbol("a", real=True): 1, sp.Symbol("b", real=True): 0}
    m, traj = 0.0, [0.0]
    for step in range(12):
        drift = expand_join(ch, step % 2).drift(cov)[ch.transverse[0]]
        m += float(sp.sympify(drift).subs(subs)) / 2**step
        traj.append(m)
    acc = accumulated_drift(ch, cov)[ch.transverse[0]]
    trajectories[name] = {"mean_transverse": traj,
                          "accumulated_exact": str(sp.sympify(acc).subs(subs))}
    print(name, np.round(traj, 4), "limit", trajectories[name]["accumulated_exact"])

pyplot = plt()
fig, ax = pyplot.subplots(figsize=(5, 3.2))
for name, t in trajectories.items():
    ax.plot(t["mean_transverse"], "o-", ms=3, label=f"{name} (limit {t['accumulated_exact']})")
ax.set_xlabel("join (x, y, x, ...)")
ax.set_ylabel("mean transverse coordinate / variance")
ax.legend(fontsize=7)
fig.tight_layout()
study.save_figure(fig, "mean_recursion")

# %%
study.write(
    {"charts": {k: summary[k]["base_rows"] for k in verdicts}, "cycle": "x first"},
    {
        "invariance": table,
        "invariance_all_hold": all_hold,
        "stability": verdicts,
        "d2_trajectories": trajectories,
        "findings": FINDINGS,
        "general_covariance_symbol": str(symbolic_covariance(2)),
    },
)
