"""Packing data model: counts, derived loops, bad input named, JSON round trip, open patches."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial import cKDTree

from rgflow.grains import (
    Packing,
    PackingError,
    grain_constraints,
    honeycomb_packing,
    load_packing,
    open_patch,
    packing_from_dict,
    packing_to_dict,
    save_packing,
    voronoi_packing,
)


def _raw(pk: Packing) -> dict:
    return {
        "centroids": pk.centroids.copy(),
        "contact_points": pk.contact_points.copy(),
        "contact_grains": pk.contact_grains.copy(),
        "loops": [lp.copy() for lp in pk.loops],
        "cell": pk.cell,
    }


def _canonical_cycles(loops) -> set[tuple[int, ...]]:
    out = set()
    for lp in loops:
        lp = list(map(int, lp))
        k = lp.index(min(lp))
        out.add(tuple(lp[k:] + lp[:k]))
    return out


def test_honeycomb_counts_and_topology(lattice):
    n = 4 * 5
    assert (lattice.n_grains, lattice.n_contacts, lattice.n_loops) == (2 * n, 3 * n, n)
    assert np.all(lattice.coordination == 3)
    assert np.all(lattice.loop_sizes == 6)
    assert lattice.interior.all()
    # Euler characteristic of the torus: V - E + F = 0
    assert lattice.n_grains - lattice.n_contacts + lattice.n_loops == 0
    # contacts only join the two sublattices
    assert np.all(lattice.contact_grains[:, 0] % 2 != lattice.contact_grains[:, 1] % 2)


def test_voronoi_is_trivalent_torus_with_odd_loops(voronoi):
    assert np.all(voronoi.coordination == 3)
    assert voronoi.n_loops == 150
    assert voronoi.n_grains - voronoi.n_contacts + voronoi.n_loops == 0
    assert np.any(voronoi.loop_sizes % 2 == 1)
    # each contact separates exactly two loops
    counts = np.bincount(np.concatenate(voronoi.loops), minlength=voronoi.n_contacts)
    assert np.all(counts == 2)


def test_derived_loops_match_voronoi_cells(voronoi):
    derived = Packing.build(
        voronoi.centroids, voronoi.contact_points, voronoi.contact_grains, cell=voronoi.cell
    )
    assert _canonical_cycles(derived.loops) == _canonical_cycles(voronoi.loops)


def test_loop_polygons_are_counterclockwise(voronoi):
    from rgflow.grains.packing import polygon_signed_area

    areas = [polygon_signed_area(voronoi.loop_polygon(k)) for k in range(voronoi.n_loops)]
    assert min(areas) > 0
    # the contact polygons of the loops and of the grains tile the torus
    grain_areas = []
    for g, gc in enumerate(voronoi.grain_contacts):
        poly = voronoi.displacement(voronoi.centroids[g], voronoi.contact_points[gc])
        grain_areas.append(polygon_signed_area(poly))
    assert min(grain_areas) > 0
    total = sum(areas) + sum(grain_areas)
    assert np.isclose(total, abs(np.linalg.det(voronoi.cell)), rtol=1e-12)


# ------------------------------------------------------------------------------- bad input
@pytest.fixture()
def raw():
    return _raw(honeycomb_packing(3, 3))


def _build(d):
    return Packing.build(
        d["centroids"], d["contact_points"], d["contact_grains"], loops=d["loops"], cell=d["cell"]
    )


def test_valid_raw_builds(raw):
    assert _build(raw).n_grains == 18


def test_missing_grain_is_named(raw):
    raw["contact_grains"][4, 1] = 99
    with pytest.raises(PackingError, match=r"contact 4: references grain 99"):
        _build(raw)


def test_self_contact_is_named(raw):
    raw["contact_grains"][2] = [5, 5]
    with pytest.raises(PackingError, match=r"contact 2: joins grain 5 to itself"):
        _build(raw)


def test_duplicated_contact_is_named(raw):
    raw["contact_grains"] = np.vstack([raw["contact_grains"], raw["contact_grains"][7]])
    raw["contact_points"] = np.vstack([raw["contact_points"], raw["contact_points"][7] + 0.01])
    with pytest.raises(PackingError, match=r"contacts 7 and 27: duplicated contact"):
        _build(raw)


@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_non_finite_grain_is_named(raw, value):
    raw["centroids"][6, 1] = value
    with pytest.raises(PackingError, match=r"centroids: grain 6 has non-finite"):
        _build(raw)


def test_non_finite_contact_is_named(raw):
    raw["contact_points"][11, 0] = np.nan
    with pytest.raises(PackingError, match=r"contact_points: contact 11 has non-finite"):
        _build(raw)


def test_grain_with_one_contact_is_named():
    cen = [[0, 0], [1, 0], [0.5, 1], [3, 3]]
    pts = [[0.5, 0], [0.75, 0.5], [0.25, 0.5], [2, 2]]
    cg = [[0, 1], [1, 2], [2, 0], [3, 0]]
    with pytest.raises(PackingError, match=r"grain 3: has 1 contact"):
        Packing.build(cen, pts, cg)


def test_open_loop_is_named(raw):
    lp = raw["loops"][2]
    raw["loops"][2] = np.concatenate([lp[:2], lp[3:]])  # skip a contact: the loop breaks
    with pytest.raises(PackingError, match=r"loop 2: open between contacts"):
        _build(raw)


def test_clockwise_loop_is_rejected(raw):
    raw["loops"][1] = raw["loops"][1][::-1]
    with pytest.raises(PackingError, match=r"loop 1: orientation inconsistent at grain"):
        _build(raw)


def test_missing_loop_in_periodic_packing_is_named(raw):
    del raw["loops"][0]
    with pytest.raises(PackingError, match=r"bounds no loop; a periodic packing must be closed"):
        _build(raw)


def test_loop_claimed_twice_is_named(raw):
    raw["loops"].append(raw["loops"][3].copy())
    with pytest.raises(PackingError, match=r"claimed by loops 3 and 9"):
        _build(raw)


def test_loop_with_missing_contact_is_named(raw):
    raw["loops"][0] = np.append(raw["loops"][0], 500)
    with pytest.raises(PackingError, match=r"loop 0: references contact 500"):
        _build(raw)


def test_contact_graph_not_changed_silently():
    """Bad input must raise, not shrink: nothing is dropped by a failed build."""
    pk = honeycomb_packing(2, 2)
    d = _raw(pk)
    d["contact_grains"][0, 0] = -1
    with pytest.raises(PackingError, match=r"contact 0"):
        _build(d)


# ------------------------------------------------------------------------------- JSON
def test_json_round_trip_preserves_constraints(tmp_path, voronoi):
    path = tmp_path / "pk.json"
    save_packing(voronoi, path)
    back = load_packing(path)
    np.testing.assert_array_equal(back.contact_grains, voronoi.contact_grains)
    np.testing.assert_allclose(grain_constraints(back).q, grain_constraints(voronoi).q, atol=0)


def test_json_without_loops_and_with_string_ids_derives_loops(voronoi):
    d = packing_to_dict(voronoi)
    d.pop("loops")
    for g in d["grains"]:
        g["id"] = f"g{g['id']}"
    for c in d["contacts"]:
        c["id"] = f"c{c['id']}"
        c["grains"] = [f"g{k}" for k in c["grains"]]
    back = packing_from_dict(json.loads(json.dumps(d)))
    assert _canonical_cycles(back.loops) == _canonical_cycles(voronoi.loops)


def test_json_errors_quote_file_ids(voronoi):
    d = packing_to_dict(voronoi)
    d["contacts"][3]["grains"][1] = 10_000
    with pytest.raises(PackingError, match=r"contact 3 references grain 10000"):
        packing_from_dict(d)
    d = packing_to_dict(voronoi)
    for g in d["grains"]:
        g["id"] = f"G{g['id']}"
    for c in d["contacts"]:
        c["grains"] = [f"G{k}" for k in c["grains"]]
    d["grains"][5]["centroid"] = [float("nan"), 0.0]
    with pytest.raises(PackingError, match=r"grain 5 has non-finite.*id 'G5'"):
        packing_from_dict(d)
    d = packing_to_dict(voronoi)
    d["grains"][1]["id"] = 0
    with pytest.raises(PackingError, match=r"duplicated grain id 0"):
        packing_from_dict(d)


def test_json_rejects_wrong_format():
    with pytest.raises(PackingError, match="format"):
        packing_from_dict({"grains": [], "contacts": []})


# ------------------------------------------------------------------------------- open packing
def test_open_patch_interior_grains_keep_their_constraint():
    pk = voronoi_packing(200, seed=9)
    centre = 0.5 * np.diag(pk.cell)
    patch = open_patch(pk, centre, 5.0)
    assert patch.cell is None
    assert 0 < patch.interior.sum() < patch.n_grains
    qp = grain_constraints(patch).q
    assert np.all(np.isnan(qp[~patch.interior]))
    # match patch grains to the periodic ones: an interior grain's q is local, so unchanged
    q = grain_constraints(pk).q
    dist, idx = cKDTree(pk.centroids, boxsize=np.diag(pk.cell)).query(
        np.mod(patch.centroids, np.diag(pk.cell))
    )
    assert dist.max() < 1e-9
    np.testing.assert_allclose(qp[patch.interior], q[idx[patch.interior]], atol=1e-12)
