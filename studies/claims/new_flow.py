"""New rows on the RG flow itself: the pool method, where ensembles flow, d = 3 stability,
the d = 2 mirror symmetry (N2-N6, N11-N13).
"""

from __future__ import annotations

import math

from _rules import HYPERBOLIC_DROP, num

from .base import (
    AXIS_SCHEDULES,
    N2_CLEAN_RATIO,
    N2_FLAT_SLOPE,
    N2_GROWTH_SLOPE,
    OBLIQUE_SCHEDULES,
    RATE_RULE,
    Missing,
    _mirror,
    _part_b,
    _range,
    _rate_text,
    _rate_verdict,
    claim,
    pm,
)


@claim("N2", "new: pool method", "how many generations a pool of size N supports", False)
def _n2(res):
    s = res.get("pool_trust", "summary")
    lat = res.get("pool_trust", "lattice")
    flat = abs(s["fit_slope"]) < N2_FLAT_SLOPE
    grows = s["fit_slope_ks_0.1"] > N2_GROWTH_SLOPE
    clean = lat["max_ks_over_iid95"] < N2_CLEAN_RATIO
    parts = [("detectable distortion after a number of generations independent of N"
              if flat else "detectable distortion later for larger N")
             + f" (fit slope {s['fit_slope']:.2f} per log2 N)"]
    if grows:
        parts.append(f"gross distortion (KS > 0.1) after {s['fit_slope_ks_0.1']:.2f} log2 N "
                     f"{s['fit_intercept_ks_0.1']:+.1f} generations")
    parts.append("lattice mode shows none" if clean else "lattice mode distorts too")
    return (s["text"], "new: " + "; ".join(parts), "pool_trust.json: summary",
            f"N-independent if |fit slope of the detection generation| < {num(N2_FLAT_SLOPE)} "
            f"per log2 N; gross distortion grows with N if its fit slope > "
            f"{num(N2_GROWTH_SLOPE)}; lattice clean if its maximal KS stays below "
            f"{num(N2_CLEAN_RATIO)} x the iid 95 % level")


@claim("N3", "new: FPA with random axes, d=3", "the first-wave claim: a drift away from FPA "
       "(about +0.06 per generation in log distance, from a 12-generation fit)", False)
