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
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

STUDIES_DIR = Path(__file__).resolve().parent
if str(STUDIES_DIR) not in sys.path:
    sys.path.insert(0, str(STUDIES_DIR))

from _common import blobs_at, git_state, staleness  # noqa: E402 (the studies' folder first)
from _rules import (  # noqa: E402
    ALIGNMENT_RULE,
    CONSTRAINT_RULE,
    DEM_RULE,
    HYPERBOLIC_DROP,
    P6_RULE,
    RESPONSE_CLASS_RULE,
    RESPONSE_PRACTICAL_FRACTION,
    num,
    p6_verdict,
    practically_same,
)


class Missing(Exception):
    """A result the row needs is not in the JSON files."""


@dataclass
class Row:
    id: str
    section: str
    claim: str
    measured: str
    verdict: str
    rule: str
    basis: str
    source: str

    @property
    def exact(self) -> bool:
        """Rests only on exact (symbolic) results: identical in fast and full mode."""
        return self.basis in EXACT_BASES

    key: str = ""
    #: The studies whose results the claim read.
    reads: tuple[str, ...] = ()

    def markdown(self) -> str:
        """The row of the summary table: id (linked to its section), the claim in a few
        words, the verdict's class, the number it rests on, basis."""
        rests_on = (self.key or ("exact derivation" if self.exact
                                 else key_number(self.measured)))
        cells = [f"[{self.id}](#{anchor(self.id)})", _short(self.claim, 90),
                 _short(verdict_class(self.verdict), 60), rests_on, self.basis]
        return "| " + " | ".join(c.replace("|", "\\|").replace("\n", " ") for c in cells) + " |"

    def section_markdown(self, figures: list[str]) -> str:
        """The claim's section: the quote, the verdict, the numbers, the rule, the source."""
        lines = [f"### {self.id}: {_short(self.claim, 80)}", "",
                 f"*{self.section}*: {self.claim}", "",
                 f"**Verdict**: {self.verdict}", "",
                 f"**Measured**: {self.measured}", "",
                 f"**Rule**: {self.rule}", "",
                 f"**Basis**: {self.basis}. **Source**: {self.source}."]
        if figures:
            lines += ["", "**Figures**: " + ", ".join(
                f"[{name}](results/full/{name})" for name in figures)]
        return "\n".join(lines)


def anchor(cid: str) -> str:
    """The markdown anchor of a claim's section heading (GitHub style: lower case)."""
    return cid.lower()


def _short(text: str, limit: int) -> str:
    """``text`` cut at a word boundary before ``limit`` characters, with an ellipsis."""
    text = " ".join(text.split())
    if len(text) <= limit:
        return text
    cut = text[:limit].rsplit(" ", 1)[0].rstrip(",;:")
    return cut + " ..."


def verdict_class(verdict: str) -> str:
    """The verdict's class: its words before the first colon (``reproduced``, ``new``,
    ``reinterpreted``, ``corrected``, ``not reproduced``, ``open``, ...), with the first
    clause after it for ``new`` findings."""
    head, _, rest = verdict.partition(":")
    if head.strip() in ("new", "reinterpreted", "corrected") and rest:
        return f"{head.strip()}: {rest.strip().split(';')[0]}"
    return head.strip()


_NUMBER_PM = re.compile(r"[-+]?\d[\d.]*(?:e[-+]?\d+)?\s*±\s*\d[\d.]*(?:e[-+]?\d+)?")
_NUMBER_EQ = re.compile(r"=\s*[-+]?\d[\d.]*(?:e[-+]?\d+)?")


def key_number(measured: str) -> str:
    """The number a row rests on, for the summary: the first ``x ± se`` of its measured
    text, else the last ``... = x`` (a derivation's result comes last), each with the words
    just before it; else a dash."""
    match = _NUMBER_PM.search(measured)
    if match is None:
        found = list(_NUMBER_EQ.finditer(measured))
        match = found[-1] if found else None
    if match is None:
        return "-"
    start = max(measured.rfind(sep, 0, match.start()) for sep in (";", "|", "(", ","))
    context = measured[start + 1: match.start()].strip()
    return _short(f"{context[-50:]} {match.group(0)}".strip(), 70)


