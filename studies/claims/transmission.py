"""Claims of the paper's *Stress Transmission Calculations*: the grain constraint's sign
choice, its spatial average, its frustration.
"""

from __future__ import annotations

import math

from _rules import num

from .base import EXACT_TOL, P8_SE, P9_SE, STC, claim, pm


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
