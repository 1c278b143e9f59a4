"""Marginal-rigidity counting: z against z_c = 2 f / g."""

from __future__ import annotations

import numpy as np
import pytest

from rgflow.grains import critical_coordination, open_patch, rigidity_count


@pytest.mark.parametrize(
    ("f", "g", "zc"),
    [
        (3, 2, 3.0),  # 2D rough grains (the paper's 'smoking gun' z = 3)
        (3, 1, 6.0),  # 2D smooth aspherical
        (2, 1, 4.0),  # 2D smooth discs (no torques)
        (6, 1, 12.0),  # 3D smooth aspherical
        (3, 1, 6.0),  # 3D smooth spheres
        (6, 3, 4.0),  # 3D rough grains: the rule gives 4, not the paper's 6
    ],
)
def test_critical_coordination_rule(f, g, zc):
    assert critical_coordination(f, g) == zc


@pytest.mark.parametrize("kind", ["lattice", "perturbed", "voronoi"])
def test_trivalent_packings_are_marginally_rigid(kind, lattice, perturbed, voronoi):
    pk = {"lattice": lattice, "perturbed": perturbed, "voronoi": voronoi}[kind]
    rc = rigidity_count(pk)
    assert rc.mean_coordination == pytest.approx(3.0)
    assert rc.critical_coordination == 3.0
    assert rc.degrees_of_freedom == rc.constraints == 3 * pk.n_grains
    assert rc.verdict == "marginally rigid"
    smooth = rigidity_count(pk, rough=False)
    assert smooth.critical_coordination == 6.0 and smooth.verdict == "hypostatic"


def test_open_patch_is_hypostatic(voronoi):
    patch = open_patch(voronoi, 0.5 * np.diag(voronoi.cell), 4.0)
    rc = rigidity_count(patch)
    assert rc.mean_coordination < 3.0
    assert rc.excess < 0 and rc.verdict == "hypostatic"
