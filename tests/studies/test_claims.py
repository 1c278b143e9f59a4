"""CLAIMS.md verdicts are computed from the numbers: mutating the numbers a claim rests on
changes its verdict (for every Monte Carlo claim and the exact ones that carry a reading)."""

from __future__ import annotations

import copy
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
STUDIES = ROOT / "studies"
if str(STUDIES) not in sys.path:
    sys.path.insert(0, str(STUDIES))

import claims as mc  # noqa: E402  (studies/claims, with the studies' folder on the path)


def _results():
    return mc.Results(STUDIES / "results" / "full")


def _verdicts(res) -> dict[str, str]:
    return {row.id: row.verdict for row in mc.build_rows(res)}


def _part_b(r, dim, ensemble, eps):
    cases = [v for v in r["mc_stability"]["results"]["part_b"].values()
             if v["dim"] == dim and v["ensemble"] == ensemble and v["eps"] == eps
             and v["mode"] == "pool"]
    return max(cases, key=lambda v: v["n"])


def _set(d, path, value):
    for key in path[:-1]:
        d = d[key]
    d[path[-1]] = value


def _rates(r, dim, point, observable, rate, kick_parameter=None):
    """Set every rate of the stability table's rows of (dim, point, observable) to ``rate``
    with a tiny standard error."""
    for row in r["stability_spectrum"]["results"]["table"]:
        if (row["dim"], row["fixed_point"], row["observable"]) == (dim, point, observable) and (
                kick_parameter is None or row["kick_parameter"] == kick_parameter):
            for kick in row["kicks"]:
                kick.update(rate=rate, rate_error=1e-6)


def _every(mapping, fn):
    for value in mapping.values():
        fn(value)


def _z0(r, dim, rough, z0):
    """Set z0 of the isostatic_packings fits of (dim, the largest friction or friction 0)."""
    fits = [a for a in r["isostatic_packings"]["results"]["analyses"] if a["dim"] == dim]
    mu = max(a["friction"] for a in fits) if rough else 0.0
    for a in fits:
        if a["friction"] == mu:
            a.update(z0=z0)


