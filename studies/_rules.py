"""Verdict rules shared by a study and ``make_claims.py`` (one rule, two readers).

The study writes the verdict beside its numbers; ``make_claims`` recomputes it from the
numbers in the results (so that a mutation of the numbers changes the row), with the same
function.
"""

from __future__ import annotations

import math

#: z at the end point claimed by the paper (P6): 3.1 +- 0.1.
P6_Z, P6_TOL = 3.1, 0.1
#: chi^2 (1 degree of freedom) above which the sqrt(p) extrapolation is rejected: 1 % level.
P6_CHI2_1DOF = 6.63
P6_RULE = (f"undecided if the z = z0 + a sqrt(p) fit's chi^2 > {P6_CHI2_1DOF} (1 dof, three "
           f"pressures) or the size check differs by > 3 combined SE; else consistent if "
           f"|z0 - {P6_Z}| <= {P6_TOL} + 2 SE, else inconsistent")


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
        if abs(size_check["difference"]) > 3.0 * size_check["difference_se"]:
            reasons.append("z depends on the packing's size")
    if reasons:
        return "undecided", reasons
    ok = abs(z0 - P6_Z) <= P6_TOL + 2.0 * z0_se
    return ("consistent" if ok else "inconsistent"), []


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
