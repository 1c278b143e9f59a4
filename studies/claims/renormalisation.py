"""Claims of the paper's *Renormalisation of Stress Constraints*: the block map, the fixed
points and their stability (P10-P19n, N1).
"""

from __future__ import annotations

from _rules import num

from rgflow.stability.table import TREE_GENERATIONS

from .base import (
    CONTRACTION_FLOOR,
    EXACT_TOL,
    MARGINAL_FLOOR,
    OBLIQUE_SCHEDULES,
    RATE_RULE,
    RSC,
    WITHIN_SE,
    Missing,
    _case_text,
    _class_text,
    _classes,
    _mirror,
    _part_a,
    _part_b,
    _range,
    _rate_text,
    _rate_verdict,
    _spectrum,
    _window_text,
    claim,
    pm,
    within,
)


@claim("P10", RSC, "\"In two dimensions ... the renormalisation simply yields p_kl = B(p'^-1_tt "
       "p'_kl + p''^-1_tt p''_kl)\"", True)
def _p10(res):
    ex = res.get("block_map", "exact")
    ok = all(ex[k]["identity_with_published_form"] and ex[k]["rank_check_rational_points"]
             for k in ("d2_nx", "d2_ny"))
    return ("derived from force balance (sympy); exact polynomial identity with the published "
            "form for normals x and y; exact rank check vs the first-principles null space at "
            "random rational points",
            "reproduced" if ok else "corrected", "block_map.json: exact")


@claim("P11", RSC, "\"This extends to higher dimensions but the inversion indicated is less "
       "trivial\"", True)
def _p11(res):
    ex = res.get("block_map", "exact")
    ok = all(ex[k]["identity_with_published_form"] and ex[k]["rank_check_rational_points"]
             for k in ("d3_nx", "d3_ny", "d3_nz"))
    return ("d=3: q = B(Q'_tt^-1 Q' + Q''_tt^-1 Q''), Q_tt the 3x3 tangential block; exact "
            "identity for normals x, y, z and exact rank check",
            "reproduced" if ok else "corrected", "block_map.json: exact")


@claim("N1", RSC + " (numerics)", "the compiled block map agrees with first principles", False)
def _n1(res):
    a = res.get("block_map", "max_distance_combine_vs_reference")
    b = res.get("block_map", "max_distance_combine_vs_sympy")
    n = res.get("block_map", "numeric", "d2_nx", "n_points")
    ok = a < EXACT_TOL and b < EXACT_TOL
    return (f"max projector distance over {n} random pairs per normal (d=2, 3, axis and "
            f"oblique normals): combine vs combine_reference {a:.1e}, combine vs sympy {b:.1e}",
            "reproduced (new check)" if ok else "disagreement", "block_map.json: numeric")


@claim("P12", RSC, "\"Constant Fixed Points: p_ijkl = any constant tensor\"", True)
def _p12(res):
    ok = res.get("fixed_point_classes", "invariance_all_hold", "constant")
    return ("F(Q, Q) = 2 det(T) adj(T) Q exactly (a gauge transform of Q), every d and normal",
            "reproduced (for det Q_tt != 0)" if ok else "corrected",
            "fixed_point_classes.json: invariance")


@claim("P13", RSC, "\"Pressureless fixed points ... which is clearly a transitive property under "
       "the stress averaging\"", True)
def _p13(res):
    ok = res.get("fixed_point_classes", "invariance_all_hold", "pressureless")
    return ("invariance identity holds exactly (d=2: the single point q ~ I; d=3: a codim-3 "
            "set), special case v = I of an implied-constraint family",
            "reproduced" if ok else "corrected", "fixed_point_classes.json: invariance")


@claim("P14", RSC, "\"Fixed Principle Axes ... p_ijkk = 0 ... which is clearly transitive under "
       "our renormalisation\"", True)
def _p14(res):
    ok = res.get("fixed_point_classes", "invariance_all_hold", "fpa")
    return ("invariance identity holds exactly, special case u = I of the admissible-stress "
            "family {Q : Q u = 0}", "reproduced" if ok else "corrected",
            "fixed_point_classes.json: invariance")


@claim("P15", RSC, "\"The pressureless fixed point is linearly stable\" (d=2)",
       "Monte Carlo")
