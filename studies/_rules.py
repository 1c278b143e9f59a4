"""Verdict rules shared by a study and the claims (one rule, two readers).

Every rule here is one function with its thresholds as named constants, and its text (the
``*_RULE`` constants) is generated from those constants, so that the text a result or a
claim states and the code that decides cannot disagree.  The study writes the verdict beside
its numbers; the claim (``studies/claims``) either reads that verdict or recomputes it from
the numbers in the results with the same function (so that a mutation of the numbers
changes the row).
"""

from __future__ import annotations

import math
from typing import Final

#: z at the end point claimed by the paper (P6): 3.1 +- 0.1.
P6_Z, P6_TOL = 3.1, 0.1
#: chi^2 (1 degree of freedom) above which the sqrt(p) extrapolation is rejected: 1 % level.
P6_CHI2_1DOF = 6.63
#: Combined SE by which the size check's z may differ; SE added to the tolerance of z0.
P6_SIZE_SE, P6_Z_SE = 3.0, 2.0
P6_RULE = (f"undecided if the z = z0 + a sqrt(p) fit's chi^2 > {P6_CHI2_1DOF} (1 dof, three "
           f"pressures) or the size check differs by > {P6_SIZE_SE:g} combined SE; else "
           f"consistent if |z0 - {P6_Z}| <= {P6_TOL} + {P6_Z_SE:g} SE, else inconsistent")


def p6_verdict(z0: float, z0_se: float, fit_check=None, size_check=None):
    """Verdict of the P6 row from the extrapolated rough-limit coordination ``z0 +- se``.

    Rule (:data:`P6_RULE`): "undecided" if the z = z0 + a sqrt(p) form is rejected by its
    residuals (chi^2 above the 1 % point, 6.63 for one degree of freedom, over three
    pressures) or if the size check's z differs from the small packings' by more than 3
    combined SE; else "consistent" if the claimed 3.1 lies within 0.1 + 2 SE of the measured
    z0, else "inconsistent"; "open" if no number could be measured.  The measurement is of
    LAMMPS simulations, not of the paper's experiment.

    Returns
    -------
    verdict : str
    reasons : list of str
        Why it is undecided (empty otherwise).
    """
    if not (math.isfinite(z0) and math.isfinite(z0_se)):
        return "open", ["no rough-limit coordination measured"]
    reasons = []
    if fit_check and fit_check["dof"] == 1 and fit_check["chi2"] > P6_CHI2_1DOF:
        reasons.append("the sqrt(p) form is rejected")
    if size_check and size_check.get("difference_se"):
        if abs(size_check["difference"]) > P6_SIZE_SE * size_check["difference_se"]:
            reasons.append("z depends on the packing's size")
    if reasons:
        return "undecided", reasons
    ok = abs(z0 - P6_Z) <= P6_TOL + P6_Z_SE * z0_se
    return ("consistent" if ok else "inconsistent"), []


def num(x: float) -> str:
    """A threshold as rule text writes it: ``2``, ``0.5``, ``1e-4`` (never ``1e-04``)."""
    if x == 0 or 1e-3 <= abs(x) < 1e5:
        return f"{x:g}"
    mantissa, _, exponent = f"{x:.6e}".partition("e")
    return f"{mantissa.rstrip('0').rstrip('.')}e{int(exponent)}"


# ------------------------------------------------------------ N14: the point-load response
#: Standard errors by which the paired difference L1(naive) - L1(rule) over realisations,
#: and the gap of the rule's L1 to the realisation spread, must clear zero (response_vs_rule).
RESPONSE_N_SE: Final = 2.0
#: A comparison row is in the converged range when every halving of the cell shrinks the
#: response change by at least this factor (response_vs_rule, Part A).
RESPONSE_CONVERGENCE_RATIO: Final = 1.5
#: The rule's and naive averaging's responses are "practically the same" in a case when in
#: every converged row their margin |L1(naive) - L1(rule)| is below this fraction of the
#: realisation spread (the L1 distance between two realisations' microscopic responses).
RESPONSE_PRACTICAL_FRACTION: Final = 0.25
RESPONSE_CLASS_RULE: Final = (
    f"rule_better if the mean over realisations of D = L1(naive) - L1(rule) exceeds "
    f"{num(RESPONSE_N_SE)} se, naive_better if it is below -{num(RESPONSE_N_SE)} se, else "
    f"indistinguishable; a row is in the converged range when every halving of the cell "
    f"shrinks the response change >= {num(RESPONSE_CONVERGENCE_RATIO)}x")