def _n3(res):
    s = res.get("fpa_axes_drift", "summary")
    cases = res.get("fpa_axes_drift", "cases")
    axis, obl, lat, d2 = s["axis"], s["oblique"], s["lattice"], s["d2"]
    text = []
    for name, g in (("axis-aligned normals", axis), ("oblique normals", obl),
                    ("lattice", lat), ("d=2 control", d2)):
        text.append(
            f"{name} ({', '.join(g['schedules'])}; N={', '.join(map(str, g['ns']))}; "
            f"{'/'.join(map(str, g['generations']))} generations): verdicts "
            f"{', '.join(g['verdicts'])}; early slope {_range(g['early_slope_range'])}, late "
            f"{_range(g['late_slope_range'])}/gen; turnovers {g['n_turnovers']} of "
            f"{g['n_cases']}" + (f" at g = {_range(g['turnover_range'], 3)}"
                                 if g["turnover_range"] else "")
            + f"; distance to the lab-aligned FPA point at the end "
            f"{_range(g['lab_fpa_final_range'])}; chi median {_range(g['chi_final_range'])}")
    parts = []
    transient = axis["n_turnovers"] == axis["n_cases"] and axis["early_slope_range"][0] > 0
    axis_cases = {k: c for k, c in cases.items() if c.get("group") == "axis"}
    limited = {k: c for k, c in axis_cases.items() if c["verdict"] == "pool-limited"}
    decided = {c["verdict"] for k, c in axis_cases.items() if k not in limited}
    if decided == {"stable"} and transient:
        near = "onto the lab-aligned FPA point (admissible stresses diagonal in the joining " \
               "frame)" if axis["nearest"] == ["lab_fpa"] else \
               "towards " + ", ".join(axis["nearest"])
        parts.append("with axis-aligned normals the early drift is a transient: growth then "
                     f"decay, turnover at g = {_range(axis['turnover_range'], 3)}, then the "
                     f"population approaches FPA (asymptotic verdict stable), converging {near}")
        if limited:
            parts[-1] += " (pool-limited, so not counted: " + ", ".join(
                f"N={c['n']} {c['schedule']} eps={c['eps']} trusted to g = "
                f"{c['trusted_generations']}" for c in limited.values()) + ")"
    else:
        parts.append("axis-aligned normals: " + ", ".join(
            sorted({c["verdict"] for c in axis_cases.values()})))
    if obl["verdicts"] == ["unstable"]:
        parts.append("with oblique normals it leaves FPA and settles away from it (chi median "
                     f"{_range(obl['chi_final_range'])}; asymptotic verdict unstable)")
    elif "unstable" in obl["verdicts"] or obl["early_slope_range"][0] > 0:
        parts.append("with oblique normals it leaves FPA (verdicts "
                     f"{', '.join(obl['verdicts'])}; chi median {_range(obl['chi_final_range'])}"
                     f" at the end)")
    else:
        parts.append("oblique normals: " + ", ".join(obl["verdicts"]))
    if set(lat["verdicts"]) <= {"transient", "pool-limited"}:
        parts.append(f"lattice mode reaches only {lat['generations'][0]} generations: it sees "
                     f"the early drift ({_range(lat['early_slope_range'])}/gen), not the "
                     "asymptotics")
    corrected = decided == {"stable"} and transient
    verdict = ("corrected: " if corrected else "new: ") + "; ".join(parts)
    eps = sorted({c["eps"] for c in cases.values()})
    verdict += f" (d=3 fpa_random_axes, isotropic 0, eps {_range(eps)})"
    return (" | ".join(text), verdict, "fpa_axes_drift.json: summary, cases",
            "per case, the asymptotic verdict of rgflow.verdicts (trusted horizon from N/4, "
            "late vs previous window, turnover = early and late windows of opposite sign); "
            "'corrected' if every axis-aligned case turns over from an early positive drift "
            "and every one that is not pool-limited ends stable; the nearest named constraint "
            "is the landmark closest at the end")


@claim("N6", "new: broad ensembles, d=3", "where broad ensembles end in d = 3 (Gaussian, broad "
       "pressureless, random-frame FPA, FPA with a broad isotropic part), axis-aligned vs "
       "oblique joining normals", False)
def _n6(res):
    cases = res.get("broad_flow", "cases")
    d3 = {k: c for k, c in cases.items() if c["dim"] == 3}
    if not d3:
        raise Missing("broad_flow: no d = 3 cases")
    parts = []
    for c in d3.values():
        parts.append(f"{c['ensemble']} {c['schedule']}: {c['verdict']} at g = "
                     f"{c['verdict_generation']} (trusted {c['trusted_generations']} of "
                     f"{c['generations']}), chi median {pm(c['chi_median_final'], 2)}, width "
                     f"{pm(c['width_final'], 2)}, nearest {c['nearest_point']} "
                     f"{c['landmark_final'][c['nearest_point']]:.2g}, FPA set "
                     f"{c['landmark_final']['fpa_set']:.2g}")
    by_schedule = {}
    for c in d3.values():
        by_schedule.setdefault(c["schedule"], set()).add(c["verdict"])
    verdict = "new: " + "; ".join(f"{s}: {', '.join(sorted(v))}"
                                  for s, v in sorted(by_schedule.items()))
    return ("; ".join(parts), verdict, "broad_flow.json: cases",
            "per case rgflow.verdicts.law_verdict (broad_flow.py, the pool at its trusted "
            "horizon), grouped by schedule")


@claim("N4", "new: stress propagation, d=2", "does coarse-graining keep stress transmission "
       "wave-like (hyperbolic)?", False)