def _p15(res):
    classes = _classes(_spectrum(res, 2, "pressureless"))
    fluct = [v for key in (("width", "eps"), ("distance", "eps")) for v, _ in classes[key].values()]
    offset = [v for v, _ in classes[("offset", "offset")].values()]
    if all(v == "stable" for v in fluct + offset):
        verdict = "reproduced: every perturbation decays"
    elif all(v == "stable" for v in fluct) and all(v == "neutral" for v in offset):
        verdict = ("reinterpreted: stable to fluctuations (they decay at ln(1/sqrt2) per join), "
                   "neutral to a mean offset (every constant is a fixed point): the same "
                   "classes as the FPA points (rows P16, P18)")
    else:
        # name what failed: a fluctuation that is not stable, an offset neither stable nor
        # neutral
        bad = sorted({f"a fluctuation is {v}" for v in fluct if v != "stable"}
                     | {f"the mean offset is {v}" for v in offset
                        if v not in ("stable", "neutral")})
        verdict = f"not reproduced: {', '.join(bad)}"
    return (_class_text(classes), verdict, "stability_spectrum.json: table (d=2 pressureless)",
            RATE_RULE + "; reproduced if every perturbation is stable; reinterpreted if the "
            "fluctuations are stable and the mean offset neutral; else not reproduced")


@claim("P15n", RSC, "\"... and numerical investigation by R Farr\" (pressureless, d=2)", False)
def _p15n(res):
    lat = _part_a(res, "d2_pressureless", "lattice")
    pool = _part_a(res, "d2_pressureless", "pool")
    off = _part_a(res, "d2_pressureless_offset", "lattice")
    long = _part_b(res, 2, "near_pressureless", 0.01)
    contraction_ok = within(long["contraction"], 2**-0.5, floor=CONTRACTION_FLOOR)
    drift_ok = within(lat["ratio_measured_over_predicted"], 1.0)
    offset_ok = within(off["measured_final_offset"], off["predicted_final_offset"])
    ok = contraction_ok and drift_ok and offset_ok and long["verdict"] == "stable"
    return (f"d=2 near_pressureless eps=0.01 to the asymptotic regime: {_case_text(long)}; "
            f"drift of dev_n measured/predicted = {pm(lat['ratio_measured_over_predicted'])} "
            f"(lattice N={lat['n']}, eps={lat['eps']}), "
            f"{pm(pool['ratio_measured_over_predicted'])} (pool N={pool['n']}); initial offset "
            f"{off['initial_offset']} in dev_s ends at {pm(off['measured_final_offset'])} "
            f"(predicted {off['predicted_final_offset']:.4g})",
            "reproduced: fluctuations contract by 1/sqrt2 and a centred ensemble settles on "
            "the O(eps^2) floor (asymptotic verdict stable); an offset persists, as the exact "
            "recursion predicts" if ok else "not reproduced (see the numbers)",
            "mc_stability.json: part_a, part_b",
            f"reproduced if the long run's contraction is within {num(WITHIN_SE)} se + "
            f"{num(CONTRACTION_FLOOR)} of 1/sqrt2, its asymptotic verdict is stable, the lattice "
            f"drift ratio is within {num(WITHIN_SE)} se of 1 and the offset ends within "
            f"{num(WITHIN_SE)} se of the exact prediction")


@claim("P16", RSC, "\"We find such [FPA] fixed points can be neutrally stable with respect to "
       "the perturbation of small isotropic parts in p_ijkl, by analytic calculations in d=2\"",
       "Monte Carlo")
def _p16(res):
    classes = _classes(_spectrum(res, 2, "fpa_lab"))
    iso = classes[("distance", "isotropic")]
    verdicts = {v for v, _ in iso.values()}
    verdict = ("reproduced: an isotropic offset is neutral (its rate is 0 within errors under "
               "every schedule)" if verdicts == {"neutral"} else
               f"corrected: an isotropic offset is {'/'.join(sorted(verdicts))}")
    exact = res.get("fixed_point_classes", "stability", "d2_fpa")
    return (_class_text(classes) + f"; exact linear part of every join I/2: "
            f"{bool(exact['linear_part_is_half_identity'])}", verdict,
            "stability_spectrum.json: table (d=2 fpa_lab); fixed_point_classes.json",
            RATE_RULE + "; reproduced if the isotropic-offset rate is neutral under every "
            "schedule, else corrected with its class")


