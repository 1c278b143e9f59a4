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
# `rgflow.packings.simulate` (protocol v4: compress past the target, then decompress down a
# ladder of pressures under a Berendsen barostat, each rung balanced to the force tolerance;
# module docstring).  One run per (d, friction, seed) gives a packing at every rung of its
# ladder (`rung_packings`), so the pressures come from one decompression path, as in the
# compression-decompression studies of O'Hern et al. (PRE 68, 011306 (2003)).  These are
# statements about simulated packings of a few hundred grains, not about the RG map.
#
# Measured: the coordination z against the measured pressure p, replicas over seeds, rattlers
# removed.  Rattlers: frictional grains with fewer than two (d = 2) or three (d = 3) contacts,
# recursively (the packing's own pruning); frictionless grains with fewer than d + 1 contacts,
# recursively (a frictionless grain with d contacts or fewer cannot be in stable balance: the
# standard count of O'Hern et al.), both recorded for every packing.  Checked, each by a rule of
# `_rules.py` that can fail:
#
# 1. frictionless packings: z - z_iso(N') against p is a power law with exponent 1/2
#    (`sqrt_scaling_verdict`, weighted fit of log(z - z_iso) on log p), with the finite-size
#    isostatic value z_iso(N') = 2d - 2(d - 1)/N' of a periodic packing of N' non-rattlers
#    (N_c = d(N' - 1) + 1 contacts: Goodrich, Liu and Nagel, PRL 109, 095704 (2012)), on the
#    rungs at least `FLOOR_CONTACTS` contacts above it (below, the finite-size floor: z - z_iso
#    comes in steps of 2 / N', and a few hundred grains reach it near 1e-4);
# 2. every friction: z0 = lim_{p -> 0} z from the weighted fit z = z0 + a sqrt(p), with its
#    standard error; at friction 0 compared with the counted z_c = 2d and at the largest
#    friction with z_c = d + 1 (`z0_verdict`: |z0 - z_c| <= 0.1 + 2 se over >= 2 decades);
# 3. a size check at friction 0 and at the largest friction: the same runs with `SMALL`
#    grains, the difference of the two z0 with its combined se (the claims P1, P3, P5 read it:
#    `studies/claims/marginally_rigid.py`).
#
# **Static or flowing?**  Force balance to 1 % with the pressure on target does not tell a
# static packing from a slow collapse along floppy modes under the barostat.  The protocol (v5)
# accepts only states that pass the Maxwell count of a rigid periodic packing
# (`rgflow.packings.simulate.maxwell_bound`: frictionless z >= z_iso(N'), frictional
# z >= (d + 1) - 2 (d - 1) / (d N')); the study checks it again on every state it reads
# (`maxwell_bound` here, counted per rung as `hypostatic` and left out of every fit), so that
# runs of an older protocol cannot slip in.  The check fires where it should: under v4,
# frictionless disks (400, four seeds, target 1e-5) were accepted at p <= 1e-4 below z_iso(N')
# by up to 0.08.
#
# A run that does not reach its target (`NotConvergedError`, or its time budget) keeps the
# rungs it balanced; the pressures reached are recorded, and a fit over fewer than two decades
# is "undecided".  Runs are independent, so they run in parallel (one process per core,
# forked); each is a function of its parameters and seed, so the result does not depend on the
# number of processes.
#
# **Time budget** (2-core machine).  `--full`: d = 2, 400 disks to 10^-4.5; d = 3, 200
# spheres to 10^-4.25 (2.25 decades from 1e-2); frictions 0, 0.01, 0.1, 1, 10, 100; three
# seeds; size check with 100 disks / 64 spheres at frictions 0 and 100: 48 runs, each capped
# at `MAX_SECONDS` = 600 s (a run past it keeps the rungs it balanced).  Single runs measured
# on the shared machine (load 4-6): 400 disks friction 10 to 1e-4 in 114 s, friction 0 to
# 1e-5 in 548 s (protocol v5 holds a collapsing frictionless state until it re-jams); 200
# spheres friction 0 to 1e-4 in 72 s; 500 spheres to 1e-4 in 415 s (friction 0) and 303 s
# (friction 10).  About an hour with two processes; the measured seconds of every run are in
# the result (`run_seconds`).  Trade-off: 200 spheres (not 500) and three seeds (not four) keep
# the study within that hour, at the price of a larger finite-size shift of z (2 (d - 1) / N'
# is 0.02 at N' = 200) and wider standard errors.  `--fast` (64 grains, frictions 0 and 10, two
# seeds, to 1e-3) is about a minute and decides nothing (one decade: "undecided").
#
# **Resumable**: every finished run is appended to
# `studies/out/isostatic_packings/<mode>/runs.json` (keyed by protocol and parameters; not
# committed, as trust_calibration's kept runs: a function of the parameters and seeds, remade
# by running the study); a rerun with the same parameters skips them.
#
# Run: `python studies/isostatic_packings.py [--fast|--full] [--out DIR]`.

