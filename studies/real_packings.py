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
# # Real packings: LAMMPS frictional disks against the theory (issue 26)
#
# Periodic 2-D packings of polydisperse frictional disks simulated with LAMMPS
# (`rgflow.packings.simulate`, protocol in its module docstring), with replicas:
#
# 1. isostaticity: mean coordination z (rattlers removed) against friction (0.01 to the rough
#    limit) and pressure; the P6 row of CLAIMS becomes a measurement of *simulations* (not the
#    paper's experiment), verdict by :func:`p6_verdict`;
# 2. the grain constraint of eq. 2 (`rgflow.grains.grain_constraints`, loop-force sign
#    convention of `rgflow.grains.constraints`) against the measured Love-Weber stress, per
#    grain and per coarse cell, against a control (the constraint of another grain / of a
#    shuffled assignment of grains to cells); verdict by :func:`constraint_verdict`;
# 3. the RG flow of the measured-geometry constraint field (pool, `from_array`; lattice mode
#    on binned grids), verdicts by the replica rule of `rgflow.grains.replica_flow_report`.
#
# A replica that does not converge (`NotConvergedError`) or that the engine stops
# (`EngineError`: an unstable run) is recorded in `runs` with its error and left out.
# Packings are reproducible: a seed gives the same packing in every run.
#
# **Shared runs.**  One `simulate` run per (friction, seed) decompresses from 1e-2 k_n down a
# ladder to the lowest pressure (protocol v4); the balanced packing of every rung is kept
# (`rung_packings`), so every friction is measured at every pressure of the ladder from one
# path (as in O'Hern et al., PRE 68, 011306 (2003)).  A run that stops (`NotConvergedError`,
# or its time budget `MAX_SECONDS`) keeps the rungs it balanced and is recorded with its error.
# The P6 extrapolation uses the three lowest pressures of the rough limit (the rule's three
# pressures: the sqrt(p) form is tested where it is closest to the limit).
#
# **Time budget** (full mode, 2-core machine): 15 runs of 250 disks (five frictions, three
# seeds) from 1e-2 down to 1e-4 k_n (five rungs), each at most `MAX_SECONDS` = 240 s, plus the
# size check (2 runs of 600 disks to the middle rung, 1e-3, each at most 300 s) and the
# analysis: at most about 75 minutes; expected 40-120 s a run on the shared machine (400 disks
# at friction 10 reach 1e-4 in 114 s at load 6), so about 30 minutes in all (`elapsed_s` in
# the result's provenance).  Trade-offs: five frictions and three seeds (not seven and four)
# keep the study within that time on a machine shared with the other studies; a run that
# needs more than its budget loses its lowest rungs (recorded in `runs`), instead of the study
# running without bound.
#
# Run: `python studies/real_packings.py [--fast|--full] [--out DIR]`.

# %%
import math
import time

import numpy as np
from _common import Study, mean_se, plt
from _rules import (
    ALIGNMENT_RULE,
    CONSTRAINT_RULE,
    P6_RULE,
    alignment_class,
    constraint_class,
    p6_verdict,
)

import rgflow
from rgflow.errors import NotConvergedError
from rgflow.grains import (
    PackingError,
    grain_constraints,
    grain_ensemble,
    grain_grid,
    local_pool_iteration,
    replica_flow_report,
)
from rgflow.grains.ground_state import exact_signs
from rgflow.packings import constraint_residual, fit_constraint, love_weber_stress
from rgflow.packings.simulate import ladder, simulate
from rgflow.packings.stress import cell_index, coarse_stress, coarse_sum

