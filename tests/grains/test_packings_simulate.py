"""LAMMPS-driven packings (optional extra ``dem``, installed by the README's test command).

Small (~200 grains, seconds): every non-rattler grain in force and torque balance below the
stated tolerance, the pressure of the balanced state at the target (Love-Weber route, against
the engine's virial which the protocol controlled), and the coordination in the range rigidity
allows for frictional disks.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from rgflow.grains import grain_constraints
from rgflow.packings import force_balance, love_weber_stress, pressure, simulate
from rgflow.packings.engine import load_lammps


@pytest.fixture(scope="module")
def packing():
    return simulate(200, friction=0.5, pressure=1e-2, seed=3, force_tolerance=1e-2)


#: Run in a fresh interpreter: a small packing, printed as a digest of every array that
#: defines it (positions, radii, contacts, forces, rattlers) and its step count.
_DIGEST = """
import hashlib, sys
import numpy as np
from rgflow.packings import simulate
pk = simulate(64, friction=0.5, pressure=1e-2, seed=int(sys.argv[1]))
h = hashlib.sha256()
for a in (pk.centroids, pk.radii, pk.contact_grains, pk.contact_points, pk.normal_forces,
          pk.tangential_forces, pk.grain_ids, pk.rattler_ids, pk.rattler_centroids):
    a = np.ascontiguousarray(a)
    h.update(str((a.dtype, a.shape)).encode())
    h.update(a.tobytes())
