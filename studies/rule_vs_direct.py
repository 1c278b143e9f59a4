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
# # How good is the 2x1 rule? The direct solve of whole fields against the hierarchical rule
#
# The paper calls its renormalisation "a crude model": two blocks, each assumed to carry a
# uniform stress, are joined, and a grid is coarse-grained by alternating x and y (and z)
# joins.  ``rgflow.homogenize`` solves force balance and every local constraint over a whole
# periodic field and returns its exact effective constraint (for the discretisation stated in
# its docstring: staggered stresses, the shear on each cell's owned edge).  Here the rule
# (``hierarchical_rule``: the lattice mode on the same 2^k grid, same field) is measured
# against it.
#
# * Part A, refinement: a "truth" must not depend on how finely a cell is resolved.  The
#   truth is ``homogenize(field, tol=..., max_factor=S)``: every cell split into s^d sub-cells
#   with the same constraint, s = 1, 2, 4, ... <= S, Richardson-extrapolated where the
#   convergence order is established (``rgflow.homogenize.solve.REFINEMENT_RULE``), with its
#   ``error_estimate`` and ``converged``.  The wanted accuracy is stated per case and size:
#   ``tol = TOL_FRACTION x`` the median over the replicas of the rule's error against the
#   unrefined solve (below the error being judged), and the budget S is the largest power of
#   2 with L S <= REFINED_SIDE.
#   The rule is compared with the truth only where the solve converged and the rule's error
#   exceeds 3x the solve's error estimate; elsewhere (hyperbolic fields) there is no periodic
#   truth and the well-posed test is the point-load response (``response_vs_rule``).
# * Part B, d = 2: the rule's error (projector distance to the exact constraint) for
#   k = 1..8 (L = 2..256), near-pressureless, near-FPA, FPA with random axes, Gaussian and
#   grain-level (Voronoi packings) fields, at several disorder amplitudes, with replicas.
# * Part C, the stability question asked of the exact solution: the distance of the
#   effective constraint to the pressureless / FPA set against L, exact and rule.
# * Part D, d = 3: the same for k = 1..4 (L = 2..16; L = 32 is beyond the solver's reach
#   here, see the benchmark), plus the rule with random (oblique)
#   joining directions, and the distance to the lab-aligned FPA point (the RG's d = 3
#   attractor with axis-aligned normals).
#
# Run: `python studies/rule_vs_direct.py [--fast|--full]`.
# Time: 637 s in full mode (`elapsed_s` in the provenance of the committed result,
# commit f41a8fc, on the 2-core vm).

# %%
import math

import numpy as np
from _common import Study, fmt, mean_se, plt
from _rules import DIRECT_TOL_FRACTION
from _rules import growth_class as rules_growth_class
from _rules import resolved as is_resolved

from rgflow import ensembles as ens
from rgflow import representation as rep
from rgflow import verdicts
from rgflow.grains import PackingError, grain_grid, voronoi_packing
from rgflow.homogenize.solve import REFINEMENT_RULE, hierarchical_rule, homogenize

study = Study("rule_vs_direct", "the 2x1 rule against the direct solve of whole fields")
SEED = 2003
D2_KS = study.pick((1, 2, 3), (1, 2, 3, 4, 5, 6, 7, 8))
D3_KS = study.pick((1,), (1, 2, 3, 4))
#: The refinement budget of the truth: ``max_factor`` is the largest power of 2 with
#: L s <= this (and s <= 8); sides with no budget (s = 1) carry only the unrefined solve and
#: its one-step ``error_estimate`` (d = 2; in d = 3 that step, an L = 32 solve, is out of reach).
REFINED_SIDE = {2: study.pick(16, 128), 3: study.pick(2, 8)}
#: The truth's wanted accuracy, relative to the rule's error (against the unrefined solve) on
#: the same field: well below the 1/3 at which a comparison counts as resolved.
TOL_FRACTION = DIRECT_TOL_FRACTION  # studies/_rules.py (its text, DIRECT_RULE, is claim N7-N10's)
#: ... and never below this (a projector distance; round-off of the solve is ~1e-10).
TOL_FLOOR = 1e-7
#: The unrefined solve's one-step error estimate (a solve at 2L) is computed up to this side.
ESTIMATE_SIDE = {2: study.pick(32, 256), 3: 0}
GRAIN_KS = study.pick((1,), (1, 2, 3, 4))