study = Study("real_packings", "LAMMPS frictional-disk packings against the grain constraint")
N_GRAINS = study.pick(150, 250)
REPLICAS = study.pick(2, 3)
FRICTIONS = study.pick([0.01, 10.0], [0.01, 0.1, 1.0, 10.0, 100.0])
#: Top and bottom of the decompression ladder (rungs by factors of at most sqrt(10)).
TOP_PRESSURE = 1e-2
LOWEST_PRESSURE = study.pick(10**-2.5, 1e-4)
PRESSURES = ladder(LOWEST_PRESSURE, TOP_PRESSURE, math.sqrt(10.0))
#: Wall-time budget of one run (seconds): the rungs balanced within it are kept.
MAX_SECONDS = study.pick(60.0, 240.0)
#: Size check of the rough-limit coordination: grains, replicas and time budget of a run, to
#: the middle rung of the ladder.
SIZE_CHECK = study.pick(None, {"n_grains": 600, "replicas": 2, "max_seconds": 300.0})
POOL_GENERATIONS = study.pick(12, 24)
GRID_K = 2
CELL_SIDES = [2, 4]
SIM = {"polydispersity": 0.2, "force_tolerance": 1e-2, "pressure_tolerance": 0.05,
       "top_pressure": TOP_PRESSURE, "max_steps": study.pick(400_000, 2_000_000)}


def rung_key(pressure: float) -> float:
    """The ladder pressure a packing was balanced at (its rung), from its provenance."""
    return min(PRESSURES, key=lambda p: abs(math.log(pressure / p)))


def constraint_verdict(measured, control) -> dict:
    """Verdict of the constraint test from replica medians of the residual and its control:
    ``_rules.constraint_class`` (rule ``_rules.CONSTRAINT_RULE``, shared with the claims N15
    and N16), applied per friction and per scale."""
    m = np.asarray(measured, dtype=float)
    c = np.asarray(control, dtype=float)
    d = mean_se(c - m)
    ms, cs = mean_se(m), mean_se(c)
    se = d["se"] if math.isfinite(d["se"]) else math.inf
    verdict = constraint_class(d["mean"], se, ms["mean"], cs["mean"])
    return {"measured": ms, "control": cs, "difference": d, "verdict": verdict}


# %% [markdown]
# ## Simulations

# %%
runs = []
t0 = time.time()
for mu in FRICTIONS:
    for rep in range(REPLICAS):
        seed = 1000 * rep + 7
        rungs: list = []
        error = None
        try:
            rungs.append(simulate(N_GRAINS, mu, PRESSURES[-1], seed=seed,
                                  max_seconds=MAX_SECONDS, rung_packings=rungs, **SIM))
        except NotConvergedError as exc:  # also EngineError (LAMMPS stopped the run)
            error = exc
            print(type(exc).__name__, mu, seed, str(exc)[:200])
        for pk in rungs:
            prov = pk.provenance
            p_rung = rung_key(prov.get("rung_pressure", prov["target_pressure"]))
            runs.append({"friction": mu, "pressure": p_rung, "seed": seed, "packing": pk})
            print(f"mu={mu:<6g} p={p_rung:<8.3g} seed={seed:<5d} z={pk.mean_coordination:.3f} "
                  f"rattlers={pk.n_rattlers} steps={pk.provenance['steps']}")
        reached = {r["pressure"] for r in runs if r["friction"] == mu and r["seed"] == seed}
        for p_rung in PRESSURES:
            if p_rung not in reached:
                runs.append({"friction": mu, "pressure": p_rung, "seed": seed,
                             "error": str(error) if error else "rung not balanced",
                             "error_type": type(error).__name__ if error else "NotConverged"})
print(f"simulations: {time.time() - t0:.0f} s")

# %% [markdown]
# ## 1. Coordination against friction and pressure

# %%
coordination = {}
for pressure in PRESSURES:
    for mu in sorted({r["friction"] for r in runs if r["pressure"] == pressure}):
        sel = [r for r in runs if r["pressure"] == pressure and r["friction"] == mu
               and "packing" in r]
        z = [r["packing"].mean_coordination for r in sel]
        coordination[f"mu={mu:g}|p={pressure:g}"] = {
            "friction": mu, "pressure": pressure, "z": mean_se(z),
            # a rung is balanced within 25 % of its nominal pressure: the fit takes the measured
            "measured_pressure": mean_se([r["packing"].provenance["measured_pressure"]
                                          for r in sel]),
            "rattler_fraction": mean_se([r["packing"].n_rattlers / N_GRAINS for r in sel]),
            "converged": len(sel),
            "failed": sum(1 for r in runs if r["pressure"] == pressure and r["friction"] == mu
                          and "error" in r)}