#: Bases of a verdict.  "exact": computed from exact (symbolic) results; "interpretation of
#: exact results": a reading of exact results in the paper's terms, derived from them by the
#: stated rule; "Monte Carlo": from simulation numbers with their standard errors; "none":
#: nothing in the toolkit can test the claim; "direct solve": the exact effective constraint of
#: random fields (rgflow.homogenize), with standard errors over replica fields.
EXACT_BASES = ("exact", "interpretation of exact results")


class Results:
    """The JSON results of one folder.  ``commit``: where their currency is checked (default
    HEAD at render time; :func:`currency`).  ``read``: the studies :meth:`get` was asked
    for since it was last cleared (the results a claim read)."""

    def __init__(self, folder: Path, commit: str | None = None) -> None:
        self.folder = folder
        self.commit = commit
        self.read: set[str] = set()
        self.docs: dict[str, dict] = {}
        for path in sorted(folder.glob("*.json")):
            self.docs[path.stem] = json.loads(path.read_text())

    def parameters(self, study: str, *keys: Any) -> Any:
        """A parameter the study recorded (``parameters/...`` of its JSON), or Missing."""
        self.read.add(study)
        value: Any = self.docs.get(study, {}).get("parameters")
        for key in keys:
            try:
                value = value[key]
            except (KeyError, IndexError, TypeError):
                raise Missing(f"{study}.json: parameters/{'/'.join(map(str, keys))} "
                              "missing") from None
        return value

    def get(self, study: str, *keys: Any) -> Any:
        self.read.add(study)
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
Claim = tuple[str, str, str, str, Callable[[Results], dict[str, str]]]
CLAIMS: list[Claim] = []


def claim(cid: str, section: str, quote: str, basis: str | bool):
    """Register a claim.  Its function returns ``measured``, ``verdict``, ``rule`` (how the
    verdict follows from the numbers) and ``source``; the verdict is computed, never typed."""
    if basis is True:
        basis = "exact"
    elif basis is False:
        basis = "Monte Carlo"

    def deco(fn):
        def wrapped(res):
            out = fn(res)
            if isinstance(out, tuple):  # (measured, verdict, source[, rule[, key]])
                measured, verdict, source, *rest = out
                out = {"measured": measured, "verdict": verdict, "source": source,
                       "rule": rest[0] if rest else DEFAULT_RULES.get(cid, ""),
                       "key": rest[1] if len(rest) > 1 else ""}
            return out

        wrapped.__wrapped__ = fn  # the claim's own code (tests read its thresholds)
        CLAIMS.append((cid, section, quote, basis, wrapped))
        return fn

    return deco


#: Exact checks: a floating-point residual below this is an identity (P7, N1).
EXACT_TOL: Final = 1e-10
#: Standard errors of :func:`within` (a number within k se + floor of its target).
WITHIN_SE: Final = 3.0
#: Floors of the contraction checks: near 1/sqrt2 (narrow clouds), near 1 (marginal).
CONTRACTION_FLOOR: Final = 0.01
MARGINAL_FLOOR: Final = 0.02
#: P8, P9: errors / standard errors a decay or a fraction must clear.
P8_SE: Final = 3.0
P9_SE: Final = 3.0
#: N2: |slope| of the detection generation vs log2 N below which it is N-independent; slope
#: of the gross-distortion generation above which it grows with N; the lattice's maximal
#: KS over the iid 95 % level below which it is clean.
N2_FLAT_SLOPE: Final = 0.25
N2_GROWTH_SLOPE: Final = 0.5
N2_CLEAN_RATIO: Final = 1.0
#: N7: the order in eps of a second-order error, the se and the slack of the test.
N7_ORDER: Final = 2.0
N7_SE: Final = 3.0
N7_SLACK: Final = 0.2
#: N9: combined se and the smallest gap in distance to lab FPA that count as "closer".
N9_SE: Final = 3.0
N9_MIN_GAP: Final = 0.1
#: N10: se and the slope below which the exact spread "shrinks"; se of "farther".
N10_SPREAD_SE: Final = 2.0
N10_SHRINK_SLOPE: Final = -0.5
N10_SE: Final = 3.0
#: N15: states a trend needs, and the se its slope must clear.
N15_MIN_STATES: Final = 3
N15_TREND_SE: Final = 3.0