def _n4(res):
    s = res.get("propagation_type", "summary")
    drops, total = s["n_dropping"], s["n_cases"]
    verdict = ("new: yes, every ensemble keeps its hyperbolic fraction" if drops == 0 else
               "new: no, every ensemble loses hyperbolic members" if drops == total else
               f"new: partly ({drops} of {total} runs lose more than {num(HYPERBOLIC_DROP)} of "
               "hyperbolic "
               "members; the elliptic cone is invariant, the hyperbolic set is not)")
    return (s["text"], verdict, "propagation_type.json: summary, cases",
            "counts the runs whose hyperbolic fraction falls by more than "
            f"{num(HYPERBOLIC_DROP)} from generation 0 to the last (studies/propagation_type.py, "
            "studies/_rules.HYPERBOLIC_DROP): none -> yes, all -> no, else partly")


@claim("N5", "new: grain-level ensembles", "where constraints of real packing geometry flow", False)
def _n5(res):
    s = res.get("grains_ensembles", "flow_summary")
    flows = res.get("grains_ensembles", "flows")
    verdicts = sorted({v for f in flows.values() for v in f.get("verdicts", [])})
    caveat = ("; caveat: these pool runs are longer than the generations a pool of this size "
              "supports for heavy-tailed laws (row N2), so the pool verdicts are tentative")
    return (s["text"], "new: real-geometry ensembles flow to " + ", ".join(verdicts) + caveat,
            "grains_ensembles.json: flows",
            "the set of per-run verdicts of rgflow.grains (narrow / broad by the spread of chi)")


@claim("N11", "new: d = 3 pressureless", "d = 3 near-pressureless at eps = 0.1: does it "
       "leave the pressureless set?", False)
def _n11(res):
    case = _part_b(res, 3, "near_pressureless", 0.1)
    late = case["slope_late"]
    kick = {"rate": late["mean"], "rate_error": late["se"],
            "window_trusted": case["verdict"] != "pool-limited"}
    verdict_rate = _rate_verdict(kick, case.get("replicas"))
    chi0, chi1 = case["chi_median_initial"]["mean"], case["chi_median_final"]["mean"]
    horizon = int(case["trusted_generations"])
    series = case.get("series", {}).get("chi_quantiles")
    chi_end = float(series[-1][3]) if series else math.nan  # the median at the run's end
    verdict = {"unstable": "new: leaves the pressureless set (the distance to it grows)",
               "stable": "new: returns to the pressureless set",
               "neutral": "new: neither leaves nor returns within the trusted run",
               "pool-limited": (
                   f"pool-limited: trusted to g = {case['trusted_generations']} of "
                   f"{case['generations']} by rgflow.trust; the slow departure seen late "
                   "in the run lies past that horizon: a "
                   "statement about the map at g ~ 100, not about packings (2^30 grains is "
                   "g = 30), and not yet checked on the tree route (rgflow.tree.run_tree "
                   "reaches g = 22 in d = 3 here): the question stays open")}.get(
                       verdict_rate, "open")
    return (f"N={case['n']}, {case['generations']} generations, {case['replicas']} replicas: "
            f"median chi {chi0:.3f} at g = 0, {chi1:.3f} at the trusted horizon g = "
            f"{horizon} (blocks of 2^{horizon} grains), {chi_end:.3f} at g = "
            f"{case['generations']} (past the horizon: the map's asymptotics); late slope of log "
            f"distance to the set {_rate_text(kick)}/gen (generations {case['window'][0]:.0f}-"
            f"{case['window'][1]:.0f}, trusted to {case['trusted_generations']}); asymptotic "
            f"verdict {case['verdict']}; nearest named point at the end "
            f"{case['landmark_nearest']}", verdict,
            "mc_stability.json: part_b",
            RATE_RULE + " (the late-window slope of the largest N; its window is past the "
            "horizon when the scan's asymptotic verdict is pool-limited)")


@claim("N12", "new: d = 3 FPA", "d = 3 FPA with random frames under oblique joining "
       "(random_direction): the growth rate, its N and kick dependence, a second route", False)