for key, v in coordination.items():
    print(key, f"z = {v['z']['mean']:.3f} +- {v['z']['se']:.3f}", v["converged"])

# rough limit: the largest friction; extrapolate z to zero pressure with z = z0 + a sqrt(p)
# (the leading correction above isostaticity) when two pressures were run, else report z
mu_rough = max(FRICTIONS)
pts = [(coordination[f"mu={mu_rough:g}|p={p:g}"]["measured_pressure"]["mean"],
        coordination[f"mu={mu_rough:g}|p={p:g}"]["z"]) for p in PRESSURES
       if f"mu={mu_rough:g}|p={p:g}" in coordination]
# the three lowest pressures (the P6 rule's chi^2 has one degree of freedom)
pts = sorted((p, z) for p, z in pts if z["n"] > 0)[:3]
fit_check = None
if len(pts) >= 2:
    sq = np.sqrt([p for p, _ in pts])
    zs = np.array([z["mean"] for _, z in pts])
    ses = np.array([z["se"] for _, z in pts])
    A = np.stack([np.ones_like(sq), sq], axis=1)
    coef = np.linalg.lstsq(A, zs, rcond=None)[0]
    # error propagation of the two-point (or least-squares) fit, replica SEs independent
    J = np.linalg.pinv(A)
    z0, z0_se = float(coef[0]), float(np.sqrt(np.sum((J[0] * ses) ** 2)))
    extrapolation = f"z = z0 + a sqrt(p), least squares over the {len(pts)} lowest pressures"
    if len(pts) >= 3:
        # Can the sqrt(p) form fail?  Its residuals in units of the replica SEs (chi^2 with
        # len - 2 degrees of freedom), and the zero-pressure value of the other simple form,
        # z linear in p, as the size of the model choice.
        resid = (zs - A @ coef) / np.where(ses > 0, ses, np.inf)
        B = np.stack([np.ones_like(sq), sq**2], axis=1)
        z0_linear = float(np.linalg.lstsq(B, zs, rcond=None)[0][0])
        fit_check = {"chi2": float(np.sum(resid**2)), "dof": len(pts) - 2,
                     "z0_linear_in_p": z0_linear,
                     "model_shift": abs(z0_linear - z0),
                     "points": [{"pressure": p, "z": z} for p, z in pts]}
elif pts:
    z0, z0_se = pts[0][1]["mean"], pts[0][1]["se"]
    extrapolation = f"none (one pressure, p = {pts[0][0]:g})"
else:
    z0 = z0_se = math.nan
    extrapolation = "none"