def within(x: dict, target: float, k: float = WITHIN_SE, floor: float = 0.0) -> bool:
    """``|mean - target| <= k se + floor`` (a number and its standard error)."""
    mean, se = x.get("mean"), x.get("se")
    if mean is None or se is None or not math.isfinite(se):
        return False
    return abs(mean - target) <= k * se + floor


def helper_thresholds() -> dict[str, tuple[float, ...]]:
    """The thresholds each shared rule function applies, by the name a claim calls it or
    its text constant by: a claim that calls one (or states its text) must state these
    numbers in its rule text (tests/studies/test_rules.py)."""
    import _rules as r

    from rgflow import verdicts as v
    from rgflow.grains import ensemble as g

    rate = (v.RATE_VERDICT_Z, v.RATE_RESOLUTION)
    return {
        "within": (WITHIN_SE,),
        "_rate_verdict": rate, "_classes": rate, "RATE_RULE": rate,
        "law_verdict": (v.POINT_WIDTH, v.KS_NOISE_RATIO, v.RATE_TOLERANCE),
        "p6_verdict": (r.P6_Z, r.P6_TOL, r.P6_CHI2_1DOF, r.P6_SIZE_SE, r.P6_Z_SE),
        "practically_same": (r.RESPONSE_PRACTICAL_FRACTION,),
        "RESPONSE_CLASS_RULE": (r.RESPONSE_N_SE, r.RESPONSE_CONVERGENCE_RATIO),
        "DEM_RULE": (r.DEM_SPREAD_SE, r.DEM_FLAT_SE),
        "CONSTRAINT_RULE": (r.CONSTRAINT_SE, r.CONSTRAINT_FRACTION),
        "ALIGNMENT_RULE": (r.CONSTRAINT_SE,),
        "_flow_rule": (g.N_SE,),
    }


DEFAULT_RULES = {
    "P1": "reproduced if z_c = 2f/g equals the paper's value, else corrected",
    "P2": "reproduced if z_c = 2f/g equals the paper's value, else corrected",
    "P3": "reproduced if z_c = 2f/g equals the paper's value, else corrected",
    "P4": "reproduced if z_c = 2f/g equals the paper's value, else corrected",
    "P5": "reproduced if z_c = 2f/g equals the paper's value, else corrected",
    "P7": f"reproduced if max |q_A + q_B| / |q_A| < {num(EXACT_TOL)} over the geometries",
    "P10": "reproduced if the exact identity and the exact rank check hold for x and y",
    "P11": "reproduced if the exact identity and the exact rank check hold for x, y and z",
    "N1": f"reproduced if both maximal projector distances are below {num(EXACT_TOL)}",
    "P12": "reproduced if F(Q, Q) is a gauge transform of Q exactly (every d and normal)",
    "P13": "reproduced if the exact invariance identity holds",
    "P14": "reproduced if the exact invariance identity holds",
}


