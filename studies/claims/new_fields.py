"""New rows that test the 2x1 rule against other routes: the direct solve, the point-load
response, simulated packings (N7-N10, N14-N18).
"""

from __future__ import annotations

import math

from _rules import (
    ALIGNMENT_RULE,
    CONSTRAINT_RULE,
    DEM_RULE,
    DIRECT_RULE,
    RESPONSE_CLASS_RULE,
    RESPONSE_PRACTICAL_FRACTION,
    constraint_class,
    num,
    practically_same,
)

from .base import (
    N7_ORDER,
    N7_SE,
    N7_SLACK,
    N9_MIN_GAP,
    N9_SE,
    N10_SE,
    N10_SHRINK_SLOPE,
    N10_SPREAD_SE,
    N15_MIN_STATES,
    N15_NEAR,
    N15_TREND_SE,
    N15_WINDOW,
    _flow_rule,
    _range,
    _tally,
    claim,
    pm,
)


def _f(x, spec: str = ".2g") -> str:
    """A number of the JSON (None for a fit with too few points) as text."""
    return "n/a" if x is None else format(x, spec)


def _nan(x) -> float:
    return math.nan if x is None else float(x)


def _converges(ref) -> bool:
    """homogenize's own convergence: its tol met for every seed of the refinement check."""
    return bool(ref.get("converged"))


def _direct_case(res, key, name):
    row = res.get("rule_vs_direct", "summary", key, name)
    ref = res.get("rule_vs_direct", "refinement").get(f"{'d3' if key == 'd3' else 'd2'} {name}")
    return row, ref


@claim("N7", "new: the 2x1 rule against the direct solve, d=2 elliptic",
       "how far is the paper's 'crude' 2x1 rule from the exact effective constraint of a "
       "near-pressureless field (every cell elliptic)?", "direct solve")
def _n7(res):
    order = res.get("rule_vs_direct", "summary", "eps_order_d2_refined", "near_pressureless")
    coarse = res.get("rule_vs_direct", "summary", "eps_order_d2", "near_pressureless")
    parts, resolved_all, converging = [], True, True
    for name in ("near_pressureless eps=0.01", "near_pressureless eps=0.03",
                 "near_pressureless eps=0.1"):
        row, ref = _direct_case(res, "d2", name)
        resolved_all &= bool(row["resolved_sides"]) and row["resolved_sides"] == \
            row["converged_sides"]
        converging &= _converges(ref)
        parts.append(f"{name}: error at L = {row['largest_side']} {pm(row['error_at_largest'], 2)}"
                     f" ({row['growth']} with L, slope {_f(row['growth_fit']['slope'])} ± "
                     f"{_f(row['growth_fit']['se'])}); refined truth resolved at L = "
                     f"{row['resolved_sides']} of the converged {row['converged_sides']} (tried "
                     f"{row['refined_sides']}); refinement steps "
                     f"{', '.join(f'{x:.1e}' for x in ref['steps_median'])}")
    slope, se = _nan(order["slope"]), _nan(order["se"])
    second = math.isfinite(slope) and abs(slope - N7_ORDER) <= N7_SE * se + N7_SLACK
    verdict = (f"new: the rule's error is of order eps^{_f(order['slope'], '.2f')} (refined "
               f"truth, L = {order['side']}; against the unrefined solve "
               f"eps^{_f(coarse['slope'], '.2f')}, L = {coarse['side']})")
    verdict += ", second order" if second else ", not second order"
    verdict += ("; resolved at every size where the truth converged" if resolved_all else
                "; not resolved at every size where the truth converged")
    verdict += ("; the direct solve converges under refinement" if converging else
                "; the direct solve does not converge under refinement for every eps")
    return (" | ".join(parts), verdict, "rule_vs_direct.json: summary, refinement",
            DIRECT_RULE + f"; second order if |slope - {num(N7_ORDER)}| <= {num(N7_SE)} se + "
            f"{num(N7_SLACK)}")