# %%
import json
import math
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from _common import Study, plt
from _rules import SQRT_RULE, Z0_RULE, sqrt_scaling_verdict, z0_verdict

from rgflow.errors import NotConvergedError
from rgflow.packings.simulate import PROTOCOL, maxwell_bound, rigid_coordination, simulate

study = Study("isostatic_packings", "frictional packings near the isostatic limit, d = 2 and 3")
SIZES = study.pick({2: 64, 3: 64}, {2: 400, 3: 200})
#: Size check: the same runs with fewer grains, at friction 0 and at the largest friction.
SMALL = study.pick(None, {2: 100, 3: 64})
FRICTIONS = study.pick([0.0, 10.0], [0.0, 0.01, 0.1, 1.0, 10.0, 100.0])
SEEDS = study.pick([1, 2], [1, 2, 3])
TARGET = study.pick({2: 1e-3, 3: 1e-3}, {2: 10**-4.5, 3: 10**-4.25})
TOP = 1e-2  # the ladder starts at 1e-2 (simulate's default top_pressure), sqrt(10) a rung
MAX_STEPS = study.pick(400_000, 6_000_000)
#: Wall-time cap of one run (s): a run past it keeps the rungs it balanced.
MAX_SECONDS = study.pick(120.0, 600.0)
DIMS = (2, 3)
#: The p^(1/2) fit takes the rungs at least this many contacts above z_iso(N') (below, the
#: finite-size floor: a periodic packing of N' grains has z - z_iso >= 0 in steps of 2 / N').
FLOOR_CONTACTS = 4
WORKERS = max(1, min(2, os.cpu_count() or 1))
params = {"sizes": SIZES, "small_sizes": SMALL, "frictions": FRICTIONS, "seeds": SEEDS,
          "targets": TARGET, "top_pressure": TOP, "max_steps": MAX_STEPS,
          "max_seconds": MAX_SECONDS, "dims": list(DIMS), "floor_contacts": FLOOR_CONTACTS,
          "protocol": PROTOCOL, "sqrt_rule": SQRT_RULE,
          "z0_rule": Z0_RULE}


def z_iso(dim: int, grains: float) -> float:
    """Isostatic coordination of a periodic frictionless packing of ``grains`` non-rattlers:
    ``2 N_c / N'`` with ``N_c = d (N' - 1) + 1`` (Goodrich, Liu and Nagel 2012)."""
    return maxwell_bound(dim, True, grains)


# %% [markdown]
# ## The runs (resumable, in parallel)

# %%
cache_dir = study.out.parent.parent / "out" / "isostatic_packings" / study.mode
cache_dir.mkdir(parents=True, exist_ok=True)
cache_path = cache_dir / "runs.json"
cache = json.loads(cache_path.read_text()) if cache_path.exists() else {}


def run_key(dim, mu, seed, n):
    return (f"{PROTOCOL.split()[-1]}_d{dim}_mu{mu:g}_s{seed}_n{n}_p{TARGET[dim]:g}_t{TOP:g}"
            f"_m{MAX_STEPS}_w{MAX_SECONDS:g}")


def one_run(dim, mu, seed, n):
    """One decompression run: a point per balanced rung (and the target), or its error."""
    rungs = []
    t = time.perf_counter()
    error = None
    try:
        final = simulate(n, mu, TARGET[dim], seed=seed, dim=dim, top_pressure=TOP,
                         max_steps=MAX_STEPS, max_seconds=MAX_SECONDS, rung_packings=rungs)
        rungs.append(final)
    except NotConvergedError as exc:
        error = str(exc)
    points = []
    for pk in rungs:
        z_stable, g_stable = rigid_coordination(pk, frictionless=True)
        points.append({"p": float(pk.provenance["measured_pressure"]),
                       "rung": float(pk.provenance.get("rung_pressure", TARGET[dim])),
                       "z": float(pk.mean_coordination), "grains": int(pk.n_grains),
                       "rattlers": int(pk.n_rattlers),
                       "z_frictionless": z_stable, "grains_frictionless": g_stable,
                       "worst_balance": float(pk.provenance["worst_balance"]),
                       "steps": int(pk.provenance["steps"])})
    return {"dim": dim, "friction": mu, "seed": seed, "n": n, "points": points,
            "converged": error is None, "error": error,
            "seconds": round(time.perf_counter() - t, 1)}