# ----------------------------------------------------------------------------- growth rates
# Stability statements read growth rates from studies/stability_spectrum.py's table, each
# through rgflow.verdicts.rate_verdict (stable if r + 3 se < -1e-4, unstable if r - 3 se >
# 1e-4, else neutral): a rule that separates stable, neutral and unstable from the numbers.
def _rate_rule() -> str:
    """The rate rule in words, from rgflow.verdicts' own thresholds."""
    from rgflow.verdicts import RATE_RESOLUTION, RATE_VERDICT_LEVEL, RATE_VERDICT_Z

    return (f"each rate r +- se is read by rgflow.verdicts.rate_verdict: stable if r + z se < "
            f"-{num(RATE_RESOLUTION)}/gen, unstable if r - z se > +{num(RATE_RESOLUTION)}/gen, "
            f"else neutral (z = {num(RATE_VERDICT_Z)}, or the {num(200 * RATE_VERDICT_LEVEL)} % "
            "two-sided Student-t value over the replicas where their number is recorded); "
            "pool-limited if its window reaches past the trusted horizon")


RATE_RULE = _rate_rule()
#: (observable, kick parameter) -> what the perturbation is, in a reader's words.
PERTURBATIONS = {
    ("width", "eps"): "fluctuation width",
    ("distance", "eps"): "centred cloud's distance to the set",
    ("distance", "isotropic"): "isotropic offset off FPA",
    ("distance", "offset"): "mean offset off the set",
    ("offset", "offset"): "mean offset along the constants",
    ("offset", "angle"): "axis rotation along the FPA set",
}


def _rate_verdict(kick: dict, replicas: int | None = None) -> str:
    """rgflow.verdicts.rate_verdict of a stored rate: pool-limited if its window reached past
    the trusted horizon, with a Student-t threshold when the replica count is known."""
    from rgflow.verdicts import rate_verdict

    return rate_verdict(float(kick["rate"]), float(kick["rate_error"]),
                        bool(kick.get("window_trusted", True)),
                        replicas if replicas is not None else kick.get("replicas"))


def _spectrum(res, dim: int, point: str) -> list[dict]:
    rows = [r for r in res.get("stability_spectrum", "table")
            if r["dim"] == dim and r["fixed_point"] == point]
    if not rows:
        raise Missing(f"stability_spectrum table: d={dim} {point}")
    return rows


def _classes(rows: list[dict]) -> dict[tuple[str, str], dict[str, tuple[str, dict]]]:
    """(observable, kick parameter) -> schedule -> (verdict of the smallest kick, that kick)."""
    out: dict = {}
    for r in rows:
        # the row's route: the tree where the pool's horizon is the genealogy bound
        kick = r.get("tree", r["kicks"][0])
        out.setdefault((r["observable"], r["kick_parameter"]), {})[r["schedule"]] = (
            _rate_verdict(kick), kick)
    return out


def _rate_text(kick: dict) -> str:
    rate, se = kick.get("rate"), kick.get("rate_error")
    if rate is None or se is None or not (math.isfinite(rate) and math.isfinite(se)):
        return "no rate"
    return f"{rate:+.4f} ± {se:.4f}"


def _class_text(classes) -> str:
    parts = []
    for key, by in classes.items():
        name = PERTURBATIONS.get(key, "/".join(key))
        verdicts = sorted({v for v, _ in by.values()})
        rates = ", ".join(f"{s} {_rate_text(k)}" for s, (_, k) in sorted(by.items()))
        parts.append(f"{name}: {'/'.join(verdicts)} ({rates})")
    return "; ".join(parts)


#: Schedules whose normals are oblique (not lattice axes): the d = 2 mirror is broken there.
OBLIQUE_SCHEDULES: Final = ("random_direction",)
#: Axis-aligned schedules of the stability table.
AXIS_SCHEDULES: Final = ("alternating", "random_axis")


def _window_text(kick: dict) -> str:
    """The generations a rate was fitted on and the grains per block they reach."""
    window = kick.get("window")
    if not window:
        return ""
    stop = int(window[1])
    return f" on g = {int(window[0])}-{stop} (blocks of up to 2^{stop} = {2.0**stop:.2g} grains)"


def _mirror(res, schedule: str) -> bool:
    """Whether the exact symmetry group of the d = 2 join under ``schedule`` holds the mirror
    q_yy -> -q_yy that sends the pressureless point onto the lab-aligned FPA point."""
    elements = res.get("stability_spectrum", "symmetries", f"d2_{schedule}", "pointwise",
                       "elements")
    return any(e["name"] == "q_yy -> -q_yy" for e in elements)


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