# size check: the rough limit at the middle pressure with SIZE_CHECK["n_grains"] grains
size_check = None
if SIZE_CHECK:
    p_low = sorted(PRESSURES)[len(PRESSURES) // 2]
    z_big = []
    for rep in range(SIZE_CHECK["replicas"]):
        try:
            pk = simulate(SIZE_CHECK["n_grains"], mu_rough, p_low, seed=1000 * rep + 7,
                          max_seconds=SIZE_CHECK["max_seconds"], **SIM)
        except NotConvergedError as exc:
            print(type(exc).__name__, "size check", str(exc)[:200])
            continue
        z_big.append(pk.mean_coordination)
        print(f"size check N={SIZE_CHECK['n_grains']} mu={mu_rough:g} p={p_low:g} "
              f"z={pk.mean_coordination:.3f} ({pk.provenance['wall_seconds']:.1f} s)")
    small = coordination.get(f"mu={mu_rough:g}|p={p_low:g}", {}).get("z")
    big = mean_se(z_big)
    size_check = {"friction": mu_rough, "pressure": p_low, "n_grains": SIZE_CHECK["n_grains"],
                  "z": big, "z_small": small, "n_small": N_GRAINS,
                  "difference": (big["mean"] - small["mean"]) if small else None,
                  "difference_se": (math.hypot(big["se"], small["se"])
                                    if small and math.isfinite(big["se"]) else None)}
verdict_p6, _ = p6_verdict(z0, z0_se, fit_check, size_check)
rule_p6 = P6_RULE
p6 = {"friction": mu_rough, "z0": z0, "z0_se": z0_se, "extrapolation": extrapolation,
      "verdict": verdict_p6, "rule": rule_p6, "fit_check": fit_check, "size_check": size_check,
      "note": "LAMMPS simulations of frictional disks, not the paper's experiment"}
print("P6:", p6)

# %% [markdown]
# ## 2. The grain constraint against the measured stress

# %%
rng = np.random.default_rng(11)


def residuals(pk) -> dict:
    """Median residuals per grain and per coarse cell, with their controls."""
    q = grain_constraints(pk).q
    sig = love_weber_stress(pk)
    r_grain = constraint_residual(q, sig)
    perm = rng.permutation(pk.n_grains)
    out = {"grain": float(np.nanmedian(r_grain)),
           "grain_control": float(np.nanmedian(constraint_residual(q[perm], sig)))}
    signs = exact_signs(pk).signs[:, None, None]  # coherent ("even") signs for cell sums
    for n_side in CELL_SIDES:
        idx = cell_index(pk, n_side)
        s_cell = coarse_stress(pk, n_side)
        q_cell = coarse_sum(q * signs, idx, n_side**2)
        q_ctrl = coarse_sum((q * signs)[rng.permutation(pk.n_grains)], idx, n_side**2)
        out[f"cell{n_side}"] = float(np.nanmedian(constraint_residual(q_cell, s_cell)))
        out[f"cell{n_side}_control"] = float(np.nanmedian(constraint_residual(q_ctrl, s_cell)))
    return out


constraint = {}
for pressure in PRESSURES:
    for mu in sorted({r["friction"] for r in runs if r["pressure"] == pressure}):
        sel = [r for r in runs if r["pressure"] == pressure and r["friction"] == mu
               and "packing" in r]
        if len(sel) < 2:
            continue
        res = [residuals(r["packing"]) for r in sel]
        z = mean_se([r["packing"].mean_coordination for r in sel])
        entry = {"friction": mu, "pressure": pressure, "z_minus_3": z["mean"] - 3.0}
        for scale in ["grain"] + [f"cell{n}" for n in CELL_SIDES]:
            entry[scale] = constraint_verdict([x[scale] for x in res],
                                              [x[f"{scale}_control"] for x in res])
        constraint[f"mu={mu:g}|p={pressure:g}"] = entry
        print(f"mu={mu:<6g} p={pressure:<6g} z-3={entry['z_minus_3']:.3f} " + "  ".join(
            f"{s}: {entry[s]['measured']['mean']:.3f} vs {entry[s]['control']['mean']:.3f} "
            f"({entry[s]['verdict']})" for s in ["grain"] + [f"cell{n}" for n in CELL_SIDES]))

# %% [markdown]
# ## 3. RG flow of the measured-geometry constraint field

# %%
flows = {}
for mu in (min(FRICTIONS), max(FRICTIONS)):
    sel = [r["packing"] for r in runs if r["pressure"] == PRESSURES[0] and r["friction"] == mu
           and "packing" in r]
    if len(sel) < 2:
        continue
    pools = [grain_ensemble(pk) for pk in sel]
    rep = replica_flow_report(pools, POOL_GENERATIONS, label=f"mu={mu:g}", seed=5)
    flows[f"mu={mu:g}|pool"] = {
        "mode": "pool", "generations": POOL_GENERATIONS, "n_members": rep.n_members,
        "chi_initial_median": np.median(rep.chi[:, 0, :], axis=0),
        "chi_final_median": np.median(rep.chi[:, -1, :], axis=0),
        "verdict": rep.verdict, "per_replica": list(rep.per_replica),
        "agreement": rep.agreement, "firm": rep.firm, "summary": rep.summary()}
    print(rep.summary())
    try:
        grids = [grain_grid(pk, GRID_K, signs="even") for pk in sel]
        rep_l = replica_flow_report(grids, 2 * GRID_K, label=f"mu={mu:g}", mode="lattice")
        flows[f"mu={mu:g}|lattice"] = {
            "mode": "lattice", "k": GRID_K, "chi_final_median": np.median(rep_l.chi[:, -1, :],
                                                                           axis=0),
            "verdict": rep_l.verdict, "per_replica": list(rep_l.per_replica),
            "agreement": rep_l.agreement, "firm": rep_l.firm, "summary": rep_l.summary()}
        print(rep_l.summary())
    except PackingError as exc:
        flows[f"mu={mu:g}|lattice"] = {"mode": "lattice", "error": str(exc)}
        print("lattice:", exc)

# %% [markdown]
# ## 3b. Measured-stress effective constraint under coarse-graining against the RG prediction
#
# Fine cells: the 4 x 4 sub-cells of the box; their measured stress (`coarse_stress`) and their
# constraint (sum of the grains' q with coherent "even" signs).  The RG prediction for a block
# of 2 x 2 fine cells (generation 2 of the lattice mode, joins along x then y) and for the whole
# box (generation 4) is the lattice-mode join of the fine constraints.  Two comparisons, block
# size by block size: (a) the residual |q_RG : Sigma_block| / (|q_RG| |Sigma_block|) of the
# predicted constraint against the block's measured stress; (b) the alignment |cos| between
# q_RG and the constraint fitted to the measured stresses of the block's fine cells
# (`fit_constraint`: the constraint those stresses obey best; with one loading this is a proxy
# of the block's measured constraint).  Controls: the same with the fine cells' constraints
# shuffled among cells before joining.  Verdict rule: :func:`constraint_verdict` on (a), and
# for (b) ``_rules.alignment_class`` ("aligned" if the mean |cos| exceeds the control's by
# more than ``_rules.CONSTRAINT_SE`` SE).


# %%
def block_comparison(pk, n_fine: int = 4) -> dict:
    q = grain_constraints(pk).q
    signs = exact_signs(pk).signs[:, None, None]
    idx = cell_index(pk, n_fine)
    q_fine = coarse_sum(q * signs, idx, n_fine**2).reshape(n_fine, n_fine, 1, 2, 2)
    s_fine = coarse_stress(pk, n_fine).reshape(n_fine, n_fine, 2, 2)
    perm = rng.permutation(n_fine**2)
    q_shuf = q_fine.reshape(n_fine**2, 1, 2, 2)[perm].reshape(q_fine.shape)
    gens = local_pool_iteration(rgflow.q_to_p(q_fine), 4, mode="lattice")
    gens_c = local_pool_iteration(rgflow.q_to_p(q_shuf), 4, mode="lattice")
    out = {}
    for gen, block in ((2, 2), (4, 4)):
        q_rg = rgflow.p_to_q(gens[gen])[..., 0, :, :]
        q_rc = rgflow.p_to_q(gens_c[gen])[..., 0, :, :]
        nb = n_fine // block
        res, res_c, cos, cos_c = [], [], [], []
        for i in range(nb):
            for j in range(nb):
                sub = s_fine[i * block:(i + 1) * block, j * block:(j + 1) * block]
                s_block = sub.reshape(-1, 2, 2).mean(axis=0)
                res.append(float(constraint_residual(q_rg[i, j], s_block)))
                res_c.append(float(constraint_residual(q_rc[i, j], s_block)))
                q_fit, _ = fit_constraint(sub.reshape(-1, 2, 2))
                for target, qq in ((cos, q_rg[i, j]), (cos_c, q_rc[i, j])):
                    target.append(abs(float(np.sum(q_fit * qq))) / float(np.linalg.norm(qq)))
        out[f"block{block}"] = {"residual": float(np.mean(res)),
                                "residual_control": float(np.mean(res_c)),
                                "alignment": float(np.mean(cos)),
                                "alignment_control": float(np.mean(cos_c))}
    return out


blocks = {}
for mu in (min(FRICTIONS), max(FRICTIONS)):
    sel = [r["packing"] for r in runs if r["pressure"] == PRESSURES[0] and r["friction"] == mu
           and "packing" in r]
    if len(sel) < 2:
        continue
    comp = [block_comparison(pk) for pk in sel]
    entry = {}
    for b in ("block2", "block4"):
        entry[b] = constraint_verdict([c[b]["residual"] for c in comp],
                                      [c[b]["residual_control"] for c in comp])
        al = mean_se([c[b]["alignment"] - c[b]["alignment_control"] for c in comp])
        se = al["se"] if math.isfinite(al["se"]) else math.inf
        entry[b]["alignment"] = mean_se([c[b]["alignment"] for c in comp])
        entry[b]["alignment_control"] = mean_se([c[b]["alignment_control"] for c in comp])
        entry[b]["alignment_verdict"] = alignment_class(al["mean"], se)
    blocks[f"mu={mu:g}"] = entry
    print(f"mu={mu:g}", {b: (round(e["measured"]["mean"], 3), round(e["control"]["mean"], 3),
                            e["verdict"], round(e["alignment"]["mean"], 3),
                            round(e["alignment_control"]["mean"], 3), e["alignment_verdict"])
                        for b, e in entry.items()})

# %%
pyplot = plt()
fig, ax = pyplot.subplots(figsize=(5, 3.2))
for pressure in PRESSURES:
    keys = [k for k, v in coordination.items() if v["pressure"] == pressure and v["z"]["n"]]
    mus = [coordination[k]["friction"] for k in keys]
    ax.errorbar(mus, [coordination[k]["z"]["mean"] for k in keys],
                yerr=[coordination[k]["z"]["se"] or 0 for k in keys], marker="o", lw=1,
                label=f"p = {pressure:g} k_n")
ax.axhline(3, color="k", lw=0.5, ls="--")
ax.axhline(4, color="k", lw=0.5, ls=":")
ax.set_xscale("log")
ax.set_xlabel("friction coefficient")
ax.set_ylabel("z (rattlers removed)")
ax.legend(fontsize=7)
fig.tight_layout()
study.save_figure(fig, "z_friction")

# %%
engine = next((r["packing"].provenance for r in runs if "packing" in r), {})
study.write(
    {"n_grains": N_GRAINS, "replicas": REPLICAS, "frictions": FRICTIONS, "pressures": PRESSURES,
     "lowest_pressure": LOWEST_PRESSURE, "max_seconds": MAX_SECONDS, "simulate": SIM,
     "cell_sides": CELL_SIDES,
     "pool_generations": POOL_GENERATIONS, "grid_k": GRID_K,
     "engine": engine.get("engine"), "engine_version": engine.get("engine_version"),
     "protocol": engine.get("protocol"),
     "seeds": sorted({r["seed"] for r in runs})},
    {"coordination": coordination, "p6": p6, "constraint": constraint, "flows": flows,
     "blocks": blocks,
     "constraint_rule": CONSTRAINT_RULE,
     "alignment_rule": ALIGNMENT_RULE,
     "p6_rule": P6_RULE,
     "runs": [{k: v for k, v in r.items() if k != "packing"}
              | ({"z": r["packing"].mean_coordination,
                  "steps": r["packing"].provenance["steps"],
                  "measured_pressure": r["packing"].provenance["measured_pressure"],
                  "worst_balance": r["packing"].provenance["worst_balance"]}
                 if "packing" in r else {}) for r in runs],
     "not_done": "the point-load response (issue 26 item 6)"},
)
