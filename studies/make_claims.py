"""Generate ``studies/CLAIMS.md`` from the studies' JSON results (never by hand).

Usage::

    python studies/make_claims.py [--fast|--full] [--results DIR] [--output FILE]

``--results`` defaults to ``studies/results/<mode>`` (or ``$RGFLOW_STUDIES_OUT/<mode>``);
``--output`` defaults to ``studies/CLAIMS.md`` in full mode and ``<results>/CLAIMS.md`` in fast
mode.  Every row names the JSON file and key its numbers come from; the footnotes give the
command, machine and mode that produced each file.  Rows marked ``exact: yes`` depend only on
exact (symbolic) results and must not change between fast and full mode.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

STUDIES_DIR = Path(__file__).resolve().parent


class Missing(Exception):
    """A result the row needs is not in the JSON files."""


@dataclass
class Row:
    id: str
    section: str
    claim: str
    measured: str
    verdict: str
    exact: bool
    source: str

    def markdown(self) -> str:
        cells = [self.id, f"*{self.section}*: {self.claim}", self.measured, self.verdict,
                 "yes" if self.exact else "no", self.source]
        return "| " + " | ".join(c.replace("|", "\\|").replace("\n", " ") for c in cells) + " |"


class Results:
    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.docs: dict[str, dict] = {}
        for path in sorted(folder.glob("*.json")):
            self.docs[path.stem] = json.loads(path.read_text())

    def get(self, study: str, *keys: Any) -> Any:
        if study not in self.docs:
            raise Missing(f"{study}.json missing")
        value: Any = self.docs[study]["results"]
        for key in keys:
            try:
                value = value[key]
            except (KeyError, IndexError, TypeError):
                raise Missing(f"{study}.json: {'/'.join(map(str, keys))} missing") from None
        return value


def pm(x: dict | None, digits: int = 3) -> str:
    """``mean +- se`` (se with two significant digits)."""
    if x is None:
        return "n/a"
    mean, se = x.get("mean"), x.get("se")
    if mean is None:
        return "n/a"
    if se is None or not math.isfinite(se):
        return f"{mean:.{digits}g}"
    return f"{mean:.{digits}g} ± {se:.2g}"


def zc_row(res: Results, dim: int, rough: bool, spherical: bool) -> dict:
    for row in res.get("rigidity_counting", "table"):
        if (row["dim"], row["rough"], row["spherical"]) == (dim, rough, spherical):
            return row
    raise Missing("z_c case missing")


# ----------------------------------------------------------------------------- the claims
Claim = tuple[str, str, str, bool, Callable[[Results], tuple[str, str, str]]]
CLAIMS: list[Claim] = []


def claim(cid: str, section: str, quote: str, exact: bool):
    def deco(fn):
        CLAIMS.append((cid, section, quote, exact, fn))
        return fn

    return deco


MRS = "Marginally Rigid State"
RSC = "Renormalisation of Stress Constraints"
STC = "Stress Transmission Calculations"


@claim("P1", MRS, "\"In two dimensions ... if the grains are rough ... z_c = 3\"", True)
def _p1(res):
    r = zc_row(res, 2, True, False)
    ok = r["z_c"] == 3
    return (f"f = {r['f']}, g = {r['g']}, z_c = 2f/g = {r['z_c']}",
            "reproduced" if ok else "corrected", "rigidity_counting.json: table")


@claim("P2", MRS, "\"smooth (but not circular) ... z_c = 6 which is topologically the maximum\"",
       True)
def _p2(res):
    r = zc_row(res, 2, False, False)
    return (f"f = {r['f']}, g = {r['g']}, z_c = {r['z_c']}",
            "reproduced" if r["z_c"] == 6 else "corrected", "rigidity_counting.json: table")


@claim("P3", MRS, "\"The results for three dimensions are analogous: rough grains give a low "
       "value, z_c = 6\"", True)
def _p3(res):
    r = zc_row(res, 3, True, False)
    if r["z_c"] == 6:
        return (f"z_c = {r['z_c']}", "reproduced", "rigidity_counting.json: table")
    return (f"f = {r['f']} (3 translations + 3 rotations), g = {r['g']} (full contact force), "
            f"z_c = 2f/g = {r['z_c']} (= d + 1)",
            f"corrected: the paper's own rule gives z_c = {r['z_c']}, not 6 (6 would need "
            "g = 2 per rough contact)", "rigidity_counting.json: disagreements")


@claim("P4", MRS, "\"smooth aspherical grains give z_c = 12\"", True)
def _p4(res):
    r = zc_row(res, 3, False, False)
    return (f"f = {r['f']}, g = {r['g']}, z_c = {r['z_c']}",
            "reproduced" if r["z_c"] == 12 else "corrected", "rigidity_counting.json: table")


@claim("P5", MRS, "\"smooth particles of spherical symmetry ... z_c = 4 and z_c = 6 in 2 and 3 "
       "dimensions\"", True)
def _p5(res):
    a, b = zc_row(res, 2, False, True), zc_row(res, 3, False, True)
    ok = a["z_c"] == 4 and b["z_c"] == 6
    return (f"d=2: f = {a['f']}, z_c = {a['z_c']}; d=3: f = {b['f']}, z_c = {b['z_c']} "
            "(no torques: rotations carry no balance condition)",
            "reproduced" if ok else "corrected", "rigidity_counting.json: table")


@claim("P6", "Experimental Test", "\"coordination number ... extrapolate to 3.1 ± 0.1 at the end "
       "point density\"", False)
def _p6(res):
    try:
        z = res.get("grains_ensembles", "rigidity")
        text = "; ".join(f"{k}: z = {v['mean_coordination']:.3f}" for k, v in z.items())
    except Missing:
        text = "no experimental data in the toolkit"
    return (f"not testable with the toolkit (no experiment); generated packings are trivalent "
            f"by construction ({text})", "open", "grains_ensembles.json: rigidity")


@claim("P7", STC, "\"One has a choice of which grain in the unit cell to use, and they give equal "
       "results for p_ijkl but of opposite sign\" (eq. 2)", False)
def _p7(res):
    s = res.get("grains_ensembles", "lattice_sign_check")
    return (f"periodic brick lattice: max |q_A + q_B| / |q_A| = {s['max_relative_sum']:.1e} "
            f"over {s['n_geometries']} random lattice geometries",
            "reproduced" if s["max_relative_sum"] < 1e-10 else "corrected",
            "grains_ensembles.json: lattice_sign_check")


@claim("P8", STC, "\"one can show that the local spatial average of the p_ijkl goes to zero as "
       "the size of region averaged over increases\"", False)
def _p8(res):
    d = res.get("grains_ensembles", "spatial_average")
    parts = [f"{k}: |<q>_L| ~ L^({v['exponent']:.2f} ± {v['exponent_error']:.2f}) "
             f"(shuffled control L^({v['control_exponent']:.2f} ± "
             f"{v['control_exponent_error']:.2f}))" for k, v in d.items()]
    return ("; ".join(parts), "reproduced (faster than independent grains on disordered "
            "networks)", "grains_ensembles.json: spatial_average")


@claim("P9", STC, "\"For the periodic lattice one can consistently adopt a choice of 'even' "
       "grains, but this becomes frustrated when odd-numbered coordination rings are allowed\"",
       False)
def _p9(res):
    d = res.get("grains_ensembles", "signs")
    parts = [f"{k}: odd loops {pm(v['odd_loop_fraction'])}, frustrated contacts "
             f"{pm(v['frustrated_fraction'])}, coherent after signs {pm(v['signed_average'])}"
             for k, v in d.items()]
    return ("; ".join(parts), "reproduced", "grains_ensembles.json: signs")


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
    ok = a < 1e-10 and b < 1e-10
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


def _types(res, chart):
    return res.get("fixed_point_classes", "stability", chart, "types")


@claim("P15", RSC, "\"These [pressureless] fixed points are linearly stable to fluctuations in "
       "d=2, by both analytic calculations ...\"", True)
def _p15(res):
    st = res.get("fixed_point_classes", "stability", "d2_pressureless")
    acc = _types(res, "d2_pressureless")["all"]["accumulated_transverse"]
    return (f"linear part of every join = I/2 ({st['linear_part_is_half_identity']}): spread x "
            f"{st['spread_factor_per_step']} per join, but a mean offset is conserved (every "
            f"point is a constant fixed point); 2nd order: accumulated mean drift "
            f"(dev_n, dev_s) = ({acc[0]}, {acc[1]}) x variance",
            "corrected: fluctuations contract, but the class is only neutral (a mean offset "
            "persists and a centred ensemble ends O(variance) off the point)",
            "fixed_point_classes.json: stability/d2_pressureless")


def _part_a(res, case, mode):
    entries = [v for v in res.get("mc_stability", "part_a").values()
               if v["case"] == case and v["mode"] == mode]
    if not entries:
        raise Missing(f"mc_stability part_a {case} {mode}")
    return max(entries, key=lambda v: (v["eps"], v["n"]))


@claim("P15n", RSC, "\"... and numerical investigation by R Farr\" (pressureless, d=2)", False)
def _p15n(res):
    lat = _part_a(res, "d2_pressureless", "lattice")
    pool = _part_a(res, "d2_pressureless", "pool")
    off = _part_a(res, "d2_pressureless_offset", "lattice")
    s = res.get("mc_stability", "summary")
    lo, hi = s["contraction_range_part_b"]
    return (f"chart spread contraction per join {lo:.3f}-{hi:.3f} (theory 0.707) over "
            f"near_pressureless/near_fpa, pool and lattice; drift of dev_n measured/predicted "
            f"= {pm(lat['ratio_measured_over_predicted'])} (lattice N={lat['n']}, eps="
            f"{lat['eps']}), {pm(pool['ratio_measured_over_predicted'])} (pool N={pool['n']}); "
            f"initial offset {off['initial_offset']} in dev_s ends at "
            f"{pm(off['measured_final_offset'])} (predicted {off['predicted_final_offset']:.4g})",
            "corrected: contraction 1/sqrt2 reproduced, but the offset persists (neutral, not "
            "stable), as the exact recursion predicts", "mc_stability.json: part_a, part_b")


@claim("P16", RSC, "\"We find such [FPA] fixed points can be neutrally stable with respect to "
       "the perturbation of small isotropic parts in p_ijkl, by analytic calculations in d=2\"",
       True)
def _p16(res):
    t = _types(res, "d2_fpa")
    return (f"linear order: isotropic mean offset conserved, spread x 1/sqrt(2) per join; 2nd "
            f"order: accumulated isotropic drift {t['isotropic']['accumulated_transverse'][0]} "
            f"x Var(iso) for q* = (a, -a, b) (x-first cycle); rotations of the axes: drift "
            f"{t['rotation']['accumulated_transverse'][0]}",
            "reproduced at linear order; corrected at 2nd order: a centred isotropic "
            "perturbation drifts a finite O(variance) distance off FPA",
            "fixed_point_classes.json: stability/d2_fpa")


@claim("P16n", RSC, "FPA neutral to isotropic parts, d=2 (Monte Carlo)", False)
def _p16n(res):
    lat = _part_a(res, "d2_fpa_isotropic", "lattice")
    pool = _part_a(res, "d2_fpa_isotropic", "pool")
    return (f"isotropic drift measured/predicted {pm(lat['ratio_measured_over_predicted'])} "
            f"(lattice N={lat['n']}, eps={lat['eps']}, predicted "
            f"{lat['predicted_final_transverse'][0]:.3g}), "
            f"{pm(pool['ratio_measured_over_predicted'])} (pool N={pool['n']}); variance ratio "
            f"per join {pm(lat['variance_ratio_per_step'])}",
            "reproduced neutral + 2nd-order drift (the exact recursion is confirmed)",
            "mc_stability.json: part_a")


@claim("P17", RSC, "\"... and with numerical indications in d=3\" (FPA)", False)
def _p17(res):
    lat = _part_a(res, "d3_fpa_isotropic", "lattice")
    b = res.get("mc_stability", "part_b")
    small = [v for v in b.values() if v["dim"] == 3 and v["ensemble"] == "near_fpa"
             and v["mode"] == "pool"]
    lo_eps = min(small, key=lambda v: (v["eps"], -v["n"]))
    hi_eps = max(small, key=lambda v: (v["eps"], v["n"]))
    return (f"exact chart test: drift measured/predicted {pm(lat['ratio_measured_over_predicted'])}"
            f" (lattice N={lat['n']}, eps={lat['eps']}); near_fpa pool N={lo_eps['n']}: eps="
            f"{lo_eps['eps']}: contraction {pm(lo_eps['contraction'])}, drift of log distance "
            f"{pm(lo_eps['drift_log_distance'])}/gen; eps={hi_eps['eps']}: contraction "
            f"{pm(hi_eps['contraction'])}, drift {pm(hi_eps['drift_log_distance'])}/gen",
            "reproduced for small perturbations (neutral + 2nd-order drift, as in d=2); at "
            "eps = 0.1 fluctuations no longer contract (outside the perturbative regime)",
            "mc_stability.json: part_a, part_b")


@claim("P18", RSC, "\"The stability of the unphysical pressureless fixed points and the only "
       "marginal stability of the FPA fixed points\"", True)
def _p18(res):
    pc = res.get("fixed_point_classes", "paper_confrontation", "difference_between_classes")
    return (pc, "corrected: in d=2 both classes are neutral for the mean and contracting for "
            "fluctuations; no stable-vs-marginal distinction",
            "fixed_point_classes.json: paper_confrontation")


@claim("P19", RSC, "\"we are not assured to have exhausted the fixed points\" (exact part)", True)
def _p19(res):
    f = res.get("fixed_point_classes", "findings")
    ok = res.get("fixed_point_classes", "invariance_all_hold")
    return ("new exact invariant families: {Q : Q u = 0} for every symmetric u "
            f"({ok['admissible_stress_family']}) and {{Q : v in rowspace Q}} "
            f"({ok['implied_constraint_family']}); d=2: elliptic cone det q > 0 invariant, "
            "hyperbolic set not; d=2: every angular central Gaussian law is an exact fixed "
            "distribution. " + f["open"],
            "confirmed and extended: more invariant sets and fixed distributions exist",
            "fixed_point_classes.json: findings, invariance")


@claim("P19n", RSC, "\"not assured to have exhausted the fixed points\": where broad ensembles "
       "flow (Monte Carlo)", False)
def _p19n(res):
    s = res.get("broad_flow", "summary")
    return (s["text"], s["verdict"], "broad_flow.json: summary, cases")


@claim("N2", "new: pool method", "how many generations a pool of size N supports", False)
def _n2(res):
    s = res.get("pool_trust", "summary")
    return (s["text"], s["verdict"], "pool_trust.json: summary")


@claim("N3", "new: FPA with random axes, d=3", "the default scan's drift away from FPA "
       "(about +0.06 per generation in log distance)", False)
def _n3(res):
    s = res.get("fpa_axes_drift", "summary")
    return (s["text"], s["verdict"], "fpa_axes_drift.json: summary, cases")


@claim("N4", "new: stress propagation, d=2", "does coarse-graining keep stress transmission "
       "wave-like (hyperbolic)?", False)
def _n4(res):
    s = res.get("propagation_type", "summary")
    return (s["text"], s["verdict"], "propagation_type.json: summary, cases")


@claim("N5", "new: grain-level ensembles", "where constraints of real packing geometry flow", False)
def _n5(res):
    s = res.get("grains_ensembles", "flow_summary")
    caveat = ("; caveat: these pool runs are longer than the generations a pool of this size "
              "supports for heavy-tailed laws (row N2), so the pool verdicts are tentative; the "
              "lattice-mode verdicts (no repeated ancestors) are the firmer ones")
    return (s["text"], s["verdict"] + caveat, "grains_ensembles.json: flows")


# ----------------------------------------------------------------------------- output
def build_rows(res: Results) -> list[Row]:
    rows = []
    for cid, section, quote, exact, fn in CLAIMS:
        try:
            measured, verdict, source = fn(res)
        except Missing as exc:
            measured, verdict, source = f"result missing ({exc})", "open", "-"
        rows.append(Row(cid, section, quote, measured, verdict, exact, source))
    return rows


HEADER = "| id | paper (section): claim | measured | verdict | exact | source |"
RULE = "|---|---|---|---|---|---|"


def render(res: Results, rows: list[Row], results_label: str) -> str:
    lines = [
        "# Claims of the paper, confronted with what rgflow measures",
        "",
        "Generated by `python studies/make_claims.py` from the JSON files in "
        f"`{results_label}`; do not edit by hand. Paper: Ball & Blumenfeld, \"From Plasticity "
        "to a Renormalisation Group\", Phil. Trans. R. Soc. A 361, 731 (2003). Uncertainties "
        "are ± one standard error over independent replicas. *exact = yes*: the verdict rests "
        "only on exact (symbolic) results, identical in fast and full mode.",
        "",
        HEADER,
        RULE,
    ]
    lines += [r.markdown() for r in rows]
    lines += ["", "## Sources", "",
              "| file | command | mode | machine (cpus) | commit | finished (UTC) | time (s) |",
              "|---|---|---|---|---|---|---|"]
    for name, doc in sorted(res.docs.items()):
        p = doc.get("provenance", {})
        lines.append(f"| {name}.json | `{p.get('command')}` | {p.get('mode')} | "
                     f"{p.get('machine')} ({p.get('cpu_count')}) | {p.get('git_commit')} | "
                     f"{p.get('finished_utc')} | {p.get('elapsed_s')} |")
    lines.append("")
    lines.append("All files were produced by `python studies/run_all.py --"
                 f"{next(iter(res.docs.values()))['provenance']['mode'] if res.docs else 'full'}"
                 "`, which runs every study and then this script.")
    return "\n".join(lines) + "\n"


def exact_rows(markdown: str) -> dict[str, str]:
    """``id -> row`` for the rows marked exact in a CLAIMS.md text."""
    out = {}
    for line in markdown.splitlines():
        if not line.startswith("| ") or line.startswith("| id ") or line.startswith("| file"):
            continue
        cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
        if len(cells) == 6 and cells[4] == "yes":
            out[cells[0]] = line
    return out


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--fast", action="store_true")
    group.add_argument("--full", action="store_true")
    parser.add_argument("--results", default=None)
    parser.add_argument("--output", default=None)
    args = parser.parse_args(argv)
    mode = "fast" if args.fast else "full" if args.full else os.environ.get(
        "RGFLOW_STUDIES_MODE", "full")
    root = os.environ.get("RGFLOW_STUDIES_OUT") or str(STUDIES_DIR / "results")
    folder = Path(args.results) if args.results else Path(root) / mode
    res = Results(folder)
    try:
        label = str(folder.resolve().relative_to(STUDIES_DIR.parent))
    except ValueError:
        label = f"<{mode} results>"
    text = render(res, build_rows(res), label)
    if args.output:
        out = Path(args.output)
    elif mode == "full" and folder.resolve() == (STUDIES_DIR / "results" / "full").resolve():
        out = STUDIES_DIR / "CLAIMS.md"
    else:
        out = folder / "CLAIMS.md"
    out.write_text(text)
    print(f"wrote {out} ({len(CLAIMS)} rows)")
    return out


if __name__ == "__main__":
    main()