@claim("P7", STC, "\"One has a choice of which grain in the unit cell to use, and they give equal "
       "results for p_ijkl but of opposite sign\" (eq. 2)", False)
def _p7(res):
    s = res.get("grains_ensembles", "lattice_sign_check")
    return (f"periodic brick lattice: max |q_A + q_B| / |q_A| = {s['max_relative_sum']:.1e} "
            f"over {s['n_geometries']} random lattice geometries",
            "reproduced" if s["max_relative_sum"] < EXACT_TOL else "corrected",
            "grains_ensembles.json: lattice_sign_check")


@claim("P8", STC, "\"one can show that the local spatial average of the p_ijkl goes to zero as "
       "the size of region averaged over increases\"", False)
def _p8(res):
    d = res.get("grains_ensembles", "spatial_average")
    parts = [f"{k}: |<q>_L| ~ L^({v['exponent']:.2f} ± {v['exponent_error']:.2f}) "
             f"(shuffled control L^({v['control_exponent']:.2f} ± "
             f"{v['control_exponent_error']:.2f}))" for k, v in d.items()]
    decays = all(v["exponent"] + P8_SE * v["exponent_error"] < 0 for v in d.values())
    faster = [k for k, v in d.items() if v["exponent"] + P8_SE * math.hypot(
        v["exponent_error"], v["control_exponent_error"]) < v["control_exponent"]]
    if not decays:
        verdict = "not reproduced: the average does not decay on every network"
    elif faster:
        verdict = ("reproduced (decays faster than independent grains on "
                   + ", ".join(faster) + ")")
    else:
        verdict = "reproduced (decays like independent grains)"
    return ("; ".join(parts), verdict, "grains_ensembles.json: spatial_average",
            f"reproduced if every exponent + {num(P8_SE)} errors < 0; 'faster' for networks "
            f"whose exponent is below the shuffled control's by more than {num(P8_SE)} combined "
            "errors")


@claim("P9", STC, "\"For the periodic lattice one can consistently adopt a choice of 'even' "
       "grains, but this becomes frustrated when odd-numbered coordination rings are allowed\"",
       False)
def _p9(res):
    d = res.get("grains_ensembles", "signs")
    parts = [f"{k}: odd loops {pm(v['odd_loop_fraction'])}, frustrated contacts "
             f"{pm(v['frustrated_fraction'])}, coherent after signs {pm(v['signed_average'])}"
             for k, v in d.items()]

    def positive(x):
        return x["mean"] > P9_SE * (x["se"] or 0.0) and x["mean"] > 0

    lattice = d.get("lattice")
    consistent = (lattice is not None and lattice["odd_loop_fraction"]["mean"] == 0
                  and lattice["frustrated_fraction"]["mean"] == 0)
    odd = [k for k, v in d.items() if positive(v["odd_loop_fraction"])]
    frustrated_where_odd = all(positive(d[k]["frustrated_fraction"]) for k in odd)
    none_without_odd = all(d[k]["frustrated_fraction"]["mean"] == 0 for k in d if k not in odd)
    ok = consistent and odd and frustrated_where_odd and none_without_odd
    return ("; ".join(parts),
            "reproduced" if ok else "not reproduced (see the numbers)",
            "grains_ensembles.json: signs",
            "reproduced if the periodic lattice has no odd loops and no frustrated contact, every "
            f"network with odd loops (> {num(P9_SE)} se) has frustrated contacts (> "
            f"{num(P9_SE)} se), and networks without odd loops have none")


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


def _types(res, chart):
    return res.get("fixed_point_classes", "stability", chart, "types")


def _part_b(res, dim, ensemble, eps, mode="pool"):
    """The part-B scan case (largest N) of one ensemble, or Missing."""
    cases = [v for v in res.get("mc_stability", "part_b").values()
             if v["dim"] == dim and v["ensemble"] == ensemble and v["eps"] == eps
             and v["mode"] == mode]
    if not cases:
        raise Missing(f"mc_stability part_b d={dim} {ensemble} eps={eps} {mode}")
    return max(cases, key=lambda v: v["n"])