def replicas_at(side, dim):
    """Replicas per size: more where a solve is cheap (cost grows faster than the cells)."""
    cells = side**dim
    if study.fast:
        return 3 if cells <= 256 else 2
    if dim == 3:  # a d = 3 L = 16 solve takes 20-50 s on this machine
        return 8 if cells <= 512 else 2
    return 8 if cells <= 4096 else 4 if cells <= 16384 else 2


#: (name, ensemble, parameters): the d = 2 and d = 3 cases.
CASES = [
    ("near_pressureless eps=0.01", "near_pressureless", {"eps": 0.01}),
    ("near_pressureless eps=0.03", "near_pressureless", {"eps": 0.03}),
    ("near_pressureless eps=0.1", "near_pressureless", {"eps": 0.1}),
    ("near_fpa eps=0.01", "near_fpa", {"eps": 0.01}),
    ("near_fpa eps=0.03", "near_fpa", {"eps": 0.03}),
    ("near_fpa eps=0.1", "near_fpa", {"eps": 0.1}),
    ("fpa_random_axes", "fpa_random_axes", {}),
    ("fpa_random_axes iso=0.1", "fpa_random_axes", {"isotropic": 0.1, "eps": 0.05}),
    ("gaussian", "gaussian", {}),
]
D3_CASES = [c for c in CASES if c[0] in (
    "near_pressureless eps=0.01", "near_pressureless eps=0.1", "near_fpa eps=0.01",
    "near_fpa eps=0.1", "fpa_random_axes", "gaussian")]  # fmt: skip
if study.fast:  # CI: the families the claims rows read, at the smallest sizes
    D3_CASES = [c for c in D3_CASES if c[0] in ("near_pressureless eps=0.01", "near_fpa eps=0.01",
                                                  "fpa_random_axes")]


def draw_field(dim, ensemble, side, seed, **params):
    rows = ens.draw_ensemble(dim, ensemble, side**dim, seed, **params)
    return rep.rows_to_p(rows).reshape((side,) * dim + (dim,) * 4)


def grain_field(k, seed):
    """Grain-level field: a Voronoi packing of ~2 x 64^2 grains binned into 2^k x 2^k cells."""
    return grain_grid(voronoi_packing(study.pick(32, 64) ** 2, seed=seed), k)


def set_distances(p):
    """Coordinates of the invariant sets: sqrt(chi) (0 on FPA), sqrt(1 - chi) (0 on
    pressureless); chi = |P_q I/sqrt(d)|^2."""
    chi = float(rep.isotropic_fraction(p))
    return {"fpa": math.sqrt(max(chi, 0.0)), "pressureless": math.sqrt(max(1.0 - chi, 0.0))}


def lab_fpa_distance(p):
    rows = rep.canonical_rows(rep.p_to_rows(p))[None]
    dim = p.shape[-1]
    return float(verdicts.distances_to_point(rows, verdicts.point_landmarks(dim)["lab_fpa"])[0])


def oblique_normals(dim, generations, seed):
    rng = np.random.default_rng(seed)
    normals = rng.standard_normal((generations, dim))
    return list(normals / np.linalg.norm(normals, axis=1, keepdims=True))


def max_factor_at(dim, side):
    """The refinement budget at this side (1: none)."""
    s = 1
    while 2 * s * side <= REFINED_SIDE[dim] and 2 * s <= 8:
        s *= 2
    return s


def truth_tol(rule_errors):
    """The truth's tol for a set of fields (the replicas of one case and size): TOL_FRACTION x
    the median of the rule's errors against the unrefined solve, at least TOL_FLOOR."""
    errors = [e for e in rule_errors if math.isfinite(e)]
    return max(TOL_FRACTION * float(np.median(errors)), TOL_FLOOR) if errors else TOL_FLOOR


def measure_all(fields, seeds, oblique=False):
    """The replicas of one case and size: :func:`measure` each, then the truth
    ``homogenize(field, tol=truth_tol(...), max_factor=budget)`` where the side has a budget."""
    records = [measure(field, seed, oblique) for field, seed in zip(fields, seeds, strict=True)]
    tol = truth_tol([r.get("rule_error", math.nan) for r in records])
    for field, rec in zip(fields, records, strict=True):
        rule = rec.pop("_rule", None)
        s = max_factor_at(field.shape[-1], field.shape[0])
        if rule is None or s == 1:
            continue
        truth = homogenize(field, tol=tol, max_factor=s)
        rec["truth_tol"] = tol
        rec["converged"] = bool(truth.converged)
        rec["refined_factor"] = truth.refinement
        if truth.p is not None:
            rec["refined_rule_error"] = truth.distance_to(rule)
            # the truth's own error: its error_estimate (the key name of the earlier ladder)
            rec["refined_step"] = truth.error_estimate
    return records