@claim("N8", "new: the 2x1 rule against the direct solve, d=2 hyperbolic and broad",
       "near-FPA, FPA with random axes, Gaussian and grain-level fields: is there a converged "
       "truth, and how far is the rule from it?", "direct solve")
def _n8(res):
    names = ("near_fpa eps=0.01", "near_fpa eps=0.03", "near_fpa eps=0.1", "fpa_random_axes",
             "fpa_random_axes iso=0.1", "gaussian")
    parts, unconverged, unresolved = [], [], []
    for name in names:
        row, ref = _direct_case(res, "d2", name)
        if not _converges(ref):
            unconverged.append(name)
        if not row["resolved_sides"]:
            unresolved.append(name)
        parts.append(f"{name}: rule error (unrefined solve) at L = {row['largest_side']} "
                     f"{pm(row['error_at_largest'], 2)}, {row['growth']} with L; refinement "
                     f"steps {', '.join(f'{x:.2g}' for x in ref['steps_median'])} (hyperbolic "
                     f"cells {ref['hyperbolic_fraction']:.2f}); resolved at L = "
                     f"{row['resolved_sides']}; counts {row['counts']}")
    grains = res.get("rule_vs_direct", "summary", "grains")
    parts.append(f"grains (Voronoi): rule error at L = {grains['largest_side']} "
                 f"{pm(grains['error_at_largest'], 2)}, counts {grains['counts']} (no refined "
                 "truth: a grain field is its cells)")
    verdict = (f"new: the direct solve does not converge under refinement for "
               f"{len(unconverged)} of {len(names)} cases ({', '.join(unconverged) or 'none'}): "
               "there is no periodic truth for them, and no statement of the rule's error is "
               "made against it (the well-posed test of those fields is the point-load "
               "response, row N14); "
               f"the rule's error is resolved against a refined truth for "
               f"{len(names) - len(unresolved)} of {len(names)}")
    return (" | ".join(parts), verdict, "rule_vs_direct.json: summary, refinement",
            DIRECT_RULE)


@claim("N9", "new: the 2x1 rule against the direct solve, d=3",
       "the same in d = 3, and whether the exact solution shares the RG's lab-aligned FPA "
       "attractor (axis-aligned vs oblique joining)", "direct solve")
def _n9(res):
    scan = res.get("rule_vs_direct", "d3")
    parts, closer = [], []
    for name, by_side in scan.items():
        row, ref = _direct_case(res, "d3", name)
        big = by_side[str(row["largest_side"])]
        parts.append(f"{name}: rule error at L = {row['largest_side']} "
                     f"{pm(big.get('rule_error'), 2)}, oblique rule "
                     f"{pm(big.get('oblique_rule_error'), 2)}; "
                     f"distance to lab FPA exact {pm(big.get('exact_lab_fpa'), 2)}, rule "
                     f"{pm(big.get('rule_lab_fpa'), 2)}, oblique rule "
                     f"{pm(big.get('oblique_rule_lab_fpa'), 2)}; refinement "
                     f"{'converges' if _converges(ref) else 'does not converge'}; counts "
                     f"{row['counts']}")
        ex, ru = big.get("exact_lab_fpa"), big.get("rule_lab_fpa")
        if ex and ru:
            gap = _nan(ex["mean"]) - _nan(ru["mean"])
            if gap > N9_SE * math.hypot(_nan(ex["se"]), _nan(ru["se"])) and gap > N9_MIN_GAP:
                closer.append(name)
    verdict = ("new: the axis-aligned rule ends closer to the lab-aligned FPA point than the "
               f"exact solve for {', '.join(closer)}" if closer else
               "new: the axis-aligned rule is not materially closer to the lab-aligned FPA point "
               "than the exact solve in any case (L <= 16, far short of the RG's approach)")
    return (" | ".join(parts), verdict, "rule_vs_direct.json: d3, summary, refinement",
            DIRECT_RULE + "; 'closer' if the exact minus the rule's mean distance to lab FPA "
            f"at the largest L exceeds both {num(N9_SE)} combined se and {num(N9_MIN_GAP)}")