def _case_text(c):
    return (f"{c['verdict']} (contraction {pm(c['contraction'])}, late slope "
            f"{pm(c['slope_late'], 2)}/gen over generations {c['window'][0]:.0f}-"
            f"{c['window'][1]:.0f}, N={c['n']}, {c['generations']} generations)")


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
    if axis:
        verdict += ("; under axis-aligned joining the early rate is positive too ("
                    + ", ".join(f"{s} {_rate_text(k)}/gen{_window_text(k)}"
                                for s, k in sorted(axis.items()))
                    + "), but that is a statement about those generations only: the pool "
                    "(row N3) sees the distance saturate later, so no asymptotic instability "
                    "is claimed there")
    return ("narrow: " + _class_text(narrow) + "; random frames: " + _class_text(frames),
            verdict, "stability_spectrum.json: table (d=3 fpa, fpa_random_frames)",
            RATE_RULE + "; reproduced for narrow clouds if both fluctuation rates are stable "
            "and the isotropic offset neutral under every schedule; an unstable random-frames "
            "rate under an oblique schedule (" + ", ".join(OBLIQUE_SCHEDULES) + ") is stated "
            "as an instability, one under an axis-aligned schedule only for its window")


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


def _range(values, digits=2):
    lo, hi = min(values), max(values)
    return f"{lo:.{digits}g}" if lo == hi else f"{lo:.{digits}g} to {hi:.{digits}g}"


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


DIRECT_RULE = ("the truth is homogenize(field, tol=...)'s refined solve, tol = 0.1 x the "
               "replicas' median rule error (Richardson extrapolation where the order is "
               "established); a size is 'resolved' if that solve converged in every replica and "
               "in the family's refinement check and the rule's error exceeds 3x its "
               "error_estimate; order in eps = least-squares slope of log error vs log eps over "
               "converged sizes; growth with L = slope of log error vs log L (grows / decreases "
               "beyond 2 se and 0.1, else saturates); refinement 'converges' if homogenize met "
               "its tol for every seed of the refinement check")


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


# ----------------------------------------------------------------------------- output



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


def _tally(verdicts) -> str:
    counts = {v: verdicts.count(v) for v in sorted(set(verdicts))}
    return ", ".join(f"{v} {n}" for v, n in counts.items()) or "none"


@claim("N15", "new: real packings", "does the stress measured in a simulated frictional packing "
       "obey the local constraint the paper derives from the contact geometry (eq. 2), per "
       "grain and per coarse cell, and better nearer isostaticity?", False)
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
    measured = (f"{len(states)} (friction, pressure) states, 250 grains, replicas "
                f"{nearest['grain']['measured']['n']}: per grain {_tally(by_scale['grain'])}; "
                f"cells of 2 a side {_tally(by_scale['cell2'])}; of 4 a side "
                f"{_tally(by_scale['cell4'])}; nearest isostaticity (friction "
                f"{nearest['friction']:g}, p = {nearest['pressure']:g}, z - 3 = "
                f"{nearest['z_minus_3']:.3f}) residual {nearest['grain']['measured']['mean']:.3f}"
                f" vs control {nearest['grain']['control']['mean']:.3f}; slope of residual/"
                f"control vs z - 3: {_f(slope, '.3f')} ± {_f(se, '.3f')}")
    grain = by_scale["grain"]
    if grain and all(v == "obeyed" for v in grain):
        head = "obeyed per grain in every state"
    elif grain and all(v != "not obeyed" for v in grain):
        head = "obeyed only weakly per grain (better than chance, not by half)"
    else:
        head = "not obeyed per grain in " + str(grain.count("not obeyed")) + " states"
    coarse = by_scale["cell2"] + by_scale["cell4"]
    tail = ("; not obeyed by coarse cells" if coarse and all(v == "not obeyed" for v in coarse)
            else "; obeyed at least weakly by some coarse cells")
    trend = ("; closer to the constraint nearer isostaticity" if math.isfinite(slope)
             and slope - N15_TREND_SE * se > 0 else "; no trend toward isostaticity resolved")
    return (measured, "new: " + head + tail + trend + " (simulations, z - 3 >= "
            f"{nearest['z_minus_3']:.2f})", "real_packings.json: constraint",
            "per state and scale the study's verdict on the replica-mean residual |q : sigma| / "
            f"(|q| |sigma|) and its shuffled control (studies/_rules.constraint_class: "
            f"{CONSTRAINT_RULE}); trend resolved if the slope of residual/control against z - 3 "
            f"over at least {N15_MIN_STATES} states exceeds {num(N15_TREND_SE)} se")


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


