"""The verdict rules of ``studies/isostatic_packings.py`` (``studies/_rules.py``) decide from
their numbers and fail when the numbers say so (mutations of passing inputs)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

STUDIES = Path(__file__).resolve().parents[2] / "studies"


@pytest.fixture(scope="module")
def rules():
    spec = importlib.util.spec_from_file_location("isostatic_rules", STUDIES / "_rules.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_sqrt_scaling_rule(rules):
    v = rules.sqrt_scaling_verdict
    assert v(0.52, 0.03, 2.0, 5) == "consistent"
    # mutations: the exponent moved beyond 0.1 + 2 SE, too few decades or pressures, no number
    assert v(0.52 + 0.2, 0.03, 2.0, 5) == "inconsistent"
    assert v(0.30, 0.03, 2.0, 5) == "inconsistent"
    assert v(0.52, 0.03, 1.5, 5) == "undecided"
    assert v(0.52, 0.03, 2.0, 3) == "undecided"
    assert v(math.nan, 0.03, 2.0, 5) == "open"
    # the boundary: |beta - 0.5| = 0.1 + 2 SE is consistent, a little more is not
    assert v(0.5 + 0.1 + 2 * 0.02, 0.02, 2.0, 5) == "consistent"
    assert v(0.5 + 0.1 + 2 * 0.02 + 1e-9, 0.02, 2.0, 5) == "inconsistent"


def test_z0_rule(rules):
    v = rules.z0_verdict
    assert v(4.05, 0.02, 4, 2.0) == "consistent"
    assert v(3.05, 0.02, 3, 2.0) == "consistent"
    # mutations: z0 off by more than 0.1 + 2 SE, fewer than two decades, nothing measured
    assert v(4.25, 0.02, 4, 2.0) == "inconsistent"
    assert v(3.5, 0.1, 3, 2.0) == "inconsistent"
    assert v(4.05, 0.02, 4, 1.0) == "undecided"
    assert v(math.nan, 0.02, 4, 2.0) == "open"
    # the paper's d = 3 rough-grain count (6) against a measured z0 near 4 fails
    assert v(4.1, 0.05, 6, 2.0) == "inconsistent"