print(h.hexdigest(), pk.provenance["steps"], pk.provenance["balance_checks"])
"""


def _digest(seed: int) -> str:
    out = subprocess.run([sys.executable, "-c", _DIGEST, str(seed)], capture_output=True,
                         text=True, timeout=300, check=True)
    return out.stdout.strip()


def test_same_seed_same_packing_in_fresh_processes():
    # bit-identical packings of one seed from separate interpreters (the engine once read
    # uninitialised memory when friction was switched on; see simulate._Run)
    first = _digest(5)
    assert _digest(5) == first
    assert _digest(6) != first  # and the digest does see the seed


def test_engine_failure_is_a_typed_error():
    # an engine error (here LAMMPS's "Non-numeric atom coords - simulation unstable", from a
    # NaN coordinate met by the box rescaling) is an EngineError, which is a
    # NotConvergedError, with LAMMPS's message, not a bare Exception
    from rgflow.errors import EngineError, NotConvergedError
    from rgflow.packings.simulate import _Run

    radii = np.full(20, 0.5)
    run = _Run(20, radii, 6.0, 0, 0.5, 1.0, 0.5, 0.2, 0.01)
    try:
        run.lmp.numpy.extract_atom("x")[0, 0] = np.nan
        with pytest.raises(EngineError, match="LAMMPS stopped.*unstable") as info:
            run.scale_box(0.99)
        assert isinstance(info.value, NotConvergedError)
    finally:
        run.close()


def test_lammps_imports_without_library_path():
    # a fresh interpreter without LD_LIBRARY_PATH: the MPI library of the mpich wheel is found
    # by rgflow.packings.engine, and LAMMPS has its GRANULAR package
    env = {k: v for k, v in os.environ.items() if k != "LD_LIBRARY_PATH"}
    code = ("from rgflow.packings.engine import load_lammps\n"
            "m = load_lammps()\n"
            "lmp = m.lammps(cmdargs=['-log', 'none', '-screen', 'none'])\n"
            "print(lmp.version(), lmp.has_package('GRANULAR'))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, timeout=120, check=True)
    version, granular = out.stdout.split()
    assert int(version) >= 20250722 and granular == "True"
    assert load_lammps().__version__ == int(version)


def test_every_grain_balanced_below_tolerance(packing):
    fb = force_balance(packing)
    tol = packing.provenance["force_tolerance"]
    assert fb.force_residual.max() < tol
    assert fb.torque_residual.max() < tol
    # the balance is a property of the packing, not of the criterion being loose: the mean
    # residual is far below the worst one
    assert np.mean(fb.force_residual) < 0.3 * tol


def test_pressure_at_target_and_stress_consistent(packing):
    p = pressure(packing)
    assert abs(p / 1e-2 - 1) < packing.provenance["pressure_tolerance"]
    # the area-weighted mean of the grains' Love-Weber stresses is the box stress
    sig = love_weber_stress(packing)
    area = np.pi * packing.radii**2
    box = abs(np.linalg.det(packing.cell))
    mean = np.einsum("g,gij->ij", area, sig) / box
    assert -0.5 * np.trace(mean) == pytest.approx(p, rel=1e-12)
    # torque balance: the antisymmetric part is small against the trace
    assert abs(mean[0, 1] - mean[1, 0]) < 1e-2 * abs(np.trace(mean))


def test_coordination_between_frictional_and_frictionless_isostatic(packing):
    # frictional disks: rigidity needs z >= 3 (rough limit); above 4 only if over-compressed,
    # and p = 1e-2 k_n adds only a few percent (O(sqrt(p)))
    z = packing.mean_coordination
    assert 3.0 <= z <= 4.3
    assert np.all(packing.coordination >= 2)
    assert packing.provenance["engine"] == "LAMMPS"
    assert packing.n_grains + packing.n_rattlers == 200


def test_constraints_defined_on_simulated_packing(packing):
    gc = grain_constraints(packing)
    assert np.all(np.isfinite(gc.q))
    assert np.abs(gc.q.sum(axis=0)).max() < 1e-9 * np.abs(gc.q).sum()  # periodic: sum q = 0


@pytest.mark.parametrize("kwargs, match", [
    ({"n_grains": 4}, "n_grains: must be >= 16"),
    ({"friction": -0.1}, r"friction: must be in \[0, 10000\]"),
    ({"pressure": 0.0}, r"pressure: must be in \(0, 0.1\]"),
    ({"pressure": -1e-3}, r"pressure: must be in \(0, 0.1\], got -0.001"),
    ({"dim": 4}, r"dim: must be in \[2, 3\], got 4"),
    ({"dim": 2.5}, r"dim: expected an integer in \[2, 3\]"),
    ({"seed": 1.5}, "seed: expected an integer"),
])
def test_bad_arguments_are_named_with_their_range(kwargs, match):
    from rgflow.errors import InputError

    args = {"n_grains": 64, "friction": 0.5, "pressure": 1e-2, **kwargs}
    with pytest.raises(InputError, match=match) as info:
        simulate(args.pop("n_grains"), args.pop("friction"), args.pop("pressure"), **args)
    assert "\n" not in str(info.value)  # one line, naming the argument and its range


_TWICE = """
import sys
import rgflow.packings as P
assert "lammps" not in sys.modules  # importing the package does not load the engine
first = P.simulate(32, friction=0.5, pressure=1e-2, seed=1)
import rgflow.packings.simulate  # noqa: F401  (the submodule, imported by name)
second = P.simulate(32, friction=0.5, pressure=1e-2, seed=1)
from rgflow.packings import simulate
third = simulate(32, friction=0.5, pressure=1e-2, seed=2)
print(first.n_grains == second.n_grains, third.provenance["seed"])
"""


def test_simulate_callable_twice_through_the_public_name():
    # issue 33: the lazy wrapper rgflow.packings.simulate was replaced by the submodule of the
    # same name on its first call, so the second raised "'module' object is not callable"
    out = subprocess.run([sys.executable, "-c", _TWICE], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["True", "2"]
    import rgflow.packings
    import rgflow.packings.simulate  # noqa: F401

    module = sys.modules["rgflow.packings.simulate"]
    assert callable(rgflow.packings.simulate)
    assert rgflow.packings.simulate is module.simulate


def test_decompression_ladder_balances_every_rung():
    # issue 33: compressed to 1e-2, then decompressed in rungs to 1e-3; every rung's packing
    # balanced to the tolerance, its pressure within 25 % of the rung, descending
    rungs = []
    pk = simulate(64, friction=0.5, pressure=1e-3, seed=4, rung_packings=rungs)
    ladder = [float(p) for p in pk.provenance["ladder"].split()]
    assert ladder[0] == pytest.approx(1e-2) and ladder[-1] == pytest.approx(1e-3)
    assert len(rungs) == len(ladder) - 1
    tol = pk.provenance["force_tolerance"]
    for rp, p_rung in zip(rungs, ladder, strict=False):
        assert rp.provenance["rung_pressure"] == pytest.approx(p_rung)
        assert abs(pressure(rp) / p_rung - 1) < 0.25
        assert force_balance(rp).worst < tol
    assert abs(pressure(pk) / 1e-3 - 1) < pk.provenance["pressure_tolerance"]
    assert force_balance(pk).worst < tol
    p_all = [pressure(rp) for rp in rungs] + [pressure(pk)]
    assert all(a > b for a, b in zip(p_all, p_all[1:], strict=False))
    # the cost of every stage is recorded (compression, then one entry per rung)
    assert len(pk.provenance["rung_steps"].split()) == len(ladder) + 1


def test_maxwell_bound_is_the_periodic_isostatic_count():
    from rgflow.packings.simulate import maxwell_bound

    # frictionless: N_c = d (N' - 1) + 1 contacts among N' grains, z = 2 N_c / N'
    for dim, grains in ((2, 100), (3, 500)):
        n_c = dim * (grains - 1) + 1
        assert maxwell_bound(dim, True, grains) == pytest.approx(2 * n_c / grains, abs=1e-12)
    # frictional: d N_c = d(d+1)/2 N' - d + 1 (translations fixed, one box dof)
    for dim, grains in ((2, 100), (3, 500)):
        n_c = (dim * (dim + 1) // 2 * grains - dim + 1) / dim
        assert maxwell_bound(dim, False, grains) == pytest.approx(2 * n_c / grains, abs=1e-12)


def test_accepted_packings_pass_the_maxwell_count():
    # protocol v5: a frictionless decompression to a low pressure is accepted only where the
    # load-bearing grains (fewer than d + 1 contacts removed) are at least isostatic, at
    # every rung
    from rgflow.packings.simulate import maxwell_bound, rigid_coordination

    rungs = []
    final = simulate(100, friction=0.0, pressure=10**-3.5, seed=2, rung_packings=rungs)
    for pk in [*rungs, final]:
        z, grains = rigid_coordination(pk, frictionless=True)
        assert grains >= 50
        assert z >= maxwell_bound(2, True, grains) - 1e-12
