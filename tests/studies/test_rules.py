"""Every claim's rule text states the thresholds its code uses, and the studies decide by the
same rule functions (``studies/_rules.py``) the claims state.

The thresholds a claim uses are found in its code: the named numeric constants it reads,
and the thresholds of the shared rule functions it calls (``helper_thresholds``); a bare
number in a comparison is refused (it would be a threshold with no name to state).
"""

from __future__ import annotations

import ast
import inspect
import re
import textwrap

import pytest

from tests.studies.test_claims import STUDIES, _results, mc

ROWS = {row.id: row for row in mc.build_rows(_results())}
HELPERS = mc.helper_thresholds()
ORDER = (ast.Lt, ast.Gt, ast.LtE, ast.GtE)


def _code(fn) -> ast.AST:
    return ast.parse(textwrap.dedent(inspect.getsource(getattr(fn, "__wrapped__", fn))))


def _stated(value: float, text: str) -> bool:
    """Whether ``value`` appears in ``text`` as a number of its own (not a digit of one)."""
    pattern = r"(?<![\d.e])" + re.escape(mc.num(value)) + r"(?![\d]|\.\d|e-?\d)"
    return re.search(pattern, text) is not None


def _thresholds(fn) -> tuple[dict[str, float], list[str]]:
    """``name -> value`` of the thresholds a claim's code uses, and its bare numbers."""
    tree, globs = _code(fn), getattr(fn, "__wrapped__", fn).__globals__
    used, bare = {}, []
    slices = {id(n) for sub in ast.walk(tree) if isinstance(sub, ast.Subscript)
              for n in ast.walk(sub.slice)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Name) and node.id.isupper():
            value = globs.get(node.id)
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                used[node.id] = value
        name = (node.func.id if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                else node.id if isinstance(node, ast.Name) else None)
        for i, value in enumerate(HELPERS.get(name, ())):
            used[f"{name}[{i}]"] = value
        if isinstance(node, ast.Compare) and any(isinstance(op, ORDER) for op in node.ops):
            for sub in ast.walk(node):
                if (isinstance(sub, ast.Constant) and isinstance(sub.value, (int, float))
                        and not isinstance(sub.value, bool) and sub.value != 0
                        and id(sub) not in slices):
                    bare.append(repr(sub.value))
        if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "within":
            bare += [repr(k.value.value) for k in node.keywords
                     if isinstance(k.value, ast.Constant)]
    return used, bare


CLAIM_IDS = [cid for cid, *_ in mc.CLAIMS]


@pytest.mark.parametrize("cid", CLAIM_IDS)
def test_rule_text_states_the_thresholds_the_code_uses(cid):
    fn = next(f for c, _s, _q, _b, f in mc.CLAIMS if c == cid)
    used, bare = _thresholds(fn)
    assert not bare, f"{cid}: bare thresholds {bare}: name them and state them in the rule"
    rule = ROWS[cid].rule
    missing = {name: value for name, value in used.items() if not _stated(value, rule)}
    assert not missing, f"{cid}: rule text does not state {missing}:\n{rule}"


def test_the_checker_sees_thresholds():
    # the check is not vacuous: it finds the named thresholds of a few claims, and flags a
    # bare number
    used = {c: _thresholds(f)[0] for c, _s, _q, _b, f in mc.CLAIMS}
    assert used["P8"] == {"P8_SE": 3.0}
    assert "N10_SHRINK_SLOPE" in used["N10"] and "practically_same[0]" in used["N14"]
    assert "_classes[1]" in used["P15"] and "p6_verdict[2]" in used["P6"]

    def bad(res):
        return res["x"] > 0.3

    assert _thresholds(bad)[1] == ["0.3"]
    assert not _stated(0.5, "below 0.55 and 1.5 and 0.5e-3")
    assert _stated(0.5, "below 0.5 of it") and _stated(1e-4, "< -1e-4/gen")


#: study -> the shared rule functions / constants of studies/_rules.py it decides by
STUDY_RULES = {
    "response_vs_rule": {"response_class", "spread_class", "RESPONSE_N_SE",
                         "RESPONSE_CONVERGENCE_RATIO"},
    "dem_response": {"dem_class", "DEM_RULE", "DEM_SPREAD_SE", "DEM_FLAT_SE"},
    "real_packings": {"constraint_class", "alignment_class", "CONSTRAINT_RULE",
                      "ALIGNMENT_RULE", "p6_verdict", "P6_RULE"},
    "propagation_type": {"HYPERBOLIC_DROP"},
    "rule_vs_direct": {"DIRECT_TOL_FRACTION", "growth_class", "resolved"},
}


@pytest.mark.parametrize("study", sorted(STUDY_RULES))
def test_studies_decide_by_the_shared_rules(study):
    source = (STUDIES / f"{study}.py").read_text()
    imported = {alias.name for node in ast.walk(ast.parse(source))
                if isinstance(node, ast.ImportFrom) and node.module == "_rules"
                for alias in node.names}
    assert STUDY_RULES[study] <= imported, STUDY_RULES[study] - imported
    assert "__doc__" not in source, "a rule parsed from a docstring"