@claim("P16n", RSC, "FPA neutral to isotropic parts, d=2 (Monte Carlo)", False)
def _p16n(res):
    lat = _part_a(res, "d2_fpa_isotropic", "lattice")
    pool = _part_a(res, "d2_fpa_isotropic", "pool")
    ok = (within(lat["ratio_measured_over_predicted"], 1.0)
          and within(lat["variance_ratio_per_step"], 0.5, floor=CONTRACTION_FLOOR))
    return (f"isotropic drift measured/predicted {pm(lat['ratio_measured_over_predicted'])} "
            f"(lattice N={lat['n']}, eps={lat['eps']}, predicted "
            f"{lat['predicted_final_transverse'][0]:.3g}), "
            f"{pm(pool['ratio_measured_over_predicted'])} (pool N={pool['n']}); variance ratio "
            f"per join {pm(lat['variance_ratio_per_step'])}",
            "reproduced: neutral at linear order plus the exact 2nd-order drift" if ok
            else "not reproduced (see the numbers)", "mc_stability.json: part_a",
            f"reproduced if the lattice drift ratio is within {num(WITHIN_SE)} se of 1 and the "
            f"variance ratio per join within {num(WITHIN_SE)} se + {num(CONTRACTION_FLOOR)} of "
            "1/2")


def _pool_axis_text(res) -> str:
    """What the long pool runs of row N3 (fpa_axes_drift, axis-aligned normals) show past
    the tree's window: a turnover (in how many runs, where) or none, with the final distance
    to the lab-aligned FPA point; read from the numbers, empty without them."""
    try:
        axis = res.get("fpa_axes_drift", "summary")["axis"]
    except (Missing, KeyError):
        return ""
    gens = "/".join(map(str, axis["generations"]))
    if axis["n_turnovers"]:
        seen = (f"turn over in {axis['n_turnovers']} of {axis['n_cases']} runs at g = "
                f"{_range(axis['turnover_range'], 3)}")
    else:
        seen = (f"turn over in none of {axis['n_cases']} runs to g = {gens} (late slope "
                f"{_range(axis['late_slope_range'])}/gen)")
    return (f"; the pool (row N3) sees the distance {seen}, ending "
            f"{_range(axis['lab_fpa_final_range'])} from the lab-aligned FPA point (past its "
            "trusted horizon: the map's nonlinear asymptotics, not packings)")


@claim("P17", RSC, "\"... and with numerical indications in d=3\" (FPA)", False)
def _p17(res):
    narrow = _classes(_spectrum(res, 3, "fpa"))
    frames = _classes(_spectrum(res, 3, "fpa_random_frames"))
    fluct = [v for key in (("width", "eps"), ("distance", "eps")) for v, _ in narrow[key].values()]
    iso = {v for v, _ in narrow[("distance", "isotropic")].values()}
    ok = all(v == "stable" for v in fluct) and iso == {"neutral"}
    verdict = ("reproduced for narrow single-frame clouds (fluctuations stable, an isotropic "
               "offset neutral)" if ok else "not reproduced for narrow clouds (see the numbers)")
    unstable = {s: k for key, by in frames.items() for s, (v, k) in by.items() if v == "unstable"}
    oblique = {s: k for s, k in unstable.items() if s in OBLIQUE_SCHEDULES}
    axis = {s: k for s, k in unstable.items() if s not in OBLIQUE_SCHEDULES}
    if oblique:
        verdict += ("; new: FPA with random frames is unstable under oblique joining ("
                    + ", ".join(f"{s} {_rate_text(k)}/gen{_window_text(k)}"
                                for s, k in sorted(oblique.items())) + "; row N12)")
    # the tree's window reaching the physical range (rgflow.stability.table.TREE_GENERATIONS:
    # blocks of 4.2e6 grains in d = 3) makes the rate a statement about packings
    physical = bool(axis) and all(int((k.get("window") or (0, 0))[1]) >= TREE_GENERATIONS[3]
                                  for k in axis.values())
    if axis and physical:
        verdict += ("; new: under axis-aligned joining a small distance grows as well, over "
                    "the whole physical range (" + ", ".join(
                        f"{s} {_rate_text(k)}/gen{_window_text(k)}"
                        for s, k in sorted(axis.items()))
                    + ")" + _pool_axis_text(res))
    elif axis:
        verdict += ("; under axis-aligned joining the early rate is positive too ("
                    + ", ".join(f"{s} {_rate_text(k)}/gen{_window_text(k)}"
                                for s, k in sorted(axis.items()))
                    + "), but that is a statement about those generations only, so no "
                    "asymptotic instability is claimed there" + _pool_axis_text(res))
    return ("narrow: " + _class_text(narrow) + "; random frames: " + _class_text(frames),
            verdict, "stability_spectrum.json: table (d=3 fpa, fpa_random_frames)",
            RATE_RULE + "; reproduced for narrow clouds if both fluctuation rates are stable "
            "and the isotropic offset neutral under every schedule; an unstable random-frames "
            "rate under an oblique schedule (" + ", ".join(OBLIQUE_SCHEDULES) + ") is stated "
            "as an instability, one under an axis-aligned schedule only for its window, as "
            f"an instability of packings if that window reaches g = {TREE_GENERATIONS[3]} "
            f"(2^{TREE_GENERATIONS[3]} grains)")


