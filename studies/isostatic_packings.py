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
# # Packings at the isostatic limit, d = 2 and 3 (issue 33)
#
# Periodic packings of polydisperse frictional disks (d = 2) and spheres (d = 3) made by
# `rgflow.packings.simulate` (protocol v3: compress past the target, then decompress down a
# ladder of pressures, each rung balanced to the force tolerance; module docstring).  One run
# per (d, friction, seed) gives a packing at every rung of its ladder (`rung_packings`), so the
# pressures come from one decompression path, as in the compression-decompression studies of
# O'Hern et al. (PRE 68, 011306 (2003)).
#
# Measured: the coordination z (rattlers removed: d = 2 fewer than two contacts and the
# network pruning of `assemble_packing`; d = 3 fewer than three contacts, recursively) against
# the measured pressure p, replicas over seeds.  Checked, each by a rule of `_rules.py` that can
# fail:
#
# 1. frictionless packings: z - 2d against p is a power law with exponent 1/2
#    (`sqrt_scaling_verdict`, fit of log(z - 2d) on log p);
# 2. every friction: z0 = lim_{p -> 0} z from the fit z = z0 + a sqrt(p); at friction 0 it is
#    compared with z_c = 2d and at the largest friction with z_c = d + 1 (`z0_verdict`).
#
# A run that does not reach its target (`NotConvergedError`) keeps the rungs it balanced; the
# pressures reached are recorded, and a fit over fewer than two decades is "undecided".
#
# **Time budget.**  `--fast` (d = 2: 100 disks, d = 3: 100 spheres, frictions 0 and 10, two
# seeds, target 1e-4 from 1e-2, at most 1 500 000 steps a run): measured 25 minutes on this
# 2-core machine shared with other work (load average about 7): d = 2 runs 52-183 s, d = 3
# runs 225-310 s.  Only the frictionless d = 2 runs reached 1e-4; the others stopped at the
# step budget between 2.8e-4 and 3.9e-4 (the last decompression step of a near-jamming
# packing tends to unjam it, and it re-densifies by slow creep; see rgflow.packings.simulate),
# so their fits span about 1.5 decades and the rules say "undecided".  `--full` (400 disks /
# 500 spheres, frictions 0, 0.01, 0.1, 1, 10, 100, four seeds, 4 000 000 steps a run) is 48
# runs of up to 15-30 minutes each at this machine's shared speed (400 disks: about 5 000
# steps/s; 500 spheres: about 900 steps/s), i.e. a day: not run.  It needs, first, a protocol
# that reaches 1e-4 at large friction (the open part of issue 33).
#
# **Resumable**: every finished run is appended to `<out>/isostatic_packings_runs.json`
# (keyed by its parameters); a rerun with the same parameters skips them.
#
# Run: `nice python studies/isostatic_packings.py [--fast|--full] [--out DIR]`.

# %%
import json
import math
import time

import numpy as np
from _common import Study, plt
from _rules import SQRT_RULE, Z0_RULE, sqrt_scaling_verdict, z0_verdict

from rgflow.errors import NotConvergedError
from rgflow.packings import simulate

study = Study("isostatic_packings", "frictional packings near the isostatic limit, d = 2 and 3")
SIZES = study.pick({2: 100, 3: 100}, {2: 400, 3: 500})
FRICTIONS = study.pick([0.0, 10.0], [0.0, 0.01, 0.1, 1.0, 10.0, 100.0])
SEEDS = study.pick([1, 2], [1, 2, 3, 4])
TARGET = study.pick(1e-4, 1e-5)
TOP = 1e-2  # the ladder starts at 1e-2 (simulate's default top_pressure)
MAX_STEPS = study.pick(1_500_000, 4_000_000)
DIMS = (2, 3)
params = {"sizes": SIZES, "frictions": FRICTIONS, "seeds": SEEDS, "target": TARGET,
          "top_pressure": TOP, "max_steps": MAX_STEPS, "dims": list(DIMS),
          "sqrt_rule": SQRT_RULE, "z0_rule": Z0_RULE}

# %% [markdown]
# ## The runs (resumable)

# %%
cache_path = study.out / "isostatic_packings_runs.json"
cache = json.loads(cache_path.read_text()) if cache_path.exists() else {}


def run_key(dim, mu, seed):
    return f"d{dim}_mu{mu:g}_s{seed}_n{SIZES[dim]}_p{TARGET:g}_t{TOP:g}_m{MAX_STEPS}"


def one_run(dim, mu, seed):
    rungs = []
    t = time.perf_counter()
    error = None
    try:
        final = simulate(SIZES[dim], mu, TARGET, seed=seed, dim=dim,
                         top_pressure=TOP, max_steps=MAX_STEPS,
                         rung_packings=rungs)
        rungs.append(final)
    except NotConvergedError as exc:
        error = str(exc)
    points = [{"p": float(pk.provenance["measured_pressure"]), "z": float(pk.mean_coordination),
               "grains": int(pk.n_grains), "rattlers": int(pk.n_rattlers),
               "worst_balance": float(pk.provenance["worst_balance"])} for pk in rungs]
    return {"dim": dim, "friction": mu, "seed": seed, "n": SIZES[dim], "points": points,
            "converged": error is None, "error": error,
            "seconds": round(time.perf_counter() - t, 1)}


