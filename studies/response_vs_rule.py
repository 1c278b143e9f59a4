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
# # The RG against the well-posed truth: point-load response of micro and coarse-grained fields
#
# For hyperbolic fields the periodic direct solve has no limit under refinement (the
# periodic problem of a wave-type operator is ill posed), so the 2x1 rule had no test there.
# The well-posed question is the response of a slab to a point load on its free surface
# (``rgflow.response.point_load``: a depth march for hyperbolic fields, a boundary-value solve
# for elliptic ones).  For each realisation of a disordered microscopic field we compare
#
# * the response of the microscopic field ("micro", the truth),
# * the response of its coarse-grained field after k levels of the 2x1 rule: each
#   ``2^k x 2^k`` block replaced by ``hierarchical_rule`` of the block (the project's rule,
#   joins along x then z; batched in ``rgflow.response.coarse.block_rule`` and checked against
#   ``hierarchical_rule`` on sample blocks here), painted on its cells ("rule"),
# * the same with the naive block average of the (sign-aligned, unit) ``q`` ("naive", the
#   control),
#
# on smoothed ``s_zz`` profiles (Gaussian, width ``SMOOTH`` cells) at depths ``z >> 2^k`` and
# on ``M2(z)``, against the spread between independent microscopic realisations.
#
# Part A first measures whether the microscopic response itself converges when every cell is
# split into ``s x s`` sub-cells (same constraint; the load spread over the sub-columns of its
# column); conclusions are restricted to the cases and depths where it does.
#
# The negative mass reported (``negative_mass_micro``) is at the field's own resolution: for
# disordered near-FPA fields it does not converge under refinement at depths >= 16 cells (it
# still grows 1.25-1.8x per halving at s = 8, see
# ``rgflow.response.functionals.negative_mass``), so it is a resolution-bound number, not a
# property of the continuum response.
#
# Run: `python studies/response_vs_rule.py [--fast|--full] [--out DIR]`.
# Time: 754 s in full mode (`elapsed_s` in the provenance of the committed result,
# commit 1083560, on the 2-core vm); 119 s in fast mode (commit 4ba6a30, the vm shared).

# %%
import math

import numpy as np
from _common import Study, mean_se, plt
from _rules import RESPONSE_CONVERGENCE_RATIO, RESPONSE_N_SE, response_class, spread_class
from scipy import ndimage

from rgflow import ensembles as ens
from rgflow import representation as rep
from rgflow import verdicts as vd
from rgflow.errors import InputError
from rgflow.homogenize import hierarchical_rule
from rgflow.plot import response as rplot
from rgflow.response import point_load, surface_load
from rgflow.response.coarse import block_naive, block_rule
from rgflow.response.functionals import displacement, smoothed_profiles
from rgflow.response.march3 import hyperbolic_cells

study = Study("response_vs_rule", "point-load response: micro vs 2x1-rule vs naive coarse fields")
SEED = 2001
L = study.pick(128, 256)
H = study.pick(64, 128)
KS = study.pick((1, 2), (1, 2, 3))
REPLICAS = study.pick(4, 16)
DEPTHS = study.pick((16, 32), (16, 32, 64))
#: Smoothing width of the compared profiles (cells): the largest block side compared.
SMOOTH = float(2 ** max(KS))
REFINE = {"march": study.pick((1, 2, 4), (1, 2, 4, 8)), "elliptic": study.pick((1, 2), (1, 2, 4))}
#: Refined realisations (the elliptic refined solves, 1024 x 512 in full mode, cost ~1 min each).
REFINE_REPLICAS = {"march": study.pick(1, 2), "elliptic": 1}
#: Convergence rule (the issue's): every successive refinement step shrinks by >= this factor.
CONVERGENCE_RATIO = RESPONSE_CONVERGENCE_RATIO
#: Verdict rule: a difference counts when it exceeds this many standard errors.
N_SE = RESPONSE_N_SE