def response_class(diff_mean: float, diff_se: float) -> str:
    """``rule_better`` / ``naive_better`` / ``indistinguishable`` of the paired difference
    ``L1(naive) - L1(rule)`` (mean, se over realisations): :data:`RESPONSE_CLASS_RULE`."""
    if diff_mean > RESPONSE_N_SE * diff_se:
        return "rule_better"
    if diff_mean < -RESPONSE_N_SE * diff_se:
        return "naive_better"
    return "indistinguishable"


def spread_class(gap: float, se: float) -> str:
    """``above_spread`` / ``below_spread`` / ``comparable``: the rule's L1 minus the
    realisation spread's, against :data:`RESPONSE_N_SE` combined se."""
    if gap > RESPONSE_N_SE * se:
        return "above_spread"
    if gap < -RESPONSE_N_SE * se:
        return "below_spread"
    return "comparable"


def practically_same(margin: float, spread: float) -> bool:
    """Whether a margin ``|L1(naive) - L1(rule)|`` is below
    :data:`RESPONSE_PRACTICAL_FRACTION` of the realisation spread."""
    return abs(margin) < RESPONSE_PRACTICAL_FRACTION * spread


# --------------------------------------------------------- N18: the DEM point-load response
#: Standard errors: the excess of a prediction's L1 over the replica spread that still
#: matches, and the gain over a flat profile that makes it partial (dem_response).
DEM_SPREAD_SE: Final = 2.0
DEM_FLAT_SE: Final = 3.0
DEM_RULE: Final = (
    f"matches if mean(L1_pred - L1_spread) <= {num(DEM_SPREAD_SE)} SE and mean L1_pred < mean "
    f"L1_flat; partial if not but mean(L1_flat - L1_pred) > {num(DEM_FLAT_SE)} SE; else fails; "
    "refused if point_load refused the field in every replica; undecided if < 2 replicas "
    "compared")


def dem_class(excess_mean: float, excess_se: float, gain_mean: float, gain_se: float,
              closer_than_flat: bool, compared: int) -> str:
    """The DEM verdict of one prediction (:data:`DEM_RULE`) from the mean and se over
    replicas of its L1 excess over the replica spread and of its gain over a flat profile."""
    if compared < 2:
        return "undecided (fewer than two replicas compared)"
    if excess_mean <= DEM_SPREAD_SE * excess_se and closer_than_flat:
        return "matches the DEM"
    if gain_mean > DEM_FLAT_SE * gain_se:
        return "partial"
    return "fails"


# ------------------------------------------------- N15, N16: the measured-stress constraint
#: Standard errors by which the shuffled control's residual must exceed the measured one,
#: and the fraction of the control below which the constraint counts as obeyed (not only
#: weakly); the alignment of a block with the RG's constraint must beat its control by
#: CONSTRAINT_SE too (real_packings).
CONSTRAINT_SE: Final = 3.0
CONSTRAINT_FRACTION: Final = 0.5
CONSTRAINT_RULE: Final = (
    f"with d = control - measured over replicas (mean and SE), \"obeyed\" if measured < "
    f"{num(CONSTRAINT_FRACTION)} control and d > {num(CONSTRAINT_SE)} SE (the constraint "
    f"removes at least {1 - CONSTRAINT_FRACTION:.0%} of the chance overlap, significantly); "
    f"\"weakly obeyed\" if only d > {num(CONSTRAINT_SE)} SE; \"not obeyed\" otherwise "
    "(indistinguishable from chance)")
ALIGNMENT_RULE: Final = (
    f"\"aligned\" if the mean |cos| between the RG's block constraint and the one fitted to the "
    f"block's measured stresses exceeds its shuffled control's by more than "
    f"{num(CONSTRAINT_SE)} SE")


def constraint_class(d_mean: float, d_se: float, measured_mean: float,
                     control_mean: float) -> str:
    """``obeyed`` / ``weakly obeyed`` / ``not obeyed`` (:data:`CONSTRAINT_RULE`)."""
    better = d_mean > CONSTRAINT_SE * d_se
    if better and measured_mean < CONSTRAINT_FRACTION * control_mean:
        return "obeyed"
    return "weakly obeyed" if better else "not obeyed"


def alignment_class(gain_mean: float, gain_se: float) -> str:
    """``aligned`` / ``not aligned`` (:data:`ALIGNMENT_RULE`) of the mean |cos| minus its
    control's (mean and se over replicas)."""
    return "aligned" if gain_mean > CONSTRAINT_SE * gain_se else "not aligned"


# ------------------------------------------------------- N4: the hyperbolic fraction's drop
#: A run loses hyperbolic members when its hyperbolic fraction falls by more than this from
#: generation 0 to the last (propagation_type).
HYPERBOLIC_DROP: Final = 0.05


