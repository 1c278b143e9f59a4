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

#: Attempts at the fixture's packing.  LAMMPS runs of the same input are not reproducible here
#: (steps 64400 or 66400, and about 1 run in 7 stops with "Non-numeric atom coords -
#: simulation unstable", with OMP_NUM_THREADS=1 and PYTHONHASHSEED fixed alike): a known defect,
#: stated in simulate's docstring and open in the issue.  The tests below check the properties
#: of a packing the protocol completed; three attempts make a spurious CI failure rare (~0.3 %).
ATTEMPTS = 3


@pytest.fixture(scope="module")
def packing():
    for attempt in range(ATTEMPTS):
        try:
            return simulate(200, friction=0.5, pressure=1e-2, seed=3, force_tolerance=1e-2)
        except Exception as exc:  # the engine's instability comes as a plain Exception
            if "simulation unstable" not in str(exc) or attempt == ATTEMPTS - 1:
                raise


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