#: (name, generator, parameters).
CASES = [
    ("fpa_axes 0.1", "fpa_axes", {"spread": 0.1}),
    ("fpa_axes 0.3", "fpa_axes", {"spread": 0.3}),
    ("near_fpa eps=0.01", "near_fpa", {"eps": 0.01}),
    ("near_fpa eps=0.1", "near_fpa", {"eps": 0.1}),
    ("near_pressureless eps=0.1", "near_pressureless", {"eps": 0.1}),
    ("near_pressureless eps=0.3 (elliptic cells)", "near_pressureless", {"eps": 0.3}),
]


# %% [markdown]
# ## Fields
#
# * ``fpa_axes``: ``q = R(theta) diag(1, -1) R(theta)^T``, ``theta`` uniform in
#   ``[-spread, spread]`` (FPA constraints, principal axes near the lab axes).
# * ``near_fpa``, ``near_pressureless``: ``rgflow.ensembles`` (GOE noise of amplitude eps).  At
#   eps = 0.3 about 4 % of near-pressureless cells are hyperbolic, and a mixed field has no
#   well-posed response: cells are drawn from the ensemble *conditioned on det q > 0* (the
#   hyperbolic draws are dropped, in order).  Stated with the results.

# %%
def draw_field(generator, params, seed):
    n = L * H
    if generator == "fpa_axes":
        rng = np.random.default_rng([seed, 1])
        theta = rng.uniform(-params["spread"], params["spread"], n)
        c, s = np.cos(2 * theta), np.sin(2 * theta)
        q = np.stack([np.stack([c, s], -1), np.stack([s, -c], -1)], -2)  # R diag(1,-1) R^T
        return rep.q_to_p(q[:, None]).reshape(L, H, 2, 2, 2, 2)
    if generator == "near_pressureless" and params["eps"] > 0.2:
        rows = ens.draw_ensemble(2, generator, int(n * 1.25), seed, **params)
        q = rep.p_to_q(rep.rows_to_p(rows))[:, 0]
        keep = np.flatnonzero(np.linalg.det(q) > 0)[:n]
        if keep.size < n:
            raise RuntimeError("not enough elliptic draws")
        return rep.rows_to_p(rows[keep]).reshape(L, H, 2, 2, 2, 2)
    rows = ens.draw_ensemble(2, generator, n, seed, **params)
    return rep.rows_to_p(rows).reshape(L, H, 2, 2, 2, 2)


