"""Shared fixtures for the grain-level tests (small packings, built once per session)."""

from __future__ import annotations

import pytest

from rgflow.grains import honeycomb_packing, perturb_packing, voronoi_packing


@pytest.fixture(scope="session")
def lattice():
    return honeycomb_packing(4, 5)


@pytest.fixture(scope="session")
def perturbed():
    return perturb_packing(honeycomb_packing(8, 8), 0.08, seed=11)


@pytest.fixture(scope="session")
def voronoi():
    return voronoi_packing(150, seed=5)