@claim("P18", RSC, "\"The stability of the unphysical pressureless fixed points and the only "
       "marginal stability of the FPA fixed points\"", "Monte Carlo")
def _p18(res):
    press = _classes(_spectrum(res, 2, "pressureless"))
    lab = _classes(_spectrum(res, 2, "fpa_lab"))
    axes = _classes(_spectrum(res, 2, "fpa_random_axes"))
    schedules = sorted({s for key in (("width", "eps"), ("distance", "eps"))
                        for s in press[key] if s in lab[key]})
    mirrored = [s for s in schedules if _mirror(res, s)]
    # a difference counts only where the mirror does not force equality
    unmirrored = [s for s in schedules if s not in mirrored]
    differs = [s for s in unmirrored for key in (("width", "eps"), ("distance", "eps"))
               if s in press[key] and s in lab[key] and press[key][s][0] != lab[key][s][0]]
    axis_law = {s: v for s, (v, _) in axes[("distance", "eps")].items()}
    if differs:
        verdict = ("reproduced: narrow clouds near the two points have different classes "
                   f"under {', '.join(sorted(set(differs)))} (no mirror symmetry there)")
    else:
        verdict = ("not reproduced for narrow clouds: near the pressureless and the lab FPA "
                   "point they have the same classes under every schedule"
                   + (f" (under {' and '.join(mirrored)} they are mirror images by q_yy -> "
                      "-q_yy, one measurement)" if mirrored else "")
                   + "; reinterpreted: the marginality is that of disorder along the FPA set, "
                   "which the single pressureless point does not have: FPA with disordered "
                   "axes is " + ", ".join(f"{v} under {s}" for s, v in sorted(axis_law.items())))
    return ("pressureless: " + _class_text(press) + " | lab FPA: " + _class_text(lab)
            + " | disordered axes: " + _class_text(axes), verdict,
            "stability_spectrum.json: table (d=2), symmetries",
            RATE_RULE + "; reproduced if some fluctuation class of the pressureless point "
            "differs from the lab FPA point's under a schedule without the mirror symmetry; "
            "else not reproduced, with the classes of FPA with disordered axes")


@claim("P18n", RSC, "the contrast of P18 in numbers: narrow clouds vs FPA with disordered axes, "
       "d=2", False)
def _p18n(res):
    narrow_p = _part_b(res, 2, "near_pressureless", 0.01)
    narrow_f = _part_b(res, 2, "near_fpa", 0.01)
    axes = _part_b(res, 2, "fpa_random_axes", 0.0)
    contract = (within(narrow_p["contraction"], 2**-0.5, floor=CONTRACTION_FLOOR)
                and within(narrow_f["contraction"], 2**-0.5, floor=CONTRACTION_FLOOR))
    marginal = within(axes["contraction"], 1.0, floor=MARGINAL_FLOOR) and not within(
        axes["contraction"], 2**-0.5, floor=CONTRACTION_FLOOR)
    return (f"contraction per join: near_pressureless {pm(narrow_p['contraction'])}, near_fpa "
            f"{pm(narrow_f['contraction'])} (N={narrow_p['n']}); fpa_random_axes (disordered "
            f"axes) {pm(axes['contraction'])} over its first {axes['generations']} generations "
            f"(N={axes['n']}, before the pool distorts the Cauchy law, row N2)",
            "reproduced: narrow clouds contract by 1/sqrt2, FPA ensembles with disordered axes "
            "do not contract" if contract and marginal else
            "not reproduced (see the numbers)", "mc_stability.json: part_b",
            f"reproduced if both narrow contractions are within {num(WITHIN_SE)} se + "
            f"{num(CONTRACTION_FLOOR)} of 1/sqrt2 and the disordered-axes contraction is within "
            f"{num(WITHIN_SE)} se + {num(MARGINAL_FLOOR)} of 1 and not of 1/sqrt2")