MUTATIONS = {
    # a simulated z0 far from the counted z_c: the simulation line turns inconsistent
    "P1": lambda r: _z0(r, 2, True, 3.5),
    "P3": lambda r: _z0(r, 3, True, 6.0),
    "P5": lambda r: _z0(r, 3, False, 5.0),
    "P7": lambda r: _set(r, ["grains_ensembles", "results", "lattice_sign_check",
                             "max_relative_sum"], 1e-3),
    "P8": lambda r: _every(r["grains_ensembles"]["results"]["spatial_average"],
                           lambda v: v.update(exponent=0.5)),
    "P9": lambda r: _every(r["grains_ensembles"]["results"]["signs"],
                           lambda v: v.update(frustrated_fraction={"mean": 0.0, "se": 0.0})),
    "N1": lambda r: _set(r, ["block_map", "results", "max_distance_combine_vs_reference"], 1e-3),
    "P15": lambda r: _rates(r, 2, "pressureless", "offset", -0.1),
    "P15n": lambda r: _part_b(r, 2, "near_pressureless", 0.01).update(verdict="unstable"),
    "P16": lambda r: _rates(r, 2, "fpa_lab", "distance", 0.1, kick_parameter="isotropic"),
    "P16n": lambda r: [v["ratio_measured_over_predicted"].update(mean=2.0)
                       for v in r["mc_stability"]["results"]["part_a"].values()
                       if v["case"] == "d2_fpa_isotropic"],
    "P17": lambda r: _rates(r, 3, "fpa", "width", 0.1),
    "P18": lambda r: _rates(r, 2, "pressureless", "width", 0.0),
    "P18n": lambda r: _part_b(r, 2, "fpa_random_axes", 0.0).update(
        contraction={"mean": 0.707, "se": 0.001}),
    "P19": lambda r: r["fixed_point_classes"]["results"]["invariance_all_hold"].update(
        admissible_stress_family=False, implied_constraint_family=False),
    "P19n": lambda r: [e["observables"]["pair_distance"].update(rate=-0.1, rate_error=1e-6)
                       for e in r["stability_spectrum"]["results"]["laws"]],
    "N2": lambda r: _set(r, ["pool_trust", "results", "lattice", "max_ks_over_iid95"], 5.0),
    "N3": lambda r: _every(r["fpa_axes_drift"]["results"]["cases"],
                           lambda v: v.update(verdict="unstable")),
    "N4": lambda r: _set(r, ["propagation_type", "results", "summary", "n_dropping"], 0),
    "N5": lambda r: _every(r["grains_ensembles"]["results"]["flows"],
                           lambda v: v.update(verdicts=["narrow"])),
    "N6": lambda r: _every(r["broad_flow"]["results"]["cases"],
                           lambda v: v.update(verdict="a point")),
    "N7": lambda r: _set(r, ["rule_vs_direct", "results", "summary", "eps_order_d2_refined",
                             "near_pressureless", "slope"], 1.0),
    "N8": lambda r: _every(r["rule_vs_direct"]["results"]["refinement"],
                           lambda v: v.update(converged=True)),
    "N10": lambda r: _every(r["rule_vs_direct"]["results"]["summary"]["d2"],
                            lambda v: v.update(exact_pressureless_spread_fit={"slope": 0.0,
                                                                              "se": 0.01},
                                               exact_fpa_spread_fit={"slope": 0.0,
                                                                     "se": 0.01})),
    "N9": lambda r: _every(r["rule_vs_direct"]["results"]["d3"],
                           lambda by: _every(by, lambda v: v.update(
                               rule_lab_fpa={"mean": 0.0, "se": 0.0},
                               exact_lab_fpa={"mean": 1.0, "se": 0.0}))),
    "N11": lambda r: _part_b(r, 3, "near_pressureless", 0.1).update(
        slope_late={"mean": 0.05, "se": 0.001}, verdict="unstable"),
    "N12": lambda r: _every(r["stability_spectrum"]["results"]["part_a3_tree"]["tree"],
                            lambda v: v.update(rate=-0.05)),
    "N14": lambda r: _every(r["response_vs_rule"]["results"]["cases"], lambda c: _every(
        c["comparison"], lambda v: v.update(rule_vs_naive="rule_better", in_range=True))),
    # the grain residual far below its control in every state: obeyed, not weakly
    "N15": lambda r: _every(r["real_packings"]["results"]["constraint"],
                            lambda st: st["grain"].update(verdict="obeyed")),
    "N16": lambda r: _every(r["real_packings"]["results"]["blocks"], lambda e: _every(
        e, lambda b: b.update(alignment_verdict="aligned"))),
    # every axis-aligned coarse field hyperbolic: the count of mixed-type cases changes
    "N17": lambda r: _every(r["response_vs_rule"]["results"]["d3"], lambda by_k: _every(
        by_k, lambda row: row["axis"].update(responses=row["axis"]["replicas"]))),
    "N18": lambda r: _every(r["dem_response"]["results"]["verdicts"],
                            lambda v: v.update(verdict="matches")),
    "N13": lambda r: r["stability_spectrum"]["results"]["symmetries"]["d2_random_direction"][
        "pointwise"]["elements"].append({"name": "q_yy -> -q_yy", "lab_map": False}),
}


def test_p6_reads_simulated_packings_when_there_are_some():
    # without real_packings results: open; with a measurement the verdict follows the
    # numbers (consistent within 0.1 + 2 se of 3.1, else inconsistent)
    res = _results()
    bare = copy.deepcopy(res)
    bare.docs.pop("real_packings", None)
    assert _verdicts(bare)["P6"] == "open"
    for z0, expected in ((3.08, "consistent"), (3.5, "inconsistent")):
        mutated = copy.deepcopy(res)
        mutated.docs["real_packings"] = {"results": {"p6": {
            "z0": z0, "z0_se": 0.05, "friction": 100.0, "extrapolation": "test"}}}
        assert _verdicts(mutated)["P6"].startswith(expected)
    # the extrapolation can fail: a rejected sqrt(p) form, or a size dependence, is undecided
    fit = {"chi2": 9.0, "dof": 1, "z0_linear_in_p": 3.2, "model_shift": 0.1, "points": []}
    size = {"n_grains": 1000, "n_small": 250, "pressure": 1e-3, "z": {"mean": 3.3, "se": 0.01},
            "z_small": {"mean": 3.1, "se": 0.01}, "difference": 0.2, "difference_se": 0.014}
    for check in ({"fit_check": fit}, {"size_check": size}):
        mutated = copy.deepcopy(res)
        mutated.docs["real_packings"] = {"results": {"p6": {
            "z0": 3.08, "z0_se": 0.05, "friction": 100.0, "extrapolation": "test", **check}}}
        assert _verdicts(mutated)["P6"].startswith("undecided")


