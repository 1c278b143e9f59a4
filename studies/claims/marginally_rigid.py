"""Claims of the paper's *Marginally Rigid State* (and its experimental test, P6): the
counting z_c = 2f/g.
"""

from __future__ import annotations

import math

from _rules import P6_RULE, Z0_RULE, Z0_TOL, p6_verdict, z0_verdict

from .base import DEFAULT_RULES, ISO_SIZE_SE, MRS, Missing, Results, claim, num

#: The simulation line's rule (P1, P3, P5), after the exact one.
SIMULATION_RULE = (
    "; simulation line (isostatic_packings.json: z0 of the fit z = z0 + a sqrt(p) of the "
    "largest packings, at the largest friction for rough grains, at friction 0 for smooth "
    f"spheres): {Z0_RULE}, against the counted z_c; undecided if the size check's z0 differs "
    f"by more than {num(Z0_TOL)} + {num(ISO_SIZE_SE)} combined SE; open without simulations")


def zc_row(res: Results, dim: int, rough: bool, spherical: bool) -> dict:
    for row in res.get("rigidity_counting", "table"):
        if (row["dim"], row["rough"], row["spherical"]) == (dim, rough, spherical):
            return row
    raise Missing("z_c case missing")


def simulated(res: Results, dim: int, rough: bool, z_c: int) -> tuple[str, str]:
    """The simulation line of a counting claim: ``(measured text, verdict)`` from the
    extrapolated coordination ``z0`` of the simulated packings (:data:`SIMULATION_RULE`)."""
    try:
        analyses = res.get("isostatic_packings", "analyses")
        checks = res.get("isostatic_packings", "size_checks")
    except Missing:
        return "no simulated packings", "simulation open"
    mine = [a for a in analyses if a["dim"] == dim]
    if not mine:
        return f"no simulated packings in d = {dim}", "simulation open"
    mu = max(a["friction"] for a in mine) if rough else 0.0
    same = [a for a in mine if a["friction"] == mu]
    if not same:
        return f"no simulated packings at friction {mu:g}", "simulation open"
    a = max(same, key=lambda a: a["n"])
    verdict = z0_verdict(a["z0"], a["z0_se"], z_c, a["decades"])
    pts = a["points"]
    text = (f"simulated d = {dim}, N = {a['n']}, friction {mu:g}, {len(a['runs'])} seeds: "
            f"z0 = {a['z0']:.3f} ± {a['z0_se']:.3f}")
    if pts:
        text += (f" (z = z0 + a sqrt(p) on p = {min(q['p'] for q in pts):.2g} .. "
                 f"{max(q['p'] for q in pts):.2g}, {a['decades']:.1f} decades)")
    size = [c for c in checks if (c["dim"], c["friction"]) == (dim, mu)]
    if size:
        c = size[0]
        text += (f"; size check N = {c['n_small']}: z0 {c['z0_small']:.3f}, difference "
                 f"{c['difference']:+.3f} ± {c['difference_se']:.3f}")
        if verdict in ("consistent", "inconsistent") and abs(c["difference"]) > (
                Z0_TOL + ISO_SIZE_SE * c["difference_se"]):
            verdict = "undecided (z0 depends on the packing's size)"
    else:
        text += "; no size check"
    return text, f"simulation d = {dim} {verdict} with z_c = {z_c}"


def _with_simulation(exact: tuple, sims: list[tuple[str, str]], cid: str) -> tuple:
    measured, verdict, source = exact[:3]
    return (measured + " | " + "; ".join(t for t, _ in sims),
            verdict + "; " + "; ".join(v for _, v in sims),
            source + ", isostatic_packings.json: analyses, size_checks",
            (exact[3] if len(exact) > 3 else DEFAULT_RULES[cid]) + SIMULATION_RULE)


@claim("P1", MRS, "\"In two dimensions ... if the grains are rough ... z_c = 3\"",
       "exact + simulation")
def _p1(res):
    r = zc_row(res, 2, True, False)
    ok = r["z_c"] == 3
    return _with_simulation((f"f = {r['f']}, g = {r['g']}, z_c = 2f/g = {r['z_c']}",
                             "reproduced" if ok else "corrected", "rigidity_counting.json: table"),
                            [simulated(res, 2, True, r["z_c"])], "P1")


@claim("P2", MRS, "\"smooth (but not circular) ... z_c = 6 which is topologically the maximum\"",
       True)