for dim in DIMS:
    for mu in FRICTIONS:
        for seed in SEEDS:
            key = run_key(dim, mu, seed)
            if key in cache:
                continue
            cache[key] = one_run(dim, mu, seed)
            cache_path.write_text(json.dumps(cache))
            r = cache[key]
            print(f"d={dim} mu={mu:g} seed={seed}: {len(r['points'])} pressures, lowest "
                  f"{min((q['p'] for q in r['points']), default=math.nan):.3g}, converged "
                  f"{r['converged']}, {r['seconds']} s", flush=True)

# %% [markdown]
# ## Fits and verdicts
#
# Per (d, friction): the rungs of the replicas are grouped by ladder position (the rung
# pressures are the same for every seed), giving mean p and mean z +- SE over the seeds that
# balanced that rung.  Frictionless: weighted least squares of log(z - 2d) on log p (SE of
# log(z - 2d) by error propagation).  Every friction: weighted z = z0 + a sqrt(p).


# %%
def grouped(runs):
    by = {}
    for r in runs:
        for k, q in enumerate(r["points"]):
            by.setdefault(k, []).append(q)
    out = []
    for k in sorted(by):
        z = np.array([q["z"] for q in by[k]])
        p = np.array([q["p"] for q in by[k]])
        se = float(z.std(ddof=1) / math.sqrt(z.size)) if z.size > 1 else math.nan
        out.append({"p": float(p.mean()), "z": float(z.mean()), "z_se": se, "n": int(z.size)})
    return out


def weighted_fit(x, y, se):
    """Least squares y = c0 + c1 x with weights 1 / se^2; coefficients, their SE, chi^2."""
    x, y, se = map(np.asarray, (x, y, se))
    w = 1.0 / se**2
    A = np.stack([np.ones_like(x), x], axis=1)
    cov = np.linalg.inv(A.T @ (A * w[:, None]))
    c = cov @ (A.T @ (w * y))
    chi2 = float(np.sum(w * (y - A @ c) ** 2))
    return c, np.sqrt(np.diag(cov)), chi2


def analyse(dim, mu, pts):
    pts = [q for q in pts if math.isfinite(q["z_se"]) and q["z_se"] > 0]
    res = {"dim": dim, "friction": mu, "points": pts}
    if len(pts) < 2:
        res.update(decades=0.0, z0=math.nan, z0_se=math.nan, verdict_z0="open")
        return res
    p = np.array([q["p"] for q in pts])
    z = np.array([q["z"] for q in pts])
    se = np.array([q["z_se"] for q in pts])
    decades = float(np.log10(p.max() / p.min()))
    (z0, a), (z0_se, a_se), chi2 = weighted_fit(np.sqrt(p), z, se)
    res.update(decades=decades, z0=float(z0), z0_se=float(z0_se), a=float(a), chi2=chi2,
               dof=len(pts) - 2)
    z_c = 2 * dim if mu == 0 else (dim + 1 if mu == max(FRICTIONS) else None)
    if z_c is not None:
        res["z_c"] = z_c
        res["verdict_z0"] = z0_verdict(float(z0), float(z0_se), z_c, decades)
    if mu == 0:
        excess = z - 2 * dim
        ok = excess > 0
        if ok.sum() >= 2:
            (la, beta), (la_se, beta_se), chi2b = weighted_fit(
                np.log(p[ok]), np.log(excess[ok]), se[ok] / excess[ok])
            res.update(beta=float(beta), beta_se=float(beta_se), beta_chi2=chi2b,
                       verdict_sqrt=sqrt_scaling_verdict(float(beta), float(beta_se),
                                                         decades, int(ok.sum())))
        else:
            res["verdict_sqrt"] = "open"
    return res


analyses = []
for dim in DIMS:
    for mu in FRICTIONS:
        runs = [cache[run_key(dim, mu, s)] for s in SEEDS]
        a = analyse(dim, mu, grouped(runs))
        a["runs"] = [{k: r[k] for k in ("seed", "converged", "error", "seconds")} for r in runs]
        a["lowest_pressure"] = min((q["p"] for r in runs for q in r["points"]), default=math.nan)
        analyses.append(a)
        print(f"d={dim} mu={mu:g}: z0 = {a['z0']:.3f} +- {a['z0_se']:.2g} over "
              f"{a['decades']:.2f} decades; z0 verdict {a.get('verdict_z0', '-')}; "
              f"sqrt verdict {a.get('verdict_sqrt', '-')}"
              + (f" (beta {a['beta']:.3f} +- {a['beta_se']:.2g})" if "beta" in a else ""))

# %%
pyplot = plt()
fig, axes = pyplot.subplots(1, 2, figsize=(9, 3.6))
for ax, dim in zip(axes, DIMS, strict=True):
    for a in (a for a in analyses if a["dim"] == dim):
        if not a["points"]:
            continue
        p = np.array([q["p"] for q in a["points"]])
        z = np.array([q["z"] for q in a["points"]])
        z_iso = 2 * dim if a["friction"] == 0 else dim + 1
        ax.errorbar(p, z - z_iso, yerr=[q["z_se"] for q in a["points"]], marker="o",
                    label=f"mu = {a['friction']:g} (z_iso = {z_iso})")
    ax.set_xscale("log")
    ax.set_yscale("symlog", linthresh=0.05)
    ax.set_xlabel("p / k_n")
    ax.set_ylabel("z - z_iso")
    ax.set_title(f"d = {dim}")
    ax.legend(fontsize=7)
study.save_figure(fig, "z_excess")

# %%
study.write(params, {"analyses": analyses,
                     "run_seconds": {k: v["seconds"] for k, v in cache.items()}})