@claim("P19", RSC, "\"we are not assured to have exhausted the fixed points\" (exact part)", True)
def _p19(res):
    f = res.get("fixed_point_classes", "findings")
    ok = res.get("fixed_point_classes", "invariance_all_hold")
    new = [k for k in ("admissible_stress_family", "implied_constraint_family") if ok.get(k)]
    return ("new exact invariant families: {Q : Q u = 0} for every symmetric u "
            f"({ok['admissible_stress_family']}) and {{Q : v in rowspace Q}} "
            f"({ok['implied_constraint_family']}); d=2: elliptic cone det q > 0 invariant, "
            "hyperbolic set not; d=2: every angular central Gaussian law is an exact fixed "
            "distribution. " + f["open"],
            "confirmed and extended: more invariant sets exist" if new else "open",
            "fixed_point_classes.json: findings, invariance",
            "confirmed and extended if at least one exact invariance identity beyond the "
            "paper's three classes holds")


@claim("P19n", RSC, "\"not assured to have exhausted the fixed points\": where broad ensembles "
       "flow (Monte Carlo)", False)
def _p19n(res):
    from rgflow.verdicts import LAW_VERDICT_RULE, law_verdict

    laws = res.get("stability_spectrum", "laws")
    if not laws:
        raise Missing("stability_spectrum: no laws (part E)")
    by: dict[str, list[str]] = {}
    text = []
    for e in laws:
        key = f"d{e['dim']}|{e['law']}|{e['schedule']}"
        sp, dfpa = e["observables"]["pair_distance"], e["observables"]["distance_fpa"]
        width = e["observables"]["distance_median"]["final"]
        verdict = law_verdict(sp["rate"], sp["rate_error"], width_final=width,
                              replicas=e["replicas"])
        by.setdefault(verdict, []).append(key)
        text.append(f"{key}: pair distance {_rate_text(sp)}/gen on {sp['window']}, width "
                    f"{width:.2g}, distance to FPA {dfpa['final']:.2g} ({_rate_text(dfpa)}) -> "
                    f"{verdict}")
    # the laws on the FPA set (exactly traceless, random frames): is the set itself stable
    # under them?  The perturbation rows of the table (tree route where the pool is limited)
    leaving = []
    for row in res.get("stability_spectrum", "table"):
        src = row.get("tree", row["kicks"][0])
        if (row["fixed_point"] in ("fpa_random_axes", "fpa_random_frames")
                and row["observable"] == "distance" and row["kick_parameter"] == "eps"
                and _rate_verdict(src, src.get("replicas")) == "unstable"):
            leaving.append(f"d{row['dim']} {row['fixed_point']} {row['schedule']} "
                           f"({_rate_text(src)}/gen, {row['verdict_route']})")
    names = {"fixed law": "fixed laws (broad distributions, not points)",
             "flows to a point": "flow to a point", "a point": "a point",
             "broadens": "broaden", "still evolving": "still evolving",
             "undecided": "undecided", "pool-limited": "pool-limited"}
    order = list(names)
    parts = [f"{names.get(v, v)}: {', '.join(sorted(keys))}"
             for v, keys in sorted(by.items(), key=lambda kv: order.index(kv[0])
                                   if kv[0] in order else len(order))]
    if leaving:
        parts.append("yet the FPA set under random frames is unstable: a small distance to it "
                     "grows in " + "; ".join(leaving))
    return (" | ".join(text), "new: " + "; ".join(parts),
            "stability_spectrum.json: laws, table (broad_flow.json: the pool's KS series)",
            "per law (tree route, no resampling): " + LAW_VERDICT_RULE + "; the FPA set is "
            "unstable under a law where the table's eps-kicked distance rate is unstable ("
            + RATE_RULE + ")",
            ", ".join(f"{len(keys)} {v}" for v, keys in sorted(by.items())) + f" of {len(laws)}")
