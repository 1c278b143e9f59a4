"""The claims' common ground: the results reader, the record, the registry, the shared
thresholds and the helpers several parts use (growth rates, scan cases).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from _rules import num

from rgflow.verdicts import claim_class


class Missing(Exception):
    """A result the row needs is not in the JSON files."""


@dataclass
class Record:
    """One claim of the paper confronted with the results, as a typed record.

    ``measured``: the numbers, in words; ``numbers``: the numbers that text states, in order
    (parsed from it); ``verdict``: the verdict text, which begins with its class;
    ``verdict_class``: that class, one of ``rgflow.verdicts.CLAIM_CLASSES``; ``detail``: the
    verdict text after its class; ``rule``: how the verdict follows from the numbers;
    ``basis``: what it rests on (:data:`BASES`); ``source``: the JSON files and keys, in
    words; ``reads``: the studies whose results the claim read; ``key``: the number the
    summary shows (else the first of ``measured``).
    """

    id: str
    section: str
    claim: str
    measured: str
    verdict: str
    rule: str
    basis: str
    source: str
    key: str = ""
    #: The studies whose results the claim read.
    reads: tuple[str, ...] = ()
    verdict_class: str = field(init=False)
    detail: str = field(init=False)
    numbers: tuple[float, ...] = field(init=False)

    def __post_init__(self) -> None:
        if self.basis not in BASES:
            raise ValueError(f"{self.id}: basis {self.basis!r} not one of {BASES}")
        self.verdict_class, self.detail = claim_class(self.verdict)
        self.numbers = tuple(float(x) for x in _NUMBER.findall(self.measured))

    @property
    def exact(self) -> bool:
        """Rests only on exact (symbolic) results: identical in fast and full mode."""
        return self.basis in EXACT_BASES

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
BASES = (*EXACT_BASES, "exact + simulation", "Monte Carlo", "direct solve", "none")
_NUMBER = re.compile(r"(?<![\w.])[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?(?![\w.])")
#: The record's former name.
Row = Record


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
#: P1, P3, P5: combined se beyond the z0 tolerance by which the size check's two z0 may differ.
ISO_SIZE_SE: Final = 3.0
#: N15: states a trend needs, and the se its slope must clear.
N15_MIN_STATES: Final = 3
N15_TREND_SE: Final = 3.0
#: N15 at isostaticity: the states fitted (z - 3 at most this), and the nearest state's
#: z - 3 at most this for the extrapolation to z = 3 to decide.
N15_WINDOW: Final = 0.5
N15_NEAR: Final = 0.05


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
        "z0_verdict": (r.Z0_TOL,), "Z0_RULE": (r.Z0_TOL,),
        "p6_verdict": (r.P6_Z, r.P6_TOL, r.P6_CHI2_1DOF, r.P6_SIZE_SE, r.P6_Z_SE),
        "practically_same": (r.RESPONSE_PRACTICAL_FRACTION,),
        "RESPONSE_CLASS_RULE": (r.RESPONSE_N_SE, r.RESPONSE_CONVERGENCE_RATIO),
        "DEM_RULE": (r.DEM_SPREAD_SE, r.DEM_FLAT_SE),
        "CONSTRAINT_RULE": (r.CONSTRAINT_SE, r.CONSTRAINT_FRACTION),
        "ALIGNMENT_RULE": (r.CONSTRAINT_SE,),
        "_flow_rule": (g.N_SE,),
        "DIRECT_RULE": (r.DIRECT_TOL_FRACTION, r.DIRECT_RESOLVED_FACTOR, r.GROWTH_SE,
                        r.GROWTH_MIN_SLOPE),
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


def _part_a(res, case, mode):
    entries = [v for v in res.get("mc_stability", "part_a").values()
               if v["case"] == case and v["mode"] == mode]
    if not entries:
        raise Missing(f"mc_stability part_a {case} {mode}")
    return max(entries, key=lambda v: (v["eps"], v["n"]))


def _range(values, digits=2):
    lo, hi = min(values), max(values)
    return f"{lo:.{digits}g}" if lo == hi else f"{lo:.{digits}g} to {hi:.{digits}g}"


def _tally(verdicts) -> str:
    counts = {v: verdicts.count(v) for v in sorted(set(verdicts))}
    return ", ".join(f"{v} {n}" for v, n in counts.items()) or "none"


def _flow_rule() -> str:
    """The replica rule of rgflow.grains.replica_flow_report, from its constants."""
    from fractions import Fraction

    from rgflow.grains.ensemble import AGREEMENT, N_SE

    share = Fraction(AGREEMENT).limit_denominator(12)
    return ("flow verdicts by the replica rule of rgflow.grains.replica_flow_report (firm when "
            f">= {share} of the replicas share the verdict and its thresholds are cleared by "
            f"{num(N_SE)} se)")