def check_block_rule(p_field, k, samples=3):
    """The batched rule equals ``hierarchical_rule`` block by block (projector distance)."""
    b = 2**k
    batched = block_rule(p_field, k)
    worst = 0.0
    for i in range(samples):
        x, z = (i * 7) % (L // b) * b, (i * 5) % (H // b) * b
        ref = hierarchical_rule(p_field[x:x + b, z:z + b])
        worst = max(worst, rep.projector_distance(ref, batched[x, z]))
    return worst


# %% [markdown]
# ## Responses and their comparison
#
# Load ``(0, 1)`` at column ``L/2``.  A coarse field that is not of one propagation type (the
# rule or the average can leave the type of its cells) has no well-posed response: such
# realisations are counted, not compared.

# %%
X0 = L // 2


def response(p_field):
    try:
        return point_load(p_field, X0)
    except InputError as exc:  # mixed type / steep characteristics: counted
        return str(exc).split(";")[0][:160]


def profile_at(r, depths=DEPTHS):
    smooth = smoothed_profiles(r.stress, SMOOTH)
    return smooth[list(depths)]


def m2_at(r, depths=DEPTHS):
    return r.m2[list(depths)]


def l1(a, b):
    return np.abs(a - b).sum(axis=-1)


def run_case(name, generator, params, case_index):
    records = []
    micro_profiles = []
    examples = {}
    check = None
    for rep_i in range(REPLICAS):
        seed = SEED + 1000 * case_index + rep_i
        field = draw_field(generator, params, seed)
        micro = response(field)
        if isinstance(micro, str):
            records.append({"micro_refused": micro})
            continue
        pm, mm = profile_at(micro), m2_at(micro)
        micro_profiles.append(pm)
        rec = {"method": micro.method, "negative_mass_micro": micro.negative_mass[list(DEPTHS)]}
        if rep_i == 0:
            check = max(check_block_rule(field, k) for k in KS)
            examples["micro"] = micro
        for k in KS:
            for kind, builder in (("rule", block_rule), ("naive", block_naive)):
                coarse = response(builder(field, k))
                key = f"{kind}_k{k}"
                if isinstance(coarse, str):
                    rec[f"{key}_refused"] = coarse
                    continue
                rec[f"{key}_l1"] = l1(profile_at(coarse), pm)
                rec[f"{key}_m2"] = np.abs(m2_at(coarse) - mm) / np.abs(mm)
                if rep_i == 0 and k == max(KS):
                    examples[kind] = coarse
        records.append(rec)
    # spread between independent realisations: consecutive pairs
    spread = [l1(a, b) for a, b in zip(micro_profiles[0::2], micro_profiles[1::2], strict=False)]
    return records, spread, examples, check


# %% [markdown]
# ## Part A: does the response converge under refinement?
#
# Each cell split into ``s x s`` sub-cells carrying the same constraint, the load spread
# evenly over the ``s`` sub-columns of column ``X0``; the refined response is summed back over
# sub-columns at the planes ``z s``.  Steps ``delta_s = L1(P_s, P_2s)`` of the smoothed micro
# profiles and relative steps of ``M2``; the micro response converges at a depth if every
# ratio of successive steps is ``>= 1.5`` (profiles; and ``M2`` for the march: the elliptic
# response has Lorentzian tails, whose ``M2`` is set by the period, not the field).  The same
# refinement is applied to the coarse fields, and the distances ``L1(rule, micro)`` and
# ``L1(naive, micro)`` are reported at every ``s``: a verdict drawn at ``s = 1`` is kept only
# if the sign of ``L1(naive) - L1(rule)`` is the same at the finest ``s``.

# %%
def refined_response(field, s):
    fine = np.repeat(np.repeat(field, s, axis=0), s, axis=1)
    traction = np.zeros((L * s, 2))
    traction[X0 * s:(X0 + 1) * s, 1] = 1.0 / s
    r = surface_load(fine, traction, x0=X0 * s)
    return r.stress[:: s].reshape(H + 1, L, s, 2, 2).sum(axis=2)  # back to unit columns


def refinement(generator, params, case_index, method):
    factors = REFINE[method]
    ks = KS if method == "march" else (min(KS), max(KS))  # elliptic refined solves are costly
    runs = []
    for rep_i in range(REFINE_REPLICAS[method]):
        field = draw_field(generator, params, SEED + 1000 * case_index + rep_i)
        fields = {"micro": field}
        for k in ks:
            fields[f"rule_k{k}"] = block_rule(field, k)
            fields[f"naive_k{k}"] = block_naive(field, k)
        prof = {name: [] for name in fields}
        m2s = []
        dx = displacement(L, X0)
        for s in factors:
            for name, f in fields.items():
                try:
                    stress = refined_response(f, s)
                except InputError:
                    prof[name].append(None)
                    continue
                prof[name].append(smoothed_profiles(stress, SMOOTH)[list(DEPTHS)])
                if name == "micro":
                    m2s.append(stress[list(DEPTHS), :, 1, 1] @ (dx * dx))
        micro = prof["micro"]
        run = {"steps": np.array([l1(a, b) for a, b in zip(micro, micro[1:], strict=False)]),
               "m2_steps": np.array([np.abs(a - b) / np.abs(b)
                                     for a, b in zip(m2s, m2s[1:], strict=False)])}  # fmt: skip
        for name in fields:
            if name != "micro" and all(p is not None for p in prof[name]):
                run[name] = np.array([l1(p, m) for p, m in zip(prof[name], micro, strict=True)])
        runs.append(run)
    steps = np.mean([r["steps"] for r in runs], axis=0)  # (n_steps, depths)
    m2_steps = np.mean([r["m2_steps"] for r in runs], axis=0)
    out = {"factors": list(factors), "replicas": len(runs), "profile_steps": steps,
           "m2_steps": m2_steps, "distances": {}}  # fmt: skip
    for name in runs[0]:
        if name.startswith(("rule", "naive")) and all(name in r for r in runs):
            out["distances"][name] = np.mean([r[name] for r in runs], axis=0)  # (s, depths)
    converged, ratios_out = [], []
    for d in range(len(DEPTHS)):
        ratios = [steps[i, d] / steps[i + 1, d] for i in range(len(steps) - 1)]
        if method == "march":
            ratios += [m2_steps[i, d] / m2_steps[i + 1, d] for i in range(len(m2_steps) - 1)]
        ratios_out.append(ratios)
        converged.append(bool(ratios) and all(r >= CONVERGENCE_RATIO for r in ratios))
    out["ratios"] = ratios_out
    out["converged"] = converged
    return out


# %% [markdown]
# ## Verdicts, each by a rule of ``studies/_rules.py`` (shared with the claim N14)
#
# * ``rule_vs_naive`` per case, k and depth: the paired difference
#   ``D = L1(naive) - L1(rule)`` over realisations; ``"rule_better"`` if ``mean D >
#   RESPONSE_N_SE SE``, ``"naive_better"`` if ``mean D < -RESPONSE_N_SE SE``, else
#   ``"indistinguishable"`` (``_rules.response_class``).
# * ``rule_vs_spread``: ``mean L1(rule)`` against ``mean L1(micro_r, micro_r')`` of independent
#   realisations: ``"below_spread"`` / ``"above_spread"`` when they differ by more than
#   RESPONSE_N_SE combined SE, else ``"comparable"`` (``_rules.spread_class``).
# * ``in_range``: the comparison is trusted where Part A found the micro response converging
#   at that depth and, for a ``rule_better`` / ``naive_better`` verdict (when the coarse
#   fields were refined for that k), the sign of ``L1(naive) - L1(rule)`` at the finest ``s``
#   equals its sign at ``s = 1`` (an ``indistinguishable`` verdict has no sign to keep).

# %%
def verdicts(records, spread, refined):
    out = {}
    for k in KS:
        for d, z in enumerate(DEPTHS):
            rule = [r[f"rule_k{k}_l1"][d] for r in records
                    if f"rule_k{k}_l1" in r and f"naive_k{k}_l1" in r]  # fmt: skip
            naive = [r[f"naive_k{k}_l1"][d] for r in records
                     if f"rule_k{k}_l1" in r and f"naive_k{k}_l1" in r]  # fmt: skip
            row = {"n": len(rule)}
            if len(rule) >= 2:
                diff = mean_se(np.array(naive) - np.array(rule))
                row["rule_l1"] = mean_se(rule)
                row["naive_l1"] = mean_se(naive)
                row["naive_minus_rule"] = diff
                row["rule_vs_naive"] = response_class(diff["mean"], diff["se"])
                sp = mean_se([s[d] for s in spread])
                row["spread_l1"] = sp
                if sp["n"] >= 2:
                    se = math.hypot(row["rule_l1"]["se"], sp["se"])
                    gap = row["rule_l1"]["mean"] - sp["mean"]
                    row["rule_vs_spread"] = spread_class(gap, se)
                for kind in ("rule", "naive"):
                    m2 = [r[f"{kind}_k{k}_m2"][d] for r in records if f"{kind}_k{k}_m2" in r]
                    row[f"{kind}_m2_relative"] = mean_se(m2)
                dist = refined["distances"]
                agrees = None
                if f"rule_k{k}" in dist and f"naive_k{k}" in dist:
                    series = dist[f"naive_k{k}"][:, d] - dist[f"rule_k{k}"][:, d]
                    row["refined_naive_minus_rule"] = series
                    agrees = bool(np.sign(series[0]) == np.sign(series[-1]))
                row["refined_sign_agrees"] = agrees
                signed = row["rule_vs_naive"] != "indistinguishable"
                row["in_range"] = bool(refined["converged"][d]
                                       and not (signed and agrees is False))  # fmt: skip
            out[f"k{k} z{z}"] = row
    return out


# %%
results = {"cases": {}}
figures = {}
for index, (name, generator, params) in enumerate(CASES):
    records, spread, examples, check = run_case(name, generator, params, index)
    methods = sorted({r["method"] for r in records if "method" in r})
    refined = refinement(generator, params, index, methods[0] if methods else "march")
    refused = {key: sum(1 for r in records if key in r)
               for key in sorted({k for r in records for k in r if k.endswith("refused")})}
    case = {
        "generator": generator, "params": params, "methods": methods, "replicas": REPLICAS,
        "refused": refused, "block_rule_check": check, "refinement": refined,
        "comparison": verdicts(records, spread, refined),
        "negative_mass_micro": mean_se([r["negative_mass_micro"][-1] for r in records
                                        if "negative_mass_micro" in r]),
    }
    results["cases"][name] = case
    figures[name] = examples
    for key, row in case["comparison"].items():
        if "rule_l1" in row:
            print(f"{name:44s} {key:8s} rule {row['rule_l1']['mean']:.4f} naive "
                  f"{row['naive_l1']['mean']:.4f} spread {row['spread_l1']['mean']:.4f} "
                  f"{row['rule_vs_naive']:17s} {row.get('rule_vs_spread', '')} "
                  f"in_range={row['in_range']}")
    print(f"{name:44s} converged {refined['converged']} steps "
          f"{np.round(refined['profile_steps'], 4).tolist()} refused {refused}")
    for key, series in refined["distances"].items():
        print(f"{'':44s} refined L1 {key}: {np.round(series, 4).tolist()}")

# %% [markdown]
# ## Part D, d = 3: axis-aligned and oblique rules against the microscopic response
#
# Microscopic fields: the frame-fixed FPA constraint (``s_xx = s_yy = s_zz``, ``s_xy = 0``;
# rows ``xx - yy``, ``xx + yy - 2 zz``, ``xy``) plus Gaussian noise of amplitude eps on its
# Mandel rows, ``L x L x H`` cells, load ``(0, 0, 1)`` at the centre, the split march
# (``rgflow.response.march3``).  The ensembles' generic d = 3 FPA base is not hyperbolic (its
# slopes along y are complex), so it cannot serve.  Coarse fields: ``2^k`` cubes by the
# axis-aligned rule (normals x, y, z, ...) and by the rule with random oblique normals (one
# fixed draw per k).  Reported: the fraction of coarse cells that are hyperbolic
# (``hyperbolic_cells``), the distance of the coarse constraints to the lab-aligned FPA point
# (the d = 3 attractor of the axis-aligned rule), and the L1 distance of smoothed ``s_zz``
# maps (Gaussian width ``2^k``, periodic) to the micro response where the coarse field has a
# well-posed response.  Rule: a coarse field whose cells are not all hyperbolic is
# ``"no_response"``; otherwise compared as in d = 2.

# %%
D3_SIDE = study.pick(16, 32)
D3_DEPTH = study.pick(16, 32)
D3_KS = study.pick((1,), (1, 2))
D3_REPLICAS = study.pick(2, 4)
D3_EPS = study.pick((0.05,), (0.02, 0.05))
D3_DEPTHS = study.pick((8,), (8, 16))
_S2, _S6 = 1 / math.sqrt(2), 1 / math.sqrt(6)
FRAME_FPA = np.array([[_S2, -_S2, 0, 0, 0, 0], [_S6, _S6, -2 * _S6, 0, 0, 0], [0, 0, 0, 0, 0, 1.0]])
LAB_FPA = vd.point_landmarks(3)["lab_fpa"]


def d3_field(eps, seed):
    rng = np.random.default_rng([seed, 3])
    noise = rng.standard_normal((D3_SIDE, D3_SIDE, D3_DEPTH, 3, 6))
    return rep.rows_to_p(FRAME_FPA + eps * noise)


def lab_distance(p_field):
    rows = rep.canonical_rows(rep.p_to_rows(p_field.reshape((-1,) + (3,) * 4)))
    return float(np.median(vd.distances_to_point(rows, LAB_FPA)))


def d3_maps(r, width):
    maps = r.stress[list(D3_DEPTHS), :, :, 2, 2]
    return np.stack([ndimage.gaussian_filter(m, width, mode="wrap") for m in maps])


d3 = {}
centre = (D3_SIDE // 2, D3_SIDE // 2)
for eps in D3_EPS:
    rows_out = {}
    for k in D3_KS:
        generations = 3 * k
        rng = np.random.default_rng([SEED, k, 33])
        normals = rng.standard_normal((generations, 3))
        normals = list(normals / np.linalg.norm(normals, axis=1, keepdims=True))
        per = {"axis": [], "oblique": []}
        for rep_i in range(D3_REPLICAS):
            field = d3_field(eps, SEED + 77 * rep_i)
            micro = point_load(field, centre, (0.0, 0.0, 1.0))
            micro_maps = d3_maps(micro, 2.0**k)
            for kind, nrm in (("axis", None), ("oblique", normals)):
                coarse = block_rule(field, k, nrm)
                hyper = hyperbolic_cells(coarse)
                rec = {"hyperbolic_fraction": float(hyper.mean()),
                       "lab_fpa_distance": lab_distance(coarse),
                       "micro_lab_fpa_distance": lab_distance(field)}  # fmt: skip
                if hyper.all():
                    r = point_load(coarse, centre, (0.0, 0.0, 1.0))
                    rec["l1"] = np.abs(d3_maps(r, 2.0**k) - micro_maps).sum(axis=(1, 2))
                per[kind].append(rec)
        row = {}
        for kind, recs in per.items():
            compared = [r["l1"] for r in recs if "l1" in r]
            row[kind] = {
                "hyperbolic_fraction": mean_se([r["hyperbolic_fraction"] for r in recs]),
                "lab_fpa_distance": mean_se([r["lab_fpa_distance"] for r in recs]),
                "micro_lab_fpa_distance": mean_se([r["micro_lab_fpa_distance"] for r in recs]),
                "responses": len(compared), "replicas": len(recs),
                "verdict": "compared" if len(compared) == len(recs) else "no_response",
                "l1": [mean_se([c[d] for c in compared]) for d in range(len(D3_DEPTHS))]
                if compared else None,
            }  # fmt: skip
            print(f"d=3 eps={eps} k={k} {kind:7s} hyperbolic fraction "
                  f"{row[kind]['hyperbolic_fraction']['mean']:.4f} lab-FPA distance "
                  f"{row[kind]['lab_fpa_distance']['mean']:.4f} (micro "
                  f"{row[kind]['micro_lab_fpa_distance']['mean']:.4f}) {row[kind]['verdict']}"
                  + (f" L1 {[round(x['mean'], 4) for x in row[kind]['l1']]}"
                     if row[kind]["l1"] else ""))  # fmt: skip
        rows_out[f"k{k}"] = row
    d3[f"eps={eps}"] = rows_out
results["d3"] = d3


# %% [markdown]
# ## Figures: one realisation per case (micro, rule and naive at the largest k)

# %%
pyplot = plt()
for name, examples in figures.items():
    if len(examples) < 2:
        continue
    fig, axes = pyplot.subplots(1, 3, figsize=(15, 4))
    rplot.profiles(examples, list(DEPTHS), width=SMOOTH, ax=axes[0])
    axes[0].set_title(f"{name}: smoothed s_zz, k = {max(KS)}", fontsize=9)
    rplot.second_moment(examples, ax=axes[1])
    rplot.stress_map(examples["micro"], ax=axes[2])
    study.save_figure(fig, name.split(" (")[0].replace(" ", "_").replace("=", ""))

# %%
parameters = {
    "L": L, "H": H, "ks": list(KS), "replicas": REPLICAS, "depths": list(DEPTHS),
    "smoothing_width": SMOOTH, "load": {"x0": X0, "force": [0.0, 1.0]}, "seed": SEED,
    "refinement_factors": REFINE, "refinement_replicas": REFINE_REPLICAS,
    "convergence_ratio": CONVERGENCE_RATIO, "n_se": N_SE,
    "cases": [{"name": n, "generator": g, "params": p} for n, g, p in CASES],
    "d3": {"side": D3_SIDE, "depth": D3_DEPTH, "ks": list(D3_KS), "replicas": D3_REPLICAS,
           "eps": list(D3_EPS), "depths": list(D3_DEPTHS), "field": "frame-fixed FPA + eps "
           "Gaussian noise on the Mandel rows", "load": [0.0, 0.0, 1.0]},
    "notes": "near_pressureless eps=0.3 drawn conditioned on det q > 0 (hyperbolic draws "
             "dropped); march limiter vanleer; elliptic: frictionless base below plane H",
}  # fmt: skip
study.write(parameters, results)