def measure(field, seed, oblique=False):
    """One field: the unrefined solve (with its one-step error estimate up to ESTIMATE_SIDE),
    the rule, their distances and the set coordinates (the truth: :func:`measure_all`)."""
    dim = field.shape[-1]
    side = field.shape[0]
    exact = homogenize(field)
    rule = hierarchical_rule(field)
    out = {"n_effective": exact.n_effective, "rank_gap": exact.rank_gap,
           "nullity": exact.nullity}  # fmt: skip
    if exact.p is None:  # not a single block constraint: no rule comparison, counted
        return out
    out["rule_error"] = exact.distance_to(rule)
    out["_rule"] = rule
    if side <= ESTIMATE_SIDE[dim]:  # the unrefined solve's own error (one refinement step)
        out["unrefined_error_estimate"] = exact.error_estimate
    out["exact_sets"] = set_distances(exact.p)
    out["rule_sets"] = set_distances(rule)
    if dim == 3:
        out["exact_lab_fpa"] = lab_fpa_distance(exact.p)
        out["rule_lab_fpa"] = lab_fpa_distance(rule)
        if oblique:
            generations = dim * int(round(math.log2(field.shape[0])))
            rule_oblique = hierarchical_rule(field, oblique_normals(dim, generations, seed))
            out["oblique_rule_error"] = exact.distance_to(rule_oblique)
            out["oblique_rule_lab_fpa"] = lab_fpa_distance(rule_oblique)
    return out


def summarise(records):
    keys = ["rule_error", "oblique_rule_error", "exact_lab_fpa", "rule_lab_fpa",
            "oblique_rule_lab_fpa", "refined_rule_error", "refined_step", "truth_tol",
            "unrefined_error_estimate"]  # fmt: skip
    factors = sorted({r["refined_factor"] for r in records if "refined_factor" in r})
    out = {"replicas": len(records), "refined_factor": factors[0] if factors else 1,
           "n_effective": sorted({r["n_effective"] for r in records}),
           "min_rank_gap": min(r["rank_gap"] for r in records)}  # fmt: skip
    flags = [r["converged"] for r in records if "converged" in r]
    if flags:  # the truth's verdict: converged to its tol in every replica
        out["converged_fraction"] = float(np.mean(flags))
        out["converged"] = bool(all(flags))
    for key in keys:
        vals = [r[key] for r in records if key in r]
        if vals:
            out[key] = mean_se(vals)
    for which in ("exact_sets", "rule_sets"):
        for s in ("fpa", "pressureless"):
            vals = [r[which][s] for r in records if which in r]
            if vals:
                out[f"{which[:-5]}_{s}"] = mean_se(vals)
                out[f"{which[:-5]}_{s}_spread"] = float(np.std(vals, ddof=1)) if len(vals) > 1 \
                    else math.nan  # fmt: skip
    return out


# %% [markdown]
# ## Part A: does the exact constraint converge when each cell is refined?
#
# Per case, at one side and a few seeds, ``homogenize(field, tol=truth_tol(rule error),
# max_factor=...)``: its refinement steps ``d_s = |P(s) - P(2s)|``, observed order,
# ``error_estimate`` and ``converged`` (``REFINEMENT_RULE``).  "converged": the solve met its
# tol for every seed; "converging" (the earlier rule, kept for the claims): every ratio of
# successive median steps exceeds 1.5.  Reported per case and never assumed.