def _flow_rule() -> str:
    """The replica rule of rgflow.grains.replica_flow_report, from its constants."""
    from fractions import Fraction

    from rgflow.grains.ensemble import AGREEMENT, N_SE

    share = Fraction(AGREEMENT).limit_denominator(12)
    return ("flow verdicts by the replica rule of rgflow.grains.replica_flow_report (firm when "
            f">= {share} of the replicas share the verdict and its thresholds are cleared by "
            f"{num(N_SE)} se)")


def build_rows(res: Results) -> list[Row]:
    rows = []
    for cid, section, quote, basis, fn in CLAIMS:
        res.read = set()
        try:
            out = fn(res)
            measured, verdict, source = out["measured"], out["verdict"], out["source"]
            rule, key = out.get("rule", ""), out.get("key", "")
        except (Missing, KeyError, IndexError, TypeError) as exc:  # older or partial JSON
            measured, verdict, source = f"result missing ({type(exc).__name__}: {exc})", "open", "-"
            rule, key = "open: a number the verdict needs is missing", ""
        rows.append(Row(cid, section, quote, measured, verdict, rule, basis, source, key,
                        tuple(sorted(res.read))))
    return rows


HEADER = "| id | claim | verdict | rests on | basis |"
RULE = "|---|---|---|---|---|"


def _figures(res: Results, source: str) -> list[str]:
    """Figures of the studies a row's source names (``name.json: ...``)."""
    names = re.findall(r"([a-z_0-9]+)\.json", source)
    out = []
    for name in dict.fromkeys(names):
        out += list(res.docs.get(name, {}).get("figures", []))
    return out


def currency(res: Results) -> tuple[str, dict[str, str]]:
    """``(commit, name -> why stale)`` of the results at ``res.commit`` (HEAD if unset):
    the commit's full hash ('' outside git) and the files whose content hash differs
    there (``_common.staleness``)."""
    commit = res.commit or git_state()[0] or ""
    paths = {p for doc in res.docs.values() for p in doc.get("provenance", {}).get("inputs") or {}}
    blobs = blobs_at(paths, commit or None)
    stale = {}
    for name, doc in res.docs.items():
        why = staleness(doc, commit or None, blobs=blobs)
        if why is not None:
            stale[name] = why
    return commit, stale


def _currency_text(why: str | None) -> str:
    if why is None:
        return "yes"
    if why.startswith("changed: "):
        paths = why.removeprefix("changed: ").split(", ")
        more = f" and {len(paths) - 3} more" if len(paths) > 3 else ""
        return "no: changed " + ", ".join(paths[:3]) + more
    return "no: " + why.split(" (")[0]


def _stale_summary(rows: list[Row], stale: dict[str, str], commit: str, n_files: int) -> str:
    """How many rows rest on results that are not current at ``commit``."""
    on_stale = [r.id for r in rows if any(name in stale for name in r.reads)]
    if not stale:
        return f"Every result is current at {commit[:12]} (Sources)."
    return (f"{len(on_stale)} of {len(rows)} rows rest on results not current at "
            f"{commit[:12]} ({len(stale)} of {n_files} files; Sources): "
            "regenerate them with `python studies/run_all.py --rerun-stale`.")


