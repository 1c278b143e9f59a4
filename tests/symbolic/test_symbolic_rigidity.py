"""Marginal rigidity z_c = 2 f / g for all eight cases, and the comparison with the paper."""

from __future__ import annotations

import pytest
import sympy as sp

from symbolic import critical_coordination
from symbolic.rigidity import coordination_table, paper_disagreements

EXPECTED = {
    (2, True, False): 3,  # f = 3, g = 2
    (2, True, True): 3,  # rough discs still rotate: f = 3
    (2, False, False): 6,  # f = 3, g = 1
    (2, False, True): 4,  # no torques: f = 2
    (3, True, False): 4,  # f = 6, g = 3
    (3, True, True): 4,
    (3, False, False): 12,  # f = 6, g = 1
    (3, False, True): 6,  # no torques: f = 3
}


@pytest.mark.parametrize(("key", "value"), sorted(EXPECTED.items()))
def test_critical_coordination_values(key: tuple[int, bool, bool], value: int) -> None:
    z = critical_coordination(*key)
    assert isinstance(z, sp.Rational)
    assert z == value


def test_only_rough_3d_disagrees_with_paper() -> None:
    bad = paper_disagreements()
    assert [(r["dim"], r["rough"], r["spherical"]) for r in bad] == [(3, True, False)]
    assert bad[0]["z_c"] == 4 and bad[0]["paper"] == 6
    assert len(coordination_table()) == 8


def test_invalid_dimension() -> None:
    with pytest.raises(ValueError):
        critical_coordination(4, True, False)