# %%
def refinement(dim, ensemble, params, side, max_factor, seeds):
    runs = []
    fields = [draw_field(dim, ensemble, side, seed, **params) for seed in seeds]
    rule_errors = []
    for field in fields:
        unrefined = homogenize(field)
        rule_errors.append(unrefined.distance_to(hierarchical_rule(field))
                           if unrefined.p is not None else math.nan)  # fmt: skip
    tol = truth_tol(rule_errors)
    for field in fields:
        truth = homogenize(field, tol=tol, max_factor=max_factor)
        runs.append({
            "steps": list(truth.refinement_steps), "tol": tol, "converged": bool(truth.converged),
            "order": truth.order, "refinement": truth.refinement,
            "error_estimate": truth.error_estimate,
            "hyperbolic_fraction": float(np.mean(rep.propagation_type(field) == rep.HYPERBOLIC))
            if dim == 2 else math.nan,
        })  # fmt: skip
    depth = min(len(r["steps"]) for r in runs)  # the levels every seed reached
    median = np.median(np.array([r["steps"][:depth] for r in runs]), axis=0)
    last_ratio = float(median[-2] / max(median[-1], 1e-300)) if median.size > 1 else math.nan
    return {
        "side": side, "max_factor": max_factor, "factors": [2**i for i in range(depth + 1)],
        "seeds": list(seeds), "tol": [r["tol"] for r in runs],
        "steps_median": median.tolist(),
        "last_ratio_median": last_ratio,
        # every ratio of successive median steps above 1.5 (the rule of CLAIMS rows N7-N10)
        "converging": bool(median.size > 1 and np.all(median[:-1] > 1.5 * median[1:])),
        # the solve's own verdict: error estimate below tol for every seed
        "converged": bool(all(r["converged"] for r in runs)),
        "converged_fraction": float(np.mean([r["converged"] for r in runs])),
        "refinement": [r["refinement"] for r in runs],
        "order": [r["order"] for r in runs],
        "error_estimate": mean_se([r["error_estimate"] for r in runs]),
        "hyperbolic_fraction": float(np.mean([r["hyperbolic_fraction"] for r in runs])),
    }  # fmt: skip


REFINE = {2: (study.pick(4, 8), study.pick(4, 8)),
          3: (study.pick(2, 4), study.pick(2, 4))}  # fmt: skip
refine_results = {}
for dim, cases in ((2, CASES), (3, D3_CASES)):
    side, max_factor = REFINE[dim]
    for name, ensemble, params in cases:
        seeds = [SEED + i for i in range(study.pick(2 if dim == 2 else 1, 3 if dim == 2 else 2))]
        refine_results[f"d{dim} {name}"] = refinement(dim, ensemble, params, side, max_factor,
                                                      seeds)
        r = refine_results[f"d{dim} {name}"]
        print(f"refine d={dim} {name:30s} steps {np.round(r['steps_median'], 5)} "
              f"ratio {r['last_ratio_median']:.2f} err {fmt(r['error_estimate'])} "
              f"converged {r['converged_fraction']:.2f} (tol {np.median(r['tol']):.2g})")


# %% [markdown]
# ## Parts B-D: the rule against the exact constraint, by size

# %%
def size_scan(dim, cases, ks, oblique):
    out = {}
    for name, ensemble, params in cases:
        out[name] = {}
        for k in ks:
            side = 2**k
            replicas = range(replicas_at(side, dim))
            records = measure_all(
                [draw_field(dim, ensemble, side, SEED + 1000 * k + r, **params) for r in replicas],
                [SEED + r for r in replicas], oblique)  # fmt: skip
            out[name][side] = summarise(records)
            s = out[name][side]
            nan = {"mean": math.nan}
            print(f"d={dim} {name:30s} L={side:4d} rule error "
                  f"{fmt(s.get('rule_error', nan))} refined (s={s['refined_factor']}) "
                  f"{fmt(s.get('refined_rule_error', nan))} step "
                  f"{fmt(s.get('refined_step', nan))} converged {s.get('converged')} "
                  f"counts {s['n_effective']}")
    return out


d2 = size_scan(2, CASES, D2_KS, oblique=False)
d3 = size_scan(3, D3_CASES, D3_KS, oblique=True)
grains = {}
for k in GRAIN_KS:
    fields, seeds = [], []
    for r in range(study.pick(2, 4)):
        try:
            fields.append(grain_field(k, SEED + r))
            seeds.append(SEED + r)
        except PackingError as exc:  # an empty cell at this k: named, not hidden
            print(f"grains k={k} replica {r}: {exc}")
    records = measure_all(fields, seeds) if fields else []
    if records:
        grains[2**k] = summarise(records)
        print(f"d=2 grains L={2**k:4d} rule error {fmt(grains[2**k]['rule_error'])}")


# %% [markdown]
# ## Derived numbers, each by a stated rule
#
# * order in eps: least-squares slope of log(rule error) against log(eps) at the largest L,
#   over eps = 0.01, 0.03, 0.1 (near-pressureless and near-FPA);
# * growth with L: slope of log(rule error) against log L over the sizes L >= 8 with its
#   standard error from the fit; "grows" if slope > GROWTH_SE se and > GROWTH_MIN_SLOPE,
#   "decreases" if below their negatives, else "saturates" (``_rules.growth_class``);
# * trusted comparison ("resolved"): at a size with a refinement budget, the truth
#   ``homogenize(field, tol=...)`` converged in every replica and the rule's error against it
#   exceeds DIRECT_RESOLVED_FACTOR x its error estimate (``_rules.resolved``; else "not
#   resolved"; for hyperbolic fields the solve does
#   not converge: no periodic truth, see ``response_vs_rule``);
# * set distance scaling: slope of log(spread over replicas of the set coordinate) against
#   log L, exact and rule (the rule predicts spread ~ 1/L, slope -1).