@claim("N10", "new: stability asked of the direct solve, d=2",
       "near-pressureless and near-FPA fields: does the exact effective constraint of a field "
       "of L x L cells approach the invariant set as the rule predicts (spread ~ 1/L, "
       "displacement O(eps^2))?", "direct solve")
def _n10(res):
    parts, verdicts = [], []
    for family, coord in (("near_pressureless", "pressureless"), ("near_fpa", "fpa")):
        for eps in ("0.01", "0.03", "0.1"):
            name = f"{family} eps={eps}"
            row, ref = _direct_case(res, "d2", name)
            ex, ru = row[f"exact_{coord}_final"], row[f"rule_{coord}_final"]
            fe, fr = row[f"exact_{coord}_spread_fit"], row[f"rule_{coord}_spread_fit"]
            parts.append(f"{name}: distance to the {coord} set at L = {row['largest_side']} "
                         f"exact {pm(ex, 2)}, rule {pm(ru, 2)}; spread over replicas ~ L^"
                         f"{_f(fe['slope'], '.2f')}±{_f(fe['se'], '.2f')} exact, L^"
                         f"{_f(fr['slope'], '.2f')}±{_f(fr['se'], '.2f')} rule")
            shrinking = _nan(fe["slope"]) + N10_SPREAD_SE * _nan(fe["se"]) < N10_SHRINK_SLOPE
            farther = (_nan(ex["mean"]) - N10_SE * _nan(ex["se"])
                       > _nan(ru["mean"]) + N10_SE * _nan(ru["se"]))
            converged = _converges(ref)
            verdicts.append(f"{name}: exact spread {'shrinks' if shrinking else 'does not shrink'}"
                            f"{', exact farther from the set than the rule' if farther else ''}"
                            f"{'' if converged else ' (direct solve not converged)'}")
    return (" | ".join(parts), "new: " + "; ".join(verdicts),
            "rule_vs_direct.json: summary",
            "set coordinates sqrt(1 - chi) (pressureless) and sqrt(chi) (FPA); the spread "
            f"'shrinks' if the slope of log(spread over replicas) vs log L + "
            f"{num(N10_SPREAD_SE)} se < {num(N10_SHRINK_SLOPE)} (sizes L >= 8); 'farther' if "
            f"exact mean - {num(N10_SE)} se > rule mean + {num(N10_SE)} se at the largest L; "
            "convergence as in row N8")


@claim("N14", "new: response", "the 2x1 rule against the point-load response of a slab (d = 2), "
       "the well-posed test where the periodic direct solve has no truth", "direct solve")