def _isostatic(*analyses, size_checks=()):
    """A synthetic isostatic_packings result: (dim, friction, z0, z0_se, decades) rows."""
    rows = [{"dim": d, "friction": mu, "n": 400, "z0": z0, "z0_se": se, "decades": dec,
             "points": [{"p": 1e-5}, {"p": 1e-2}], "runs": [{}, {}, {}, {}]}
            for d, mu, z0, se, dec in analyses]
    return {"results": {"analyses": rows, "size_checks": list(size_checks)}}


def test_counting_rows_read_the_simulated_packings():
    # P1 (d = 2 rough), P3 (d = 3 rough, against the counted 4, not the paper's 6) and P5
    # (smooth spheres, friction 0): open without simulations, else the z0 rule decides
    res = _results()
    bare = copy.deepcopy(res)
    bare.docs.pop("isostatic_packings", None)
    v = _verdicts(bare)
    assert "simulation open" in v["P1"] and "simulation open" in v["P3"]
    cases = [
        ("P1", [(2, 100.0, 3.03, 0.01, 3.0)], "simulation d = 2 consistent with z_c = 3"),
        ("P1", [(2, 100.0, 3.30, 0.01, 3.0)], "simulation d = 2 inconsistent"),
        ("P1", [(2, 100.0, 3.03, 0.01, 1.5)], "simulation d = 2 undecided"),
        ("P3", [(3, 100.0, 4.05, 0.02, 2.5)], "simulation d = 3 consistent with z_c = 4"),
        ("P3", [(3, 100.0, 6.00, 0.02, 2.5)], "simulation d = 3 inconsistent"),
        ("P5", [(2, 0.0, 3.99, 0.01, 3.0), (3, 0.0, 5.98, 0.02, 2.5)],
         "simulation d = 2 consistent with z_c = 4; simulation d = 3 consistent with z_c = 6"),
        ("P5", [(2, 0.0, 3.99, 0.01, 3.0), (3, 0.0, 5.50, 0.02, 2.5)],
         "simulation d = 3 inconsistent"),
    ]
    for cid, analyses, expected in cases:
        mutated = copy.deepcopy(res)
        mutated.docs["isostatic_packings"] = _isostatic(*analyses)
        assert expected in _verdicts(mutated)[cid], (cid, analyses)
    # the size check can fail: z0 moving with N by more than 0.1 + 3 combined SE
    mutated = copy.deepcopy(res)
    mutated.docs["isostatic_packings"] = _isostatic((2, 100.0, 3.03, 0.01, 3.0), size_checks=[
        {"dim": 2, "friction": 100.0, "n": 400, "n_small": 100, "z0": 3.03, "z0_small": 3.3,
         "difference": -0.27, "difference_se": 0.02}])
    assert "simulation d = 2 undecided (z0 depends on the packing's size)" in (
        _verdicts(mutated)["P1"])


def _state(z_minus_3, measured, control, se=0.005):
    g = {"measured": {"mean": measured, "se": se, "n": 4},
         "control": {"mean": control, "se": se, "n": 4},
         "difference": {"mean": control - measured, "se": se * 2**0.5}, "verdict": "obeyed"}
    return {"friction": 100.0, "pressure": 1e-4, "z_minus_3": z_minus_3, "grain": g,
            "cell2": {"verdict": "not obeyed"}, "cell4": {"verdict": "not obeyed"}}


