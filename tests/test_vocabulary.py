"""One home per fact: the ensemble and schedule records, the seeds and the verdict words that
every module reads, checked against the modules that read them."""

from __future__ import annotations

import argparse
import ast
import importlib
import math
from pathlib import Path

import numpy as np
import pytest

from rgflow import ensembles as ens
from rgflow import moments
from rgflow import schedules as sch
from rgflow.errors import InputError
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


# ------------------------------------------------------------------ schedules and ensembles
def test_every_schedule_list_is_derived_from_the_records():
    from rgflow.cli import stability as cli_stability
    from rgflow.pool import step
    from rgflow.scan.spec import LIMITS
    from rgflow.stability.table import TABLE_SCHEDULES
    assert sch.SCHEDULES == tuple(sch.SCHEDULE_RECORDS) == step.SCHEDULES
    # symbolic does not import rgflow (symbolic.symmetries, the function, shadows the module)
    symmetries = importlib.import_module("symbolic.symmetries")
    assert symmetries.SCHEDULES == sch.SCHEDULES
    listed = tuple(s.name for s in sch.SCHEDULE_RECORDS.values() if s.listed)
    assert sch.LISTED_SCHEDULES == listed == TABLE_SCHEDULES
    assert LIMITS["schedules"] == ", ".join(listed)
    assert sch.DEFAULT_SCHEDULE in sch.LATTICE_SCHEDULES
    parser = argparse.ArgumentParser()
    cli_stability.add_parser(parser.add_subparsers())
    choices = {a.dest: a.choices for a in parser._subparsers._group_actions[0].choices[
        "stability"]._actions}
    assert tuple(choices["schedule"]) == listed
    assert tuple(choices["ensemble"]) == ens.STABILITY_ENSEMBLES


@pytest.mark.parametrize("name", sch.SCHEDULES)
@pytest.mark.parametrize("dim", [2, 3])
def test_schedule_records_draw_their_law(name, dim):
    record = sch.schedule(name)
    normal = 1 if record.needs_normal else None
    counter = [record.normal(dim, g, 7, normal) for g in range(1, 9)]
    assert [np.asarray(v).tolist() for v in counter] == [
        np.asarray(record.normal(dim, g, 7, normal)).tolist() for g in range(1, 9)]  # (seed, g)
    drawn = record.draw_normals(dim, 8, np.random.default_rng(3), normal)
    for normals in (counter, drawn):
        if record.axis_aligned:
            assert all(isinstance(v, int) and 0 <= v < dim for v in normals)
        else:
            assert all(np.shape(v) == (dim,) and abs(np.linalg.norm(v) - 1) < 1e-12
                       for v in normals)
    if not record.random:
        assert [np.asarray(v).tolist() for v in drawn] == [
            np.asarray(v).tolist() for v in counter]
    else:
        assert len({str(np.asarray(v).tolist()) for v in counter}) > 1
    with pytest.raises(InputError, match="generation"):
        record.normal(dim, 0, 7, normal)
    if record.needs_normal:
        with pytest.raises(InputError, match="normal"):
            sch.check_schedule(name, dim, "pool", None)
    if not record.lattice:
        with pytest.raises(InputError, match="lattice mode"):
            sch.check_schedule(name, dim, "lattice", normal)


def test_every_ensemble_list_is_derived_from_the_records():
    from rgflow.cli.response import FIELD_ENSEMBLES
    from rgflow.homogenize.batch import BATCH_ENSEMBLES
    from rgflow.scan.spec import SCAN_ENSEMBLES
    from rgflow.stability.growth import INVARIANT_SETS, KICK_PARAMETERS

    records = ens.ENSEMBLE_RECORDS
    assert ens.ENSEMBLES == tuple(records)
    assert ens.DESCRIPTIONS == {n: e.description for n, e in records.items()}
    assert all(ens.DESCRIPTIONS.values())
    assert ens.DRAWN_ENSEMBLES == tuple(n for n, e in records.items() if e.drawn)
    assert SCAN_ENSEMBLES == BATCH_ENSEMBLES == ens.DRAWN_ENSEMBLES
    assert ens.LEAF_LAWS == tuple(n for n, e in records.items() if e.leaf) == FIELD_ENSEMBLES
    assert tuple(KICK_PARAMETERS) == ens.STABILITY_ENSEMBLES == tuple(INVARIANT_SETS)
    for name in ens.STABILITY_ENSEMBLES:
        assert set(KICK_PARAMETERS[name].values()) <= set(records[name].parameters)
        assert INVARIANT_SETS[name] == records[name].fixed_point_class != "none"


def _name_literals(names, least):
    """(file, line) of every tuple / list / set literal in rgflow with >= least of ``names``."""
    root = Path(__file__).resolve().parents[1] / "rgflow"
    found = []
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
                words = [e.value for e in node.elts if isinstance(e, ast.Constant)]
                if sum(w in names for w in words) >= least:
                    found.append(f"{path.relative_to(root)}:{node.lineno}")
    return found


def test_no_module_keeps_its_own_list_of_schedules_or_ensembles():
    """Lists of names live in rgflow.schedules and rgflow.ensembles (the records) only."""
    assert _name_literals(set(sch.SCHEDULES), 2) == []
    assert _name_literals(set(ens.ENSEMBLES), 3) == []


def test_the_direct_solve_methods_are_solver_classes_on_one_base():
    from rgflow.homogenize import solve, solvers

    assert solve.METHODS == ("auto", *solvers.SOLVERS)
    for name, solver in solvers.SOLVERS.items():
        assert isinstance(solver, solvers.Solver) and solver.name == name and solver.label
    with pytest.raises(InputError, match=r"'airy' \(the Airy stress function\) exists in d = 2"):
        solvers.SOLVERS["airy"].check(3)
    field = ens.draw_field(2, "gaussian", (4, 4), 1)
    direct = solve.homogenize(field, method="staggered")
    dim, shape, rows = solve.field_rows(field)
    by_class = solvers.StaggeredSolver().solve(rows, shape, "owned", solve.RANK_TOL,
                                               solve.NULL_TOL, solve.EXTRA_BORDERS)
    np.testing.assert_array_equal(by_class.projector, direct.projector)