def _n14(res):
    cases = res.get("response_vs_rule", "cases")
    replicas = res.parameters("response_vs_rule", "replicas")
    counts, margins = {}, {}
    for name, case in cases.items():
        rows = [c for c in case["comparison"].values() if c.get("in_range")]
        trusted = [c["rule_vs_naive"] for c in rows]
        counts[name] = {v: trusted.count(v) for v in sorted(set(trusted))}
        # the margin between the two coarse fields' responses, as a fraction of the load and
        # of the realisation spread, in the converged rows
        margins[name] = [(abs(c["naive_minus_rule"]["mean"]), c["spread_l1"]["mean"],
                          min(c["rule_l1"]["mean"], c["naive_l1"]["mean"])) for c in rows
                         if c.get("naive_minus_rule") and c.get("spread_l1")]
    elliptic = {k: v for k, v in counts.items() if k.startswith("near_pressureless")}
    hyperbolic = {k: v for k, v in counts.items() if k not in elliptic}

    def majority(by):
        return max(by, key=by.get) if by else "no converged row"

    hyp = {k: majority(v) for k, v in hyperbolic.items()}
    ell = {k: majority(v) for k, v in elliptic.items()}
    parts = []
    if hyp:
        parts.append("hyperbolic disorder: " + ", ".join(f"{k}: {v}" for k, v in hyp.items()))
    if ell:
        parts.append("elliptic disorder: " + ", ".join(f"{k}: {v}" for k, v in ell.items()))

    def margin_text(name):
        m = margins[name]
        return (f"margin {_range([x for x, _, _ in m])} of the load, "
                f"{_range([x / sp for x, sp, _ in m])} of the realisation spread "
                f"{_range([sp for _, sp, _ in m])}")

    same = [k for k, m in margins.items() if m and all(practically_same(x, sp)
                                                        for x, sp, _ in m)]
    differ = [k for k, m in margins.items() if m and k not in same]
    better = [k for k, v in {**hyp, **ell}.items() if v == "rule_better"]
    if better:
        verdict = "new: the rule beats naive block averaging for " + ", ".join(better)
    else:
        verdict = ("new: the 2x1 rule and naive block averaging of q give practically the same "
                   "coarse field for the point-load response in "
                   + (", ".join(f"{k} ({margin_text(k)})" for k in same) or "no case"))
        if differ:
            verdict += ("; they differ by more in " + ", ".join(
                f"{k} ({margin_text(k)}; {hyp.get(k) or ell.get(k)})" for k in differ))
        verdict += "; by the paired test: " + "; ".join(parts)
    measured = "; ".join(
        f"{k}: " + ", ".join(f"{n} {v}" for v, n in by.items()) + " (converged rows)"
        + (f", {margin_text(k)}" if margins[k] else "")
        for k, by in counts.items())
    return (measured, verdict, "response_vs_rule.json: cases",
            f"per case, the class ({RESPONSE_CLASS_RULE}; over {replicas} realisations, "
            "studies/_rules.response_class, applied by studies/response_vs_rule.py) that most "
            "rows in the converged range take; unconverged rows are left out; practically the "
            "same coarse field where in every converged row the margin |L1(naive) - L1(rule)| "
            f"is below {num(RESPONSE_PRACTICAL_FRACTION)} of the realisation spread (the L1 "
            "distance between two realisations' microscopic responses)")


@claim("N17", "new: response, d=3", "the d = 3 point-load response: does the axis-aligned rule's "
       "coarse field (on its way to the lab-aligned FPA attractor) carry the microscopic "
       "response, and does the oblique rule's?", "direct solve")
def _n17(res):
    d3 = res.get("response_vs_rule", "d3")
    parts, mixed, kept, worst = [], [], [], 0.0
    for eps, by_k in d3.items():
        for k, row in by_k.items():
            for kind in ("axis", "oblique"):
                r = row[kind]
                frac = r["hyperbolic_fraction"]["mean"]
                text = (f"{eps} {k} {kind}: hyperbolic cells {frac:.3f}, lab-FPA distance "
                        f"{r['lab_fpa_distance']['mean']:.4f} (micro "
                        f"{r['micro_lab_fpa_distance']['mean']:.4f})")
                if r["l1"]:
                    l1 = [x["mean"] for x in r["l1"]]
                    text += ", L1 to micro " + ", ".join(f"{x:.3f}" for x in l1)
                    if kind == "oblique":
                        worst = max(worst, max(l1))
                # a response exists only where every coarse cell of every replica is hyperbolic
                (kept if r["responses"] == r["replicas"] else mixed).append(f"{eps} {k} {kind}")
                parts.append(text)
    axis_mixed = [c for c in mixed if c.endswith("axis")]
    oblique_kept = [c for c in kept if c.endswith("oblique")]
    n_cases = sum(len(by_k) for by_k in d3.values())
    verdict = (f"new: the axis-aligned rule's coarse fields are mixed-type in {len(axis_mixed)} "
               f"of {n_cases} (eps, k) cases, so no well-posed response of them exists to "
               f"compare (the d = 2 question has no d = 3 answer there); the oblique rule keeps "
               f"every cell hyperbolic in {len(oblique_kept)} of {n_cases}, its response within "
               f"L1 {worst:.3f} of the microscopic one (fraction of the load, smoothed over 2^k)")
    return (" | ".join(parts), verdict, "response_vs_rule.json: d3",
            "a coarse field has a response only if every cell of every replica is hyperbolic "
            "(the march refuses mixed-type fields); L1 = sum over a plane of |smoothed s_zz "
            "(coarse) - smoothed s_zz (micro)| for a unit load, the largest over the planes and "
            "cases that have one", f"axis mixed in {len(axis_mixed)} of {n_cases}")