def test_n15_decides_at_isostaticity():
    # residual and control extrapolated to z = 3 over z - 3 <= 0.5; decided only with a state
    # within 0.05 of isostaticity; the class is constraint_class's at the extrapolated values
    res = _results()

    def n15(states):
        mutated = copy.deepcopy(res)
        mutated.docs["real_packings"]["results"]["constraint"] = {
            f"s{k}": st for k, st in enumerate(states)}
        return _verdicts(mutated)["N15"]

    zs = (0.03, 0.1, 0.2, 0.4)
    assert "at isostaticity obeyed" in n15([_state(z, 0.05 + 0.3 * z, 0.35) for z in zs])
    assert "at isostaticity weakly obeyed" in n15([_state(z, 0.25 + 0.1 * z, 0.35) for z in zs])
    assert "at isostaticity not obeyed" in n15([_state(z, 0.35, 0.35) for z in zs])
    assert "at isostaticity undecided" in n15([_state(z, 0.05 + 0.3 * z, 0.35)
                                                for z in (0.1, 0.2, 0.4)])
    assert "at isostaticity open" in n15([_state(z, 0.1, 0.35) for z in (0.6, 0.8, 1.0)])


def test_every_measured_claim_has_a_mutation():
    measured = {cid for cid, _s, _q, basis, _f in mc.CLAIMS
                if basis in ("Monte Carlo", "direct solve", "exact + simulation")}
    assert measured <= set(MUTATIONS), sorted(measured - set(MUTATIONS))


@pytest.mark.parametrize("cid", sorted(MUTATIONS))
def test_mutating_the_numbers_changes_the_verdict(cid):
    res = _results()
    before = _verdicts(res)[cid]
    assert not before.startswith("open"), f"{cid} has no result in the committed JSON"
    mutated = copy.deepcopy(res)
    MUTATIONS[cid](mutated.docs)
    after = _verdicts(mutated)[cid]
    assert after != before, f"{cid}: verdict unchanged by the mutation: {before}"


def test_committed_claims_are_the_generated_ones():
    # currency is checked at the commit CLAIMS names (the one it was generated from)
    committed = (STUDIES / "CLAIMS.md").read_text()
    commit = mc.generated_at(committed)
    assert commit, "CLAIMS.md names no commit its currency was checked at"
    res = mc.Results(STUDIES / "results" / "full", commit=commit)
    text = mc.render(res, mc.build_rows(res), "studies/results/full")
    assert text == committed


def test_rows_on_stale_results_are_counted():
    res = mc.Results(STUDIES / "results" / "full", commit="HEAD")
    rows = mc.build_rows(res)
    assert all(row.reads for row in rows if row.basis != "none"), "a row read no results"
    commit, _stale = mc.currency(res)
    # only rigidity_counting stale: exactly the rows that read it are counted
    on = [r.id for r in rows if "rigidity_counting" in r.reads]
    text = mc.stale_summary(rows, {"rigidity_counting": "x"}, commit, len(res.docs))
    assert text.startswith(f"{len(on)} of {len(rows)} rows rest on results not current")
    assert on == ["P1", "P2", "P3", "P4", "P5"]


def test_every_row_states_its_rule_and_basis():
    for row in mc.build_rows(_results()):
        assert row.rule, row.id
        assert row.basis in ("exact", "interpretation of exact results", "exact + simulation",
                             "Monte Carlo", "direct solve", "none"), row.id


# ------------------------------------------------------------------ rule defects, pinned
def _rows_of(r, dim, point, schedule=None):
    return [row for row in r["stability_spectrum"]["results"]["table"]
            if row["dim"] == dim and row["fixed_point"] == point
            and (schedule is None or row["schedule"] == schedule)]


def _verdict_after(cid, mutate):
    mutated = copy.deepcopy(_results())
    mutate(mutated.docs)
    return _verdicts(mutated)[cid]


def _set_rows(rows, rate):
    for row in rows:
        for kick in [*row["kicks"], *([row["tree"]] if "tree" in row else [])]:
            kick.update(rate=rate, rate_error=1e-6, window_trusted=True)


def test_p18_a_difference_where_the_mirror_forces_equality_does_not_reproduce():
    # making only the alternating rows differ (the mirror holds there) must not flip P18
    def alternating_only(r):
        _set_rows([row for row in _rows_of(r, 2, "pressureless", "alternating")
                   if row["observable"] == "width"], 0.05)

    assert not _verdict_after("P18", alternating_only).startswith("reproduced")

    def oblique(r):
        _set_rows([row for row in _rows_of(r, 2, "pressureless", "random_direction")
                   if row["observable"] == "width"], 0.05)

    assert _verdict_after("P18", oblique).startswith("reproduced")