def _p2(res):
    r = zc_row(res, 2, False, False)
    return (f"f = {r['f']}, g = {r['g']}, z_c = {r['z_c']}",
            "reproduced" if r["z_c"] == 6 else "corrected", "rigidity_counting.json: table")


@claim("P3", MRS, "\"The results for three dimensions are analogous: rough grains give a low "
       "value, z_c = 6\"", "exact + simulation")
def _p3(res):
    r = zc_row(res, 3, True, False)
    sims = [simulated(res, 3, True, r["z_c"])]
    if r["z_c"] == 6:
        return _with_simulation((f"z_c = {r['z_c']}", "reproduced",
                                 "rigidity_counting.json: table"), sims, "P3")
    return _with_simulation(
        (f"f = {r['f']} (3 translations + 3 rotations), g = {r['g']} (full contact force), "
         f"z_c = 2f/g = {r['z_c']} (= d + 1)",
         f"corrected: the paper's own rule gives z_c = {r['z_c']}, not 6 (6 would need "
         "g = 2 per rough contact)", "rigidity_counting.json: disagreements"), sims, "P3")


@claim("P4", MRS, "\"smooth aspherical grains give z_c = 12\"", True)
def _p4(res):
    r = zc_row(res, 3, False, False)
    return (f"f = {r['f']}, g = {r['g']}, z_c = {r['z_c']}",
            "reproduced" if r["z_c"] == 12 else "corrected", "rigidity_counting.json: table")


@claim("P5", MRS, "\"smooth particles of spherical symmetry ... z_c = 4 and z_c = 6 in 2 and 3 "
       "dimensions\"", "exact + simulation")
def _p5(res):
    a, b = zc_row(res, 2, False, True), zc_row(res, 3, False, True)
    ok = a["z_c"] == 4 and b["z_c"] == 6
    return _with_simulation(
        (f"d=2: f = {a['f']}, z_c = {a['z_c']}; d=3: f = {b['f']}, z_c = {b['z_c']} "
         "(no torques: rotations carry no balance condition)",
         "reproduced" if ok else "corrected", "rigidity_counting.json: table"),
        [simulated(res, 2, False, a["z_c"]), simulated(res, 3, False, b["z_c"])], "P5")


@claim("P6", "Experimental Test", "\"coordination number ... extrapolate to 3.1 ± 0.1 at the end "
       "point density\"", "none")
def _p6(res):
    try:
        z = res.get("grains_ensembles", "rigidity")
        text = "; ".join(f"{k}: z = {v['mean_coordination']:.3f}" for k, v in z.items())
    except Missing:
        text = "no generated packings"
    rule = ("with simulated packings (real_packings.json: the rough-limit coordination z0 +- se "
            "extrapolated to zero pressure): " + P6_RULE + " (simulations, not the paper's "
            "experiment; studies/_rules.p6_verdict); without them open: generated packings are "
            "trivalent by construction and test nothing")
    try:
        p6 = res.get("real_packings", "p6")
    except Missing:
        return (f"no simulated packings in the results; generated packings are trivalent by "
                f"construction ({text})", "open", "grains_ensembles.json: rigidity", rule)
    z0, se = p6.get("z0"), p6.get("z0_se")
    if z0 is None or se is None or not (math.isfinite(z0) and math.isfinite(se)):
        return (f"simulated packings gave no rough-limit coordination ({text})", "open",
                "real_packings.json: p6", rule)
    measured = (f"LAMMPS frictional disks, friction {p6.get('friction')}: z0 = {z0:.3f} ± "
                f"{se:.3f} ({p6.get('extrapolation')})")
    fit, size = p6.get("fit_check"), p6.get("size_check")
    if fit:
        measured += (f"; sqrt(p) fit chi^2 = {fit['chi2']:.2f} ({fit['dof']} dof), z linear in p "
                     f"gives z0 = {fit['z0_linear_in_p']:.3f}")
    if size and size.get("difference_se"):
        measured += (f"; size check N = {size['n_grains']} vs {size['n_small']} at p = "
                     f"{size['pressure']:g}: z {size['z']['mean']:.3f} vs "
                     f"{size['z_small']['mean']:.3f} (difference {size['difference']:+.3f} ± "
                     f"{size['difference_se']:.3f})")
    verdict, reasons = p6_verdict(z0, se, fit, size)
    if verdict == "undecided":
        return (measured, "undecided: " + "; ".join(reasons) + " (simulations)",
                "real_packings.json: p6", rule)
    return (measured, verdict + " (simulations, not the experiment)", "real_packings.json: p6",
            rule)