@claim("N18", "new: real packings, response", "the point-load response of a simulated "
       "frictional slab (LAMMPS, gravity, rigid floor) against rgflow.response on the slab's own "
       "constraint field, and on its 2x1-rule and naive coarse fields", False)
def _n18(res):
    verdicts = res.get("dem_response", "verdicts")
    shallow = res.get("dem_response", "verdicts_shallow")
    spread, flat = res.get("dem_response", "spread_l1"), res.get("dem_response", "flat_l1")
    width = res.get("dem_response", "dem_width")
    sums = res.get("dem_response", "sum_rule_worst")

    def entry(name, v):
        l1 = v.get("l1")
        number = (f", L1 {l1['mean']:.2f}" + (f" ± {l1['se']:.2f}" if l1.get("se") else "")
                  if l1 else "")
        return f"{name}: {v['verdict']}{number}"

    measured = ("all rows: " + "; ".join(entry(k, v) for k, v in verdicts.items())
                + " | shallow rows: " + "; ".join(entry(k, v) for k, v in shallow.items())
                + f" | replica spread L1 {spread['mean']:.2f} ± {spread['se']:.2f}, flat profile "
                f"{flat['mean']:.2f} ± {flat['se']:.2f}; DEM width at depth "
                f"{width['depth'][-1]:g}: {width['mean'][-1]:.1f} diameters (log slope "
                f"{width['log_slope']:.2f}); sum rule worst {sums['plane']:.1e} of the load")
    kinds = {k: v["verdict"].split(" ")[0] for k, v in verdicts.items()}
    refused = [k for k, v in kinds.items() if v == "refused"]
    matched = [k for k, v in kinds.items() if v in ("matches", "partial")]
    failed = [k for k, v in kinds.items() if v == "fails"]
    shallow_partial = [k for k, v in shallow.items() if v["verdict"] in ("matches", "partial")]
    if matched:
        verdict = "new: the response of " + ", ".join(matched) + " follows the DEM response"
    else:
        verdict = ("new: no field's response follows the DEM response: "
                   f"{', '.join(refused) or 'none'} refused (mixed type), "
                   f"{', '.join(failed) or 'none'} fail (farther than the replica spread)")
    if shallow_partial:
        verdict += "; on the shallow rows partial for " + ", ".join(shallow_partial)
    return (measured, verdict, "dem_response.json: verdicts, verdicts_shallow",
            "per field the study's verdict (studies/dem_response.py, studies/_rules.dem_class: "
            f"L1 of unit-sum profiles against each replica's own DEM profile; {DEM_RULE})",
            f"{len(refused)} refused, {len(failed)} fail of {len(kinds)}")