def test_n13_needs_the_mirror_on_every_axis_aligned_schedule():
    def drop(r):
        elements = r["stability_spectrum"]["results"]["symmetries"]["d2_alternating"][
            "pointwise"]["elements"]
        elements[:] = [e for e in elements if e["name"] != "q_yy -> -q_yy"]

    assert _verdicts(_results())["N13"].startswith("new")
    assert _verdict_after("N13", drop).startswith("open")


def test_p15_names_a_neutral_fluctuation():
    def neutral(r):
        _set_rows([row for row in _rows_of(r, 2, "pressureless")
                   if row["observable"] == "width"], 0.0)

    verdict = _verdict_after("P15", neutral)
    assert "a fluctuation is neutral" in verdict and "undecided" not in verdict


def test_p17_states_an_axis_aligned_rate_only_for_its_window():
    def axis_only(r):
        _set_rows(_rows_of(r, 3, "fpa_random_frames", "random_direction"), -0.05)

    def short_window(r):
        axis_only(r)
        for row in _rows_of(r, 3, "fpa_random_frames", "alternating"):
            if "tree" in row:
                row["tree"]["window"] = [3, 14]

    def physical_window(r):
        axis_only(r)
        for row in _rows_of(r, 3, "fpa_random_frames", "alternating"):
            if "tree" in row:
                row["tree"]["window"] = [3, 22]

    verdict = _verdict_after("P17", short_window)
    assert "unstable under oblique joining" not in verdict
    assert "no asymptotic instability is claimed" in verdict and "grains" in verdict
    # the same rate on a window that reaches blocks of 2^22 grains is about packings
    verdict = _verdict_after("P17", physical_window)
    assert "over the whole physical range" in verdict and "2^22" in verdict


def test_n11_names_the_generation_of_every_number():
    row = next(r for r in mc.build_rows(_results()) if r.id == "N11")
    assert "at the trusted horizon g =" in row.measured and "at g = 120" in row.measured
    before = row.measured

    def end(r):
        case = _part_b(r, 3, "near_pressureless", 0.1)
        case["series"]["chi_quantiles"][-1][3] = 0.5

    mutated = copy.deepcopy(_results())
    end(mutated.docs)
    after = next(r for r in mc.build_rows(mutated) if r.id == "N11").measured
    assert after != before and "0.500 at g = 120" in after


# ------------------------------------------------------------------ claims as records
def test_every_claim_is_a_record_with_a_class_of_the_vocabulary():
    from rgflow.verdicts import CLAIM_CLASSES

    rows = mc.build_rows(_results())
    assert [r.id for r in rows] == list(mc.ORDER)
    for row in rows:
        assert isinstance(row, mc.Record)
        assert row.verdict_class in CLAIM_CLASSES, row.id
        assert row.verdict.startswith(row.verdict_class)
        assert row.detail == row.verdict[len(row.verdict_class):].lstrip(" :;,")
    n1 = next(r for r in rows if r.id == "N1")
    assert n1.verdict_class == "reproduced" and n1.reads == ("block_map",)
    assert all(isinstance(x, float) for x in n1.numbers) and n1.numbers
    with pytest.raises(ValueError):
        mc.Record("X", "s", "c", "m", "looks fine", "r", "exact", "src")


def test_a_verdict_outside_the_vocabulary_is_refused():
    from rgflow.verdicts import claim_class

    assert claim_class("not reproduced for narrow clouds: x") == (
        "not reproduced", "for narrow clouds: x")
    assert claim_class("reproduced (new check)")[0] == "reproduced"
    assert claim_class("new: a finding") == ("new", "a finding")
    for text in ("reproducedish", "fine: all good", ""):
        with pytest.raises(ValueError):
            claim_class(text)


def test_no_claims_module_is_over_500_lines():
    for path in (STUDIES / "claims").glob("*.py"):
        assert len(path.read_text().splitlines()) <= 500, path.name
    assert len((STUDIES / "make_claims.py").read_text().splitlines()) <= 100