# %%
def loglog_slope(xs, ys):
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    ok = np.isfinite(ys) & (ys > 0)
    if np.count_nonzero(ok) < 3:
        return {"slope": math.nan, "se": math.nan}
    x, y = np.log(xs[ok]), np.log(ys[ok])
    coef, cov = np.polyfit(x, y, 1, cov=True)
    return {"slope": float(coef[0]), "se": float(math.sqrt(cov[0, 0]))}


def growth_class(fit):
    """``_rules.growth_class`` of a fit."""
    return rules_growth_class(fit["slope"], fit["se"])


def derived(scan, dim, family_converged=None):
    """Per case; ``family_converged[name]``: Part A's verdict for the case (a comparison is
    judged only where the family's refinement converged too: a lone zero step of a tiny
    hyperbolic field is no evidence of a periodic truth)."""
    out = {}
    for name, by_side in scan.items():
        sides = sorted(by_side)
        big = [s for s in sides if s >= 8]
        err = [by_side[s].get("rule_error", {}).get("mean", math.nan) for s in big]
        fit = loglog_slope(big, err)
        row = {"growth_fit": fit, "growth": growth_class(fit),
               "error_at_largest": by_side[sides[-1]].get("rule_error"),
               "largest_side": sides[-1],
               "counts": sorted({c for s in sides for c in by_side[s]["n_effective"]})}
        # resolved sizes: the truth converged (every replica) and the rule's error against it
        # exceeds DIRECT_RESOLVED_FACTOR x the truth's own error estimate (_rules.resolved)
        family_ok = True if family_converged is None else bool(family_converged.get(name))
        row["family_converged"] = family_ok
        row["converged_sides"] = [x for x in sides if by_side[x].get("converged") and family_ok]
        resolved = [x for x in row["converged_sides"] if "refined_rule_error" in by_side[x]
                    and is_resolved(by_side[x]["refined_rule_error"]["mean"],
                                    by_side[x]["refined_step"]["mean"])]  # fmt: skip
        row["resolved_sides"] = resolved
        row["refined_sides"] = [x for x in sides if "refined_rule_error" in by_side[x]]
        row["truth"] = "converged" if row["converged_sides"] else (
            "no periodic truth (the direct solve does not converge under refinement; the "
            "well-posed test is the point-load response, response_vs_rule)"
            if row["refined_sides"] else "no refined truth")
        if resolved:
            row["refined_error_at_largest_resolved"] = by_side[resolved[-1]]["refined_rule_error"]
            row["refined_step_at_largest_resolved"] = by_side[resolved[-1]]["refined_step"]
        rfit = loglog_slope(resolved, [by_side[x]["refined_rule_error"]["mean"] for x in resolved]
                            ) if len(resolved) >= 3 else {"slope": math.nan, "se": math.nan}
        row["refined_growth_fit"] = rfit
        row["refined_growth"] = growth_class(rfit)
        for which in ("exact", "rule"):
            for s in ("fpa", "pressureless"):
                spreads = [by_side[x].get(f"{which}_{s}_spread", math.nan) for x in big]
                row[f"{which}_{s}_spread_fit"] = loglog_slope(big, spreads)
                row[f"{which}_{s}_final"] = by_side[sides[-1]].get(f"{which}_{s}")
        out[name] = row
    return out


def eps_order(scan, family, key="rule_error", converged=None):
    """Slope of log(error) against log(eps) at the largest L that has ``key`` for every eps
    (and, with ``converged`` = {name: converged sides}, where the truth converged for every
    eps)."""
    names = [n for n in scan if n.startswith(family + " eps=")]
    sides = [x for x in (sorted(scan[names[0]]) if names else [])
             if all(key in scan[n][x] and (not converged or x in converged[n])
                    for n in names)]  # fmt: skip
    if not sides:
        return {"side": None, "slope": math.nan, "se": math.nan}
    side = sides[-1]
    eps = [float(n.split("=")[1]) for n in names]
    err = [scan[n][side][key]["mean"] for n in names]
    fit = loglog_slope(eps, err) if len(eps) >= 3 else {"slope": math.nan, "se": math.nan}
    return {"side": side, "eps": eps, "errors": err, **fit}