# ------------------------------------------------------- N7-N10: the rule against the solve
#: The truth's wanted accuracy, relative to the rule's error on the same field
#: (rule_vs_direct: tol = DIRECT_TOL_FRACTION x the replicas' median rule error).
DIRECT_TOL_FRACTION: Final = 0.1
#: A size is resolved when the rule's error against the truth exceeds this many times the
#: truth's own error estimate.
DIRECT_RESOLVED_FACTOR: Final = 3.0
#: Growth with L: the fitted slope must clear this many se and this magnitude.
GROWTH_SE: Final = 2.0
GROWTH_MIN_SLOPE: Final = 0.1
DIRECT_RULE: Final = (
    f"the truth is homogenize(field, tol=...)'s refined solve, tol = {num(DIRECT_TOL_FRACTION)} "
    "x the replicas' median rule error (Richardson extrapolation where the order is "
    "established); a size is 'resolved' if that solve converged in every replica and in the "
    f"family's refinement check and the rule's error exceeds {num(DIRECT_RESOLVED_FACTOR)}x its "
    "error_estimate; order in eps = least-squares slope of log error vs log eps over "
    "converged sizes; growth with L = slope of log error vs log L (grows / decreases beyond "
    f"{num(GROWTH_SE)} se and {num(GROWTH_MIN_SLOPE)}, else saturates); refinement "
    "'converges' if homogenize met its tol for every seed of the refinement check")


def growth_class(slope: float, se: float) -> str:
    """``grows`` / ``decreases`` / ``saturates`` (``undetermined`` if the slope is not
    finite) of a fitted slope of log error vs log L: :data:`DIRECT_RULE`."""
    if not math.isfinite(slope):
        return "undetermined"
    if slope > GROWTH_SE * se and slope > GROWTH_MIN_SLOPE:
        return "grows"
    if slope < -GROWTH_SE * se and slope < -GROWTH_MIN_SLOPE:
        return "decreases"
    return "saturates"


def resolved(rule_error: float, truth_error: float) -> bool:
    """Whether the rule's error against a converged truth exceeds
    :data:`DIRECT_RESOLVED_FACTOR` times the truth's own error estimate."""
    return rule_error > DIRECT_RESOLVED_FACTOR * truth_error


# ---------------------------------------------------------------------- isostatic packings
#: Exponent of z - z_iso against p for frictionless soft spheres (O'Hern et al., PRE 68,
#: 011306 (2003)): 1/2.
SQRT_BETA = 0.5
#: Allowance on the exponent beyond its statistical error: small packings (N of a few
#: hundred) and a finite force tolerance bend z(p) at the lowest pressures by a few percent
#: of z - z_iso, which moves a two-decade fit's exponent by up to about 0.1.
SQRT_BETA_TOL = 0.1
#: Allowance on an extrapolated z0 beyond its statistical error: the spread of z0 between
#: preparation protocols at one friction (0.1 in the frictional-disk literature cited in
#: rgflow.packings.simulate).
Z0_TOL = 0.1
SQRT_RULE = (f"undecided if the pressures span < 2 decades or < 4 pressures; else consistent "
             f"if |beta - {SQRT_BETA}| <= {SQRT_BETA_TOL} + 2 SE (beta of the fit "
             f"log(z - z_iso) = log a + beta log p, frictionless packings), else inconsistent")
Z0_RULE = (f"open if no z0 was measured; undecided if the pressures span < 2 decades; else "
           f"consistent if |z0 - z_c| <= {Z0_TOL} + 2 SE (z0 of the fit z = z0 + a sqrt(p)), "
           f"else inconsistent")


def sqrt_scaling_verdict(beta: float, beta_se: float, decades: float, n_pressures: int) -> str:
    """Whether ``z - z_iso`` scales as ``p^(1/2)`` (:data:`SQRT_RULE`)."""
    if not (math.isfinite(beta) and math.isfinite(beta_se)):
        return "open"
    if decades < 2.0 - 1e-9 or n_pressures < 4:
        return "undecided"
    return "consistent" if abs(beta - SQRT_BETA) <= SQRT_BETA_TOL + 2.0 * beta_se \
        else "inconsistent"


def z0_verdict(z0: float, z0_se: float, z_c: float, decades: float) -> str:
    """Whether the extrapolated ``z0 = lim_{p -> 0} z`` is the counted ``z_c`` (:data:`Z0_RULE`)."""
    if not (math.isfinite(z0) and math.isfinite(z0_se)):
        return "open"
    if decades < 2.0 - 1e-9:
        return "undecided"
    return "consistent" if abs(z0 - z_c) <= Z0_TOL + 2.0 * z0_se else "inconsistent"