def _n12(res):
    part = res.get("stability_spectrum", "part_a_d3_fpa_random_frames_random_direction")
    spread = res.get("stability_spectrum", "spread_a")
    single = res.get("stability_spectrum", "part_b_single_step")
    tree = res.get("stability_spectrum", "part_a3_tree")
    cells, pool_verdicts = [], set()
    for n, by in part.items():
        for kick in by["kicks"]:
            pool_verdicts.add(_rate_verdict(kick))
            cells.append(f"N={n} kick {kick['kick']:.0e}: {_rate_text(kick)} on "
                         f"{kick['window']} (trusted to {kick['horizon']}, "
                         f"{kick['horizon_limited_by'] or 'run length'})")
    tree_rows = tree["tree"]
    tree_verdicts = {_rate_verdict(row, row["replicas"]) for row in tree_rows.values()}
    tree_text = "; ".join(f"tree kick {k}: {_rate_text(r)} on {r['window']} "
                          f"({r['members_final']} members at g = {r['generations']})"
                          for k, r in tree_rows.items())
    same = "; ".join(f"pool N={n} on the same window {_rate_text(r)}"
                     for n, r in tree["pool_same_window"].items())
    evolved = single["evolved_law_single_step"]
    pool = single["pool_rate"]
    if tree_verdicts == {"unstable"}:
        verdict = ("new: unstable (tree route, no resampling: "
                   + ", ".join(f"{_rate_text(r)}/gen" for r in tree_rows.values()) + ")")
        agree_all = all(tree["pool_agrees_with_tree"].values())
        verdict += ("; the pool agrees with the tree on the same window at every N" if agree_all
                    else "; the pool disagrees with the tree on the same window at N = "
                    + ", ".join(n for n, ok in tree["pool_agrees_with_tree"].items() if not ok))
        verdict += (f"; the pool's asymptotic rate ({spread['min']:+.3f} to {spread['max']:+.3f}"
                    f"/gen, generations {next(iter(part.values()))['kicks'][0]['window']}) lies "
                    "past its trusted horizon (genealogy bound of the heavy-tailed frame law): "
                    + "/".join(sorted(pool_verdicts)) + " by rule")
    else:
        verdict = "not established: tree route " + "/".join(sorted(tree_verdicts))
    return ("; ".join(cells) + f" | {tree_text} | {same} | single step (fresh parents, evolved "
            f"law) {_rate_text(evolved)} vs pool {_rate_text(pool)}", verdict,
            "stability_spectrum.json: part_a, spread_a, part_a3_tree, part_b_single_step",
            RATE_RULE + "; new-unstable if the tree route's rate is unstable at both kicks; "
            "the pool agrees with the tree if within 3 combined se on the same window",
            "tree-route rate " + _rate_text(next(iter(tree_rows.values()))) + "/gen")


@claim("N13", "new: symmetry", "an exact symmetry of the d = 2 join makes the pressureless and "
       "the lab-aligned FPA comparisons one measurement", True)
def _n13(res):
    on = {s: _mirror(res, s) for s in ("alternating", "random_axis", "random_direction")}
    holds = [s for s, v in on.items() if v]
    every_axis = all(on[s] for s in AXIS_SCHEDULES)
    no_oblique = not any(on[s] for s in OBLIQUE_SCHEDULES)
    verdict = ("new: with axis-aligned normals (" + ", ".join(holds) + ") the join commutes "
               "exactly with q_yy -> -q_yy, which sends the pressureless point (1, 1, 0) onto "
               "the lab FPA point (1, -1, 0); oblique normals (random_direction) break it"
               if every_axis and no_oblique else
               "open: the mirror symmetry is not as expected")
    return (", ".join(f"{s}: {'holds' if v else 'broken'}" for s, v in on.items()), verdict,
            "stability_spectrum.json: symmetries (symbolic.symmetries, exact)",
            "new if the exact symmetry group of the schedule's normals holds q_yy -> -q_yy for "
            "every axis-aligned schedule (" + ", ".join(AXIS_SCHEDULES) + ") and for no "
            "oblique one (" + ", ".join(OBLIQUE_SCHEDULES) + ")")
