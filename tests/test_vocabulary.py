"""One home per fact: the ensemble records, the seeds and the verdict words that every module
reads, checked against the modules that read them."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from rgflow import ensembles as ens
from rgflow import moments
from rgflow.homogenize.batch import replica_seeds, scan_point_parameters
from rgflow.scan.spec import GridPoint, Task
from rgflow.seeds import derive_seed, run_identity


@pytest.mark.parametrize("name", ens.ENSEMBLES)
def test_every_ensemble_has_a_record_that_the_scan_and_moments_read(name):
    record = ens.ensemble(name)
    assert record.parameters is ens.PARAMETERS[name]
    if record.offset_parameter is not None:
        assert record.offset_parameter in record.parameters
    assert moments.class_of_ensemble(name) == record.near_base_point
    if name in ens.DRAWN_ENSEMBLES:
        mode = "lattice" if record.lattice_only else "pool"
        point = GridPoint(2, name, 0.01, 0.3, 256, "alternating", mode)
        assert point.fixed_point_class == record.fixed_point_class
        params = point.ensemble_params()
        if record.offset_parameter is not None:
            assert params[record.offset_parameter] == 0.3
            assert scan_point_parameters(name, params)[1] == 0.3
        else:
            assert set(params) <= {"eps"}


def test_the_records_distinguish_fixed_and_disordered_axes():
    assert ens.ensemble("near_fpa").near_base_point == "fpa"
    random_axes = ens.ensemble("fpa_random_axes")
    assert random_axes.fixed_point_class == "fpa" and random_axes.near_base_point is None
    assert random_axes.predicted_contraction(2, 0.0) == 1.0  # Cauchy axis law: no contraction
    assert math.isnan(random_axes.predicted_contraction(3, 0.0))
    assert ens.ensemble("near_pressureless").predicted_contraction(3, 0.1) == pytest.approx(
        1 / math.sqrt(2)
    )
    assert ens.ensemble("near_fpa").predicted_drift(0.0) == pytest.approx(math.log(2) / -2)
    assert ens.ensemble("near_fpa").predicted_drift(0.01) == 0.0
    with pytest.raises(ValueError, match="ensemble: unknown name 'nope'"):
        ens.ensemble("nope")


def test_scan_and_direct_solve_derive_the_same_seeds_from_one_function():
    point = GridPoint(2, "near_fpa", 0.05, 0.0, 16**2, "alternating", "lattice")
    assert point.key() == run_identity(2, "near_fpa", 0.05, 0.0, 256, "alternating", "lattice")
    tasks = [Task(point, 0, r, 0, 7) for r in range(3)]
    assert [t.seed for t in tasks] == [derive_seed(7, point.key(), 0, r) for r in range(3)]
    params = ens.check_parameters("near_fpa", {"eps": 0.05})
    assert replica_seeds(2, "near_fpa", 16, 7, 3, params) == [t.seed for t in tasks]
    assert len({t.seed for t in tasks}) == 3 and all(0 <= t.seed < 2**63 for t in tasks)
    # the value of the convention itself, so that a change of it cannot pass unnoticed
    assert derive_seed(0, "x") == int.from_bytes(
        __import__("hashlib").sha256(b"0|x").digest()[:8], "little"
    ) >> 1


#: Modules removed by the layout step; no source, test, benchmark or document may name them.
REMOVED_MODULES = ("rgflow" + ".schema", "rgflow" + ".homogenize_batch")


def test_no_file_names_a_removed_module():
    root = Path(__file__).resolve().parents[1]
    files = [path for folder in ("rgflow", "symbolic", "tests", "benchmarks", "studies", "docs")
             for path in (root / folder).rglob("*")
             if path.suffix in {".py", ".md", ".rst", ".txt"} and "out" not in path.parts]
    files += [root / "README.md", root / "Makefile"]
    stale = [f"{path.relative_to(root)}: {name}" for path in files
             for name in REMOVED_MODULES if name in path.read_text(errors="replace")]
    assert not stale