def _at_isostaticity(states) -> dict | None:
    """Weighted least-squares lines of the grain residual, its shuffled control and their
    difference against z - 3, over the states with z - 3 <= N15_WINDOW, evaluated at z = 3
    (value and standard error); None with fewer than N15_MIN_STATES such states."""
    near = [st for st in states if st["z_minus_3"] <= N15_WINDOW]
    if len(near) < N15_MIN_STATES or len({st["z_minus_3"] for st in near}) < 2:
        return None
    x = [st["z_minus_3"] for st in near]
    out = {"states": len(near), "nearest": min(x)}
    for name, get in (("measured", lambda g: g["measured"]), ("control", lambda g: g["control"]),
                      ("difference", lambda g: g["difference"])):
        y = [get(st["grain"])["mean"] for st in near]
        se = [get(st["grain"])["se"] for st in near]
        if not all(math.isfinite(e) and e > 0 for e in se):
            return None
        w = [1.0 / e**2 for e in se]
        sw = sum(w)
        mx = sum(wi * xi for wi, xi in zip(w, x, strict=True)) / sw
        my = sum(wi * yi for wi, yi in zip(w, y, strict=True)) / sw
        sxx = sum(wi * (xi - mx) ** 2 for wi, xi in zip(w, x, strict=True))
        slope = sum(wi * (xi - mx) * (yi - my) for wi, xi, yi in zip(w, x, y, strict=True)) / sxx
        value = my - slope * mx  # the line at z - 3 = 0
        out[name] = {"mean": value, "se": math.sqrt(1.0 / sw + mx**2 / sxx), "slope": slope}
    return out


@claim("N15", "new: real packings", "does the stress measured in a simulated frictional packing "
       "obey the local constraint the paper derives from the contact geometry (eq. 2), per "
       "grain and per coarse cell, and at isostaticity?", False)
def _n15(res):
    states = res.get("real_packings", "constraint")
    scales = ("grain", "cell2", "cell4")
    by_scale = {s: [st[s]["verdict"] for st in states.values() if s in st] for s in scales}
    # the trend toward isostaticity: least-squares slope of the grain residual ratio
    # (measured / control) against z - 3, over states, with its standard error
    zm3 = [st["z_minus_3"] for st in states.values()]
    ratio = [st["grain"]["measured"]["mean"] / st["grain"]["control"]["mean"]
             for st in states.values()]
    slope = se = math.nan
    n = len(zm3)
    if n >= N15_MIN_STATES and max(zm3) > min(zm3):
        mx, my = sum(zm3) / n, sum(ratio) / n
        sxx = sum((x - mx) ** 2 for x in zm3)
        slope = sum((x - mx) * (y - my) for x, y in zip(zm3, ratio, strict=True)) / sxx
        rss = sum((y - my - slope * (x - mx)) ** 2 for x, y in zip(zm3, ratio, strict=True))
        se = math.sqrt(rss / (n - 2) / sxx)
    nearest = min(states.values(), key=lambda st: st["z_minus_3"])
    limit = _at_isostaticity(list(states.values()))
    measured = (f"{len(states)} (friction, pressure) states, 250 grains, replicas "
                f"{nearest['grain']['measured']['n']}: per grain {_tally(by_scale['grain'])}; "
                f"cells of 2 a side {_tally(by_scale['cell2'])}; of 4 a side "
                f"{_tally(by_scale['cell4'])}; nearest isostaticity (friction "
                f"{nearest['friction']:g}, p = {nearest['pressure']:g}, z - 3 = "
                f"{nearest['z_minus_3']:.3f}) residual {nearest['grain']['measured']['mean']:.3f}"
                f" vs control {nearest['grain']['control']['mean']:.3f}; slope of residual/"
                f"control vs z - 3: {_f(slope, '.3f')} ± {_f(se, '.3f')}")
    if limit:
        m, c, d = limit["measured"], limit["control"], limit["difference"]
        measured += (f"; at z = 3 (lines over the {limit['states']} states with z - 3 <= "
                     f"{num(N15_WINDOW)}): residual {m['mean']:.3f} ± {m['se']:.3f}, control "
                     f"{c['mean']:.3f} ± {c['se']:.3f}, control - residual {d['mean']:.3f} ± "
                     f"{d['se']:.3f}")
    if limit is None:
        head = (f"at isostaticity open (fewer than {N15_MIN_STATES} states with z - 3 <= "
                f"{num(N15_WINDOW)})")
    elif limit["nearest"] > N15_NEAR:
        head = (f"at isostaticity undecided (nearest state z - 3 = {limit['nearest']:.3f} > "
                f"{num(N15_NEAR)})")
    else:
        head = "at isostaticity " + constraint_class(
            limit["difference"]["mean"], limit["difference"]["se"], limit["measured"]["mean"],
            limit["control"]["mean"])
    grain = by_scale["grain"]
    if grain and all(v == "obeyed" for v in grain):
        states_text = "obeyed per grain in every state"
    elif grain and all(v != "not obeyed" for v in grain):
        states_text = "weakly obeyed per grain in every state"
    else:
        states_text = "not obeyed per grain in " + str(grain.count("not obeyed")) + " states"
    coarse = by_scale["cell2"] + by_scale["cell4"]
    tail = ("; not obeyed by coarse cells" if coarse and all(v == "not obeyed" for v in coarse)
            else "; obeyed at least weakly by some coarse cells")
    trend = ("; closer to the constraint nearer isostaticity" if math.isfinite(slope)
             and slope - N15_TREND_SE * se > 0 else "; no trend toward isostaticity resolved")
    return (measured, "new: " + head + " per grain; " + states_text + tail + trend
            + " (simulations, z - 3 >= " f"{nearest['z_minus_3']:.2f})",
            "real_packings.json: constraint",
            "at isostaticity: weighted lines of the replica-mean grain residual |q : sigma| / "
            "(|q| |sigma|), its shuffled control and their difference against z - 3 over the "
            f"states with z - 3 <= {num(N15_WINDOW)} (at least {N15_MIN_STATES}), evaluated at "
            f"z = 3 and classed by studies/_rules.constraint_class ({CONSTRAINT_RULE}); "
            f"undecided if no state has z - 3 <= {num(N15_NEAR)}; per state and scale the "
            "study's verdict by the same rule; trend resolved if the slope of residual/control "
            f"against z - 3 over at least {N15_MIN_STATES} states exceeds {num(N15_TREND_SE)} se")