def render(res: Results, rows: list[Row], results_label: str) -> str:
    commit, stale = currency(res)
    lines = [
        "# Claims of the paper, confronted with what rgflow measures",
        "",
        "Generated by `python studies/make_claims.py` from the JSON files in "
        f"`{results_label}`; do not edit by hand. Paper: Ball & Blumenfeld, \"From Plasticity "
        "to a Renormalisation Group\", Phil. Trans. R. Soc. A 361, 731 (2003). Uncertainties "
        "are ± one standard error over independent replicas. Every verdict is computed from the "
        "numbers by the rule in its section (`studies/make_claims.py`); *basis* says what it "
        "rests on: *exact* (symbolic results, identical in fast and full mode), *interpretation "
        "of exact results* (a reading in the paper's terms, derived from exact results by the "
        "rule), *Monte Carlo* (simulation numbers with their standard errors), *direct solve*, "
        "or *none*.",
        "",
        "## Summary",
        "",
        "One line per claim: the claim in a few words, the class of its verdict, the first "
        "number its measured text gives (the section has them all), and the basis.",
        "",
        _stale_summary(rows, stale, commit, len(res.docs)),
        "",
        HEADER,
        RULE,
    ]
    lines += [r.markdown() for r in rows]
    lines += ["", "## Claims", ""]
    for r in rows:
        lines += [r.section_markdown(_figures(res, r.source)), ""]
    lines += ["## Sources", "",
              f"*current at {commit}*: whether the file's content hash (its study script and "
              "every project module it imported, its parameters and mode) is the same at the "
              "commit CLAIMS was generated from (`python studies/run_all.py --stale`).", "",
              f"| file | command | mode | machine (cpus) | commit | finished (UTC) | time (s) | "
              f"current at {commit[:12]} |",
              "|---|---|---|---|---|---|---|---|"]
    for name, doc in sorted(res.docs.items()):
        p = doc.get("provenance", {})
        lines.append(f"| {name}.json | `{p.get('command')}` | {p.get('mode')} | "
                     f"{p.get('machine')} ({p.get('cpu_count')}) | {p.get('git_commit')} | "
                     f"{p.get('finished_utc')} | {p.get('elapsed_s')} | "
                     f"{_currency_text(stale.get(name))} |")
    commits = {doc.get("provenance", {}).get("git_commit") for doc in res.docs.values()}
    dirty = any(doc.get("provenance", {}).get("git_dirty") for doc in res.docs.values())
    lines.append("")
    if len(commits) == 1 and not dirty:
        lines.append(f"Every file comes from one commit ({next(iter(commits))}) with no "
                     "uncommitted changes.")
    else:
        lines.append(f"The files come from {len(commits)} commits"
                     + (" (some with uncommitted changes)" if dirty else "")
                     + ": a reader comparing them should regenerate them with "
                     "`python studies/run_all.py --full`.")
    return "\n".join(lines) + "\n"


_CURRENCY = re.compile(r"^\*current at ([0-9a-f]*)\*", re.M)


def generated_at(markdown: str) -> str | None:
    """The commit a CLAIMS.md text checked its results' currency at (None if it names none)."""
    match = _CURRENCY.search(markdown)
    return match.group(1) if match else None


def exact_rows(markdown: str) -> dict[str, str]:
    """``id -> section`` for the claims whose basis is exact (or an interpretation of exact
    results) in a CLAIMS.md text."""
    out = {}
    blocks = re.split(r"^### ", markdown, flags=re.M)[1:]
    for block in blocks:
        body = block.split("\n## ", 1)[0].strip()
        cid = body.split(":", 1)[0]
        if any(f"**Basis**: {b}." in body for b in EXACT_BASES):
            # the figure links name the study's figures, not the claim's numbers
            out[cid] = "\n".join(line for line in body.splitlines()
                                 if not line.startswith("**Figures**")).strip()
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