def _job(args):
    return run_key(*args), one_run(*args)


jobs = [(dim, mu, seed, SIZES[dim]) for dim in DIMS for mu in FRICTIONS for seed in SEEDS]
if SMALL:
    jobs += [(dim, mu, seed, SMALL[dim]) for dim in DIMS for mu in (0.0, max(FRICTIONS))
             for seed in SEEDS]
todo = [j for j in jobs if run_key(*j) not in cache]
# fork: the workers inherit this script's functions (a study is a script, not a module)
with ProcessPoolExecutor(WORKERS, mp_context=multiprocessing.get_context("fork")) as pool:
    for key, r in pool.map(_job, todo):
        cache[key] = r
        cache_path.write_text(json.dumps(cache))
        print(f"d={r['dim']} mu={r['friction']:g} seed={r['seed']} n={r['n']}: "
              f"{len(r['points'])} pressures, lowest "
              f"{min((q['p'] for q in r['points']), default=math.nan):.3g}, converged "
              f"{r['converged']}, {r['seconds']} s", flush=True)

# %% [markdown]
# ## Fits and verdicts
#
# Per (d, friction, N): the rungs of the replicas are grouped by their ladder pressure (the
# same for every seed), giving mean p and mean z +- SE over the seeds that balanced that rung
# (z with the frictionless rattler count at friction 0).  Frictionless: weighted least
# squares of log(z - z_iso(N')) on log p (SE by error propagation).  Every friction: weighted
# z = z0 + a sqrt(p), z0 with its SE (and chi^2: the form's misfit).


# %%
def grouped(runs, dim, frictionless):
    """Per rung (ladder pressure) the mean p, z and z - z_iso over the seeds whose state
    passes the Maxwell count (:func:`maxwell_bound`); the others are counted
    (``hypostatic``) and left out."""
    by = {}
    for r in runs:
        for q in r["points"]:
            by.setdefault(round(math.log10(q["rung"]), 3), []).append(q)
    out = []
    for k in sorted(by, reverse=True):
        key_z, key_g = ("z_frictionless", "grains_frictionless") if frictionless else (
            "z", "grains")
        every = by[k]
        qs = [q for q in every
              if q[key_z] >= maxwell_bound(dim, frictionless, q[key_g]) - 1e-12]
        entry = {"rung": 10.0**k, "hypostatic": len(every) - len(qs),
                 "z_all": float(np.mean([q[key_z] for q in every]))}
        if not qs:
            out.append({**entry, "p": math.nan, "z": math.nan, "z_se": math.nan,
                        "excess": math.nan, "excess_se": math.nan, "n": 0})
            continue
        z = np.array([q[key_z] for q in qs])
        bound = np.array([z_iso(dim, q[key_g]) if frictionless else dim + 1 for q in qs])
        excess = z - bound
        p = np.array([q["p"] for q in qs])
        # z comes in steps of 2 / N' (one contact): the spread of a few seeds can be 0 (all
        # at the isostatic floor), so the SE is at least that step's rounding error
        floor = 2.0 / np.mean([q[key_g] for q in qs]) / math.sqrt(12.0 * z.size)
        se = max(float(z.std(ddof=1) / math.sqrt(z.size)), floor) if z.size > 1 else math.nan
        ex_se = max(float(excess.std(ddof=1) / math.sqrt(z.size)), floor) if z.size > 1 \
            else math.nan
        out.append({**entry, "p": float(p.mean()), "z": float(z.mean()), "z_se": se,
                    "excess": float(excess.mean()), "excess_se": ex_se, "n": int(z.size),
                    "rattler_fraction": float(np.mean([q["rattlers"] / (q["grains"]
                                                       + q["rattlers"]) for q in qs]))})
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


