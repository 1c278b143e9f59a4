"""Point-load response of a gravity-held LAMMPS slab (``rgflow.packings.slab``; issue 26 item 6).

Small (240 disks, about 2 s per slab): the exact sum rule (the change of the force carried
through every horizontal plane between the load and the floor is the load, vertical and
horizontal, within the bound the residual forces of the disks above the plane allow), the
binned Love-Weber row sums near the load, force and torque balance of every disk in both
states, the loaded disk on the surface, and same seed same result.
"""

from __future__ import annotations

import numpy as np
import pytest

from rgflow.grains import grain_constraints
from rgflow.packings.engine import engine_available

pytestmark = pytest.mark.skipif(not engine_available(), reason="LAMMPS (extra 'dem') missing")

N, MU, TOL = 240, 0.5, 1e-5
FORCE = (1e-3, 2e-3)  # (F_x, F_z down): one and two unit-disk weights (g = 1e-3)


@pytest.fixture(scope="module")
def slab():
    from rgflow.packings.slab import slab_response

    return slab_response(N, MU, seed=3, force=FORCE, force_tolerance=TOL)


def _depths(slab, n=6):
    g = slab.loaded_grain
    below = slab.load_top - slab.reference.positions[g, 1] + slab.reference.radii[g]
    return np.linspace(below + 0.05, slab.load_top - slab.floor_top - 0.05, n)


def _bound(state, y0):
    """|sum of net forces on the disks above y0|: the amount by which a plane's force may
    miss the body forces above it."""
    net, _, _ = state.residuals()
    up = state.positions[:, 1] > y0
    return np.abs(net[up].sum(axis=0))


def test_sum_rule_exact(slab):
    depths = _depths(slab)
    change = slab.plane_force_change(depths)
    expected = slab.expected_plane_force(depths)
    # the expected force is the load plus the (small) change of the weight above the plane
    assert np.allclose(expected, FORCE, rtol=0, atol=0.05 * FORCE[1])
    for z, (fx, fz), (ex, ez) in zip(depths, change, expected, strict=True):
        y0 = slab.load_top - z
        bound = _bound(slab.reference, y0) + _bound(slab.loaded, y0) + 1e-12
        assert abs(fz - ez) <= bound[1], (z, fz, ez)
        assert abs(fx - ex) <= bound[0], (z, fx, ex)
        # and the bound itself is small: the rule holds to 0.5 % of the load
        assert abs(fz - ez) < 0.005 * FORCE[1]
        assert abs(fx - ex) < 0.005 * FORCE[1]


def test_plane_force_is_weight_above(slab):
    st = slab.reference
    for z in _depths(slab, 3):
        y0 = slab.load_top - z
        up = st.positions[:, 1] > y0
        weight = -st.body_forces[up].sum(axis=0)
        assert np.allclose(st.plane_force(y0), weight, atol=_bound(st, y0).max() + 1e-12)


def test_binned_row_sums(slab):
    # arms split among bins: every row below the loaded disk's row sums to the load (the
    # row-averaged plane force), to the balance tolerance
    rows, x0 = slab.binned(8, 2.0)
    sums = rows.sum(axis=1)
    assert rows.shape[0] >= 3 and x0 == 4
    expected = slab.expected_row_force(2.0, rows.shape[0])
    assert np.allclose(expected[1:], FORCE, rtol=0, atol=0.05 * FORCE[1])
    assert np.all(np.abs(sums[1:] - expected[1:]) < 0.005 * FORCE[1]), (sums, expected)
    # the vertical response is concentrated under the load in the top rows
    assert np.argmax(rows[1, :, 1]) in (3, 4, 5)
    # the centroid binning: the same total moment, rows only roughly
    cen, _ = slab.binned(8, 2.0, method="centroid")
    assert np.all(np.abs(cen.sum(axis=1)[1:, 1] / FORCE[1] - 1.0) < 0.5)