d2_rows = derived(d2, 2, {n: refine_results[f"d2 {n}"]["converged"] for n in d2})
d2_converged = {n: row["converged_sides"] for n, row in d2_rows.items()}
summary = {
    "d2": d2_rows,
    "d3": derived(d3, 3, {n: refine_results[f"d3 {n}"]["converged"] for n in d3}),
    # grains: a grain field is its cells (no family refinement in Part A): never judged
    "grains": derived({"grains": grains}, 2, {})["grains"] if len(grains) >= 1 else None,
    "eps_order_d2": {f: eps_order(d2, f) for f in ("near_pressureless", "near_fpa")},
    "eps_order_d2_refined": {f: eps_order(d2, f, "refined_rule_error", d2_converged)
                             for f in ("near_pressureless", "near_fpa")},
    "eps_order_d3": {f: eps_order(d3, f) for f in ("near_pressureless", "near_fpa")},
}
for key in ("d2", "d3"):
    for name, row in summary[key].items():
        fit = row["growth_fit"]
        print(key, name, row["growth"], f"{fit['slope']:.3g} +- {fit['se']:.2g}",
              "converged at", row["converged_sides"], "resolved at", row["resolved_sides"],
              "refined growth", row["refined_growth"])
print("eps order", summary["eps_order_d2"], summary["eps_order_d3"])

# %% [markdown]
# ## Figures: the rule's error against L (log-log, standard errors), and the weights of one
# realisation

# %%
pyplot = plt()
fig, axes = pyplot.subplots(1, 2, figsize=(10, 4))
for ax, (dim, scan) in zip(axes, ((2, d2), (3, d3)), strict=True):
    for name, by_side in scan.items():
        sides = sorted(s for s in by_side if "rule_error" in by_side[s])
        mean = [by_side[s]["rule_error"]["mean"] for s in sides]
        se = [by_side[s]["rule_error"]["se"] for s in sides]
        ax.errorbar(sides, mean, yerr=se, marker="o", ms=3, lw=1, capsize=2, label=name)
    if dim == 2 and grains:
        sides = sorted(grains)
        ax.errorbar(sides, [grains[s]["rule_error"]["mean"] for s in sides],
                    yerr=[grains[s]["rule_error"]["se"] for s in sides], marker="s", ms=3,
                    lw=1, capsize=2, color="k", label="grains (Voronoi)")  # fmt: skip
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel("L (cells per side)")
    ax.set_ylabel("|P_rule - P_exact|")
    ax.set_title(f"d = {dim}: 2x1 rule against the direct solve", fontsize=9)
    ax.legend(fontsize=6)
fig.tight_layout()
study.save_figure(fig, "error")

field = draw_field(2, "near_fpa", 64, SEED, eps=0.1)
result = homogenize(field)
fig, ax = pyplot.subplots(figsize=(5, 4))
image = ax.imshow(result.weights.T, origin="lower", cmap="RdBu_r")
fig.colorbar(image, ax=ax, label="solvability weight w(x) (mean 1)")
ax.set_title("d = 2 near_fpa eps = 0.1, L = 64: p_eff = sum_x w(x) q(x)", fontsize=8)
ax.set_xlabel("x cell")
ax.set_ylabel("y cell")
fig.tight_layout()
study.save_figure(fig, "weights")

study.write(
    {"seed": SEED, "d2_ks": D2_KS, "d3_ks": D3_KS, "grain_ks": GRAIN_KS,
     "cases": [c[0] for c in CASES], "d3_cases": [c[0] for c in D3_CASES],
     "refine": {str(k): v for k, v in REFINE.items()}, "stencil": "owned",
     "refined_side": {str(k): v for k, v in REFINED_SIDE.items()},
     "estimate_side": {str(k): v for k, v in ESTIMATE_SIDE.items()},
     "truth": f"homogenize(field, tol=max({TOL_FRACTION} x the replicas' median rule error "
              f"against the unrefined solve, {TOL_FLOOR:g}), max_factor = largest power of 2 "
              "<= 8 with L s <= refined_side)", "refinement_rule": REFINEMENT_RULE},
    {"refinement": refine_results,
     "d2": {n: {str(s): v for s, v in by.items()} for n, by in d2.items()},
     "d3": {n: {str(s): v for s, v in by.items()} for n, by in d3.items()},
     "grains": {str(s): v for s, v in grains.items()},
     "summary": summary},
)  # fmt: skip