def analyse(dim, mu, n, rungs):
    pts = [q for q in rungs if math.isfinite(q["z_se"]) and q["z_se"] > 0]
    res = {"dim": dim, "friction": mu, "n": n, "points": pts,
           "hypostatic": sum(q["hypostatic"] for q in rungs),
           "hypostatic_rungs": [q["rung"] for q in rungs if q["hypostatic"]],
           "rungs": rungs}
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
        excess = np.array([q["excess"] for q in pts])
        ex_se = np.array([q["excess_se"] for q in pts])
        # above the finite-size floor: at least FLOOR_CONTACTS contacts beyond z_iso(N')
        extra = excess * n / 2.0
        ok = (extra >= FLOOR_CONTACTS) & np.isfinite(ex_se) & (ex_se > 0)
        res["sqrt_fit_pressures"] = [float(x) for x in p[ok]]
        if ok.sum() >= 2:
            (la, beta), (la_se, beta_se), chi2b = weighted_fit(
                np.log(p[ok]), np.log(excess[ok]), ex_se[ok] / excess[ok])
            fit_decades = float(np.log10(p[ok].max() / p[ok].min()))
            res.update(beta=float(beta), beta_se=float(beta_se), beta_chi2=chi2b,
                       beta_dof=int(ok.sum()) - 2, sqrt_fit_decades=fit_decades,
                       verdict_sqrt=sqrt_scaling_verdict(float(beta), float(beta_se),
                                                         fit_decades, int(ok.sum())))
        else:
            res["verdict_sqrt"] = "open"
    return res


analyses = []
for dim in DIMS:
    for mu in FRICTIONS:
        for n in [SIZES[dim]] + ([SMALL[dim]] if SMALL and mu in (0.0, max(FRICTIONS))
                                 else []):
            runs = [cache[run_key(dim, mu, s, n)] for s in SEEDS]
            a = analyse(dim, mu, n, grouped(runs, dim, mu == 0))
            a["runs"] = [{k: r[k] for k in ("seed", "converged", "error", "seconds")}
                         for r in runs]
            a["lowest_pressure"] = min((q["p"] for r in runs for q in r["points"]),
                                       default=math.nan)
            analyses.append(a)
            print(f"d={dim} mu={mu:g} N={n}: z0 = {a['z0']:.3f} +- {a['z0_se']:.2g} over "
                  f"{a['decades']:.2f} decades; z0 verdict {a.get('verdict_z0', '-')}; "
                  f"sqrt verdict {a.get('verdict_sqrt', '-')}; {a['hypostatic']} hypostatic "
                  f"states left out"
                  + (f" (beta {a['beta']:.3f} +- {a['beta_se']:.2g})" if "beta" in a else ""))

# size check: z0 at N against z0 at the small N, per (d, friction) where both were run
size_checks = []
for dim in DIMS:
    for mu in (0.0, max(FRICTIONS)):
        big = [a for a in analyses if (a["dim"], a["friction"], a["n"]) == (dim, mu, SIZES[dim])]
        small = [a for a in analyses if SMALL and (a["dim"], a["friction"], a["n"])
                 == (dim, mu, SMALL[dim])]
        if big and small and math.isfinite(big[0]["z0"]) and math.isfinite(small[0]["z0"]):
            b, s_ = big[0], small[0]
            size_checks.append({"dim": dim, "friction": mu, "n": b["n"], "n_small": s_["n"],
                                "z0": b["z0"], "z0_small": s_["z0"],
                                "difference": b["z0"] - s_["z0"],
                                "difference_se": math.hypot(b["z0_se"], s_["z0_se"])})

# %%
pyplot = plt()
fig, axes = pyplot.subplots(1, 2, figsize=(9, 3.6))
for ax, dim in zip(axes, DIMS, strict=True):
    for a in (a for a in analyses if a["dim"] == dim and a["n"] == SIZES[dim]):
        if not a["points"]:
            continue
        p = np.array([q["p"] for q in a["points"]])
        label = (f"mu = {a['friction']:g}: z - z_iso(N')" if a["friction"] == 0
                 else f"mu = {a['friction']:g}: z - {dim + 1}")
        ax.errorbar(p, [q["excess"] for q in a["points"]],
                    yerr=[q["excess_se"] for q in a["points"]], marker="o", label=label)
    ax.set_xscale("log")
    ax.set_yscale("symlog", linthresh=0.01)
    ax.set_xlabel("p / k_n")
    ax.set_ylabel("z - z_iso")
    ax.set_title(f"d = {dim}, N = {SIZES[dim]}")
    ax.legend(fontsize=7)
study.save_figure(fig, "z_excess")

# %%
study.write(params, {"analyses": analyses, "size_checks": size_checks,
                     "run_seconds": {k: v["seconds"] for k, v in cache.items()},
                     "workers": WORKERS})