def test_every_disk_balanced(slab):
    for st in (slab.reference, slab.loaded):
        assert st.worst_balance < TOL
        net, torque, scale = st.residuals()
        assert np.all(np.linalg.norm(net, axis=1) < TOL * scale)
        assert np.all(np.abs(torque) < TOL * scale * st.radii)
    # the load is applied: the loaded disk's body force is gravity plus the load
    g = slab.loaded_grain
    bf = slab.loaded.body_forces[g] - slab.reference.body_forces[g]
    assert np.allclose(bf, [FORCE[0], -FORCE[1]])


def test_loaded_disk_on_surface(slab):
    st = slab.reference
    g = slab.loaded_grain
    x, r = st.positions, st.radii
    dx = x[:, 0] - x[g, 0]
    dx -= st.width * np.round(dx / st.width)
    above = (x[:, 1] > x[g, 1]) & (np.abs(dx) < r)
    above[g] = False
    assert not above.any()
    assert abs(dx[g]) == 0 and abs(x[g, 0] - 0.5 * st.width) < 0.25 * st.width


def test_packing_images(slab):
    pk = slab.reference.packing()
    assert pk.n_grains > 2 * N  # three images, few pruned
    mid = (pk.grain_ids >= N) & (pk.grain_ids < 2 * N)
    q = grain_constraints(pk).q
    assert np.all(np.isfinite(q[mid & pk.interior]))
    assert (mid & pk.interior).sum() > 0.4 * N


def test_same_seed_same_result(slab):
    from rgflow.packings.slab import slab_response

    again = slab_response(N, MU, seed=3, force=FORCE, force_tolerance=TOL)
    for a, b in ((slab.reference, again.reference), (slab.loaded, again.loaded)):
        assert np.array_equal(a.positions, b.positions)
        assert np.array_equal(a.pairs, b.pairs)
        assert np.array_equal(a.forces, b.forces)
    assert again.loaded_grain == slab.loaded_grain
    other = slab_response(N, MU, seed=4, force=FORCE, force_tolerance=TOL)
    assert not np.array_equal(other.reference.positions, slab.reference.positions)


#: Run in a fresh interpreter: a digest of both states of a small slab (the engine's
#: uninitialised read, see ``rgflow.packings.simulate._Run``, showed only across processes).
_DIGEST = """
import hashlib, sys
import numpy as np
from rgflow.packings.slab import slab_response
r = slab_response(120, 0.5, seed=int(sys.argv[1]), force=(1e-3, 2e-3), force_tolerance=1e-4)
h = hashlib.sha256()
for s in (r.reference, r.loaded):
    for a in (s.positions, s.pairs, s.forces, s.points, s.floor_forces):
        a = np.ascontiguousarray(a)
        h.update(str((a.dtype, a.shape)).encode())
        h.update(a.tobytes())
print(h.hexdigest(), r.loaded_grain)
"""


def _digest(seed: int) -> str:
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", _DIGEST, str(seed)], capture_output=True,
                         text=True, timeout=300, check=True)
    return out.stdout.strip()


def test_same_seed_same_slab_in_fresh_processes():
    first = _digest(5)
    assert _digest(5) == first
    assert _digest(6) != first


@pytest.mark.parametrize("kwargs, match", [
    ({"n_grains": 8}, "n_grains: must be >= 32"),
    ({"friction": 0.0}, r"friction: must be in \(0, 10000\]"),
    ({"gravity": -1e-3}, r"gravity: must be in \(0, 0.1\]"),
    ({"force_tolerance": float("nan")}, "force_tolerance"),
    ({"seed": -1}, "seed: must be >= 0"),
    ({"force": (0.0, 0.0)}, "force: expected a finite nonzero"),
])
def test_bad_arguments_are_named_with_their_range(kwargs, match):
    from rgflow.errors import InputError
    from rgflow.packings.slab import slab_response

    args = {"n_grains": 64, "friction": 0.5, **kwargs}
    with pytest.raises(InputError, match=match):
        slab_response(args.pop("n_grains"), args.pop("friction"), **args)