@claim("N16", "new: real packings", "the RG of real packings: where the measured-geometry "
       "constraint field flows, and whether the measured stresses of blocks obey the RG's "
       "predicted block constraint", False)
def _n16(res):
    flows = res.get("real_packings", "flows")
    blocks = res.get("real_packings", "blocks")
    flow_text = "; ".join(f"{k}: {v['verdict']} ({'firm' if v['firm'] else 'tentative'}, "
                          f"{v['agreement']:.0%} agree)" for k, v in flows.items())
    block_text = "; ".join(
        f"{mu} {b}: residual {e['measured']['mean']:.3f} vs control {e['control']['mean']:.3f} "
        f"({e['verdict']}), alignment {e['alignment']['mean']:.2f} vs "
        f"{e['alignment_control']['mean']:.2f} ({e['alignment_verdict']})"
        for mu, entry in blocks.items() for b, e in entry.items())
    firm = sorted({v["verdict"] for v in flows.values() if v["firm"]})
    predicted = [e["verdict"] != "not obeyed" or e["alignment_verdict"] == "aligned"
                 for entry in blocks.values() for e in entry.values()]
    n_firm = sum(1 for v in flows.values() if v["firm"])
    verdict = ("new: measured-geometry fields flow firmly to " + (", ".join(firm) or "nothing")
               + f" in {n_firm} of {len(flows)} (friction, mode) flows, the rest tentative"
               + ("; the blocks' measured stresses follow the RG's block constraint in "
                  f"{sum(predicted)} of {len(predicted)} comparisons"))
    key = (f"flows firmly to {', '.join(firm) or 'nothing'}; blocks follow the RG in "
           f"{sum(predicted)} of {len(predicted)}")
    return (flow_text + " | " + block_text, verdict, "real_packings.json: flows, blocks",
            _flow_rule() + "; a block comparison follows the RG if its residual is at least "
            f"weakly obeyed ({CONSTRAINT_RULE}) or its alignment is {ALIGNMENT_RULE}", key)
