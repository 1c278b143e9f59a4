"""Joining schedules: the law of the normal of each generation's joins, defined once.

A schedule is a :class:`Schedule` record in :data:`SCHEDULE_RECORDS`; every list of schedule
names in rgflow (the pool's, the tree's, the scan's, the stability table's, the command line's)
is derived from these records, and ``symbolic.symmetries`` (which does not import rgflow)
is checked against them by ``tests/test_vocabulary.py``.

Two random sources draw the normals, both defined here:

* :meth:`Schedule.normal`: generation ``g`` (1-based) of a run, counter-based on the run's
  seed (``rgflow.kernels.rng``, purpose ``PURPOSE_SCHEDULE``): the pool, the tree route, the
  scan and the grains' local iteration, so that a generation's normal is a function of
  (seed, generation) only;
* :meth:`Schedule.draw_normals`: ``count`` normals from a numpy generator, for the single-step
  fresh-parent estimate (:func:`rgflow.stability.fresh_parent_rate`), which draws its pairs
  from the same generator.

Adding a schedule: one record below (its two laws, whether its normals are lattice axes,
which modes and lists it belongs to, its law's symmetry in words) plus its case in
``symbolic.symmetries`` (the exact symmetry group) and tests (``tests/test_vocabulary.py``
checks that every list agrees with the records).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from rgflow.errors import InputError
from rgflow.kernels import rng as _rng

Normal = int | np.ndarray


def _alternating(dim: int, generation: int, seed: int, normal: int | None) -> Normal:
    return (generation - 1) % dim


def _fixed(dim: int, generation: int, seed: int, normal: int | None) -> Normal:
    return int(normal)  # type: ignore[arg-type]


def _random_axis(dim: int, generation: int, seed: int, normal: int | None) -> Normal:
    u = _rng.uniforms(seed, _rng.PURPOSE_SCHEDULE, generation, 1, 0)[0]
    return min(int(u * dim), dim - 1)


def _random_direction(dim: int, generation: int, seed: int, normal: int | None) -> Normal:
    # uniform direction on the circle / sphere from normalised Gaussians
    vec = _rng.normals(seed, _rng.PURPOSE_SCHEDULE, generation, 1, dim)[0]
    return vec / np.linalg.norm(vec)


def _draw_alternating(dim: int, count: int, rng: np.random.Generator, normal: int | None
                      ) -> list[Any]:
    return [k % dim for k in range(count)]


def _draw_fixed(dim: int, count: int, rng: np.random.Generator, normal: int | None
                ) -> list[Any]:
    return [int(normal)] * count  # type: ignore[arg-type]


def _draw_random_axis(dim: int, count: int, rng: np.random.Generator, normal: int | None
                      ) -> list[Any]:
    return [int(a) for a in rng.integers(0, dim, count)]


def _draw_random_direction(dim: int, count: int, rng: np.random.Generator, normal: int | None
                           ) -> list[Any]:
    vecs = rng.standard_normal((count, dim))
    return list(vecs / np.linalg.norm(vecs, axis=1, keepdims=True))


@dataclass(frozen=True)
class Schedule:
    """What rgflow needs to know about a joining schedule, in one place.

    Attributes
    ----------
    name : str
    description : str
        The law of the normals, in a reader's words (help texts).
    axis_aligned : bool
        Every normal is a lattice axis (an index); else unit vectors.
    random : bool
        The normals are drawn (from the run's seed); else a function of the generation.
    needs_normal : bool
        The run gives the one normal (an axis index, ``normal=``).
    lattice : bool
        Allowed in lattice mode (which halves the grid along x, y(, z) in turn).
    listed : bool
        Offered by the scan, the stability table and the command line (``fixed`` is not: it
        needs its axis, a parameter those grids do not have).
    law_symmetry : str
        The lab maps under which the law of the normals is invariant (the schedule's
        equivariance; the exact pointwise group is :meth:`symmetries`).
    """

    name: str
    description: str
    axis_aligned: bool
    random: bool
    needs_normal: bool
    lattice: bool
    listed: bool
    law_symmetry: str
    _normal: Callable[[int, int, int, int | None], Normal]
    _draw: Callable[[int, int, np.random.Generator, int | None], list[Any]]

    def normal(self, dim: int, generation: int, seed: int, normal: int | None = None) -> Normal:
        """Joining normal of ``generation`` (1-based) of a run of ``seed``: an axis index or a
        unit vector (counter-based: a function of (seed, generation) only)."""
        if generation < 1:
            raise InputError(f"generation: must be >= 1, got {generation}")
        return self._normal(dim, generation, seed, normal)

    def draw_normals(self, dim: int, count: int, rng: np.random.Generator,
                     normal: int | None = None) -> list[Any]:
        """``count`` normals of the schedule's law drawn from ``rng`` (the fresh-parent
        estimate's stream; ``alternating`` starts at axis 0)."""
        if self.needs_normal and normal is None:
            raise InputError(f"normal: schedule {self.name!r} needs an axis index 0..{dim - 1}")
        return self._draw(dim, count, rng, normal)

    def symmetries(self, dim: int, normal: int = 0) -> dict[str, object]:
        """The exact symmetry group of the schedule's joins
        (:func:`symbolic.symmetries.schedule_symmetries`; loads sympy)."""
        from symbolic.symmetries import schedule_symmetries  # noqa: PLC0415 (sympy: slow)

        return schedule_symmetries(dim, self.name, normal)


#: Every joining schedule's record, in the order of the lists derived from them.
SCHEDULE_RECORDS: Final[Mapping[str, Schedule]] = {
    s.name: s
    for s in (
        Schedule("alternating", "x, y(, z) in turn", True, False, False, True, True,
                 "lab sign flips of axes; cyclic axis permutations (cycle phase shift)",
                 _alternating, _draw_alternating),
        Schedule("fixed", "one given axis every generation", True, False, True, False, False,
                 "lab maps keeping the given axis", _fixed, _draw_fixed),
        Schedule("random_axis", "a random lattice axis per generation", True, True, False,
                 False, True, "every lab signed axis permutation", _random_axis,
                 _draw_random_axis),
        Schedule("random_direction", "a random unit normal per generation", False, True,
                 False, False, True, "every lab rotation and reflection (O(d))",
                 _random_direction, _draw_random_direction),
    )
}  # fmt: skip
#: Every schedule name.
SCHEDULES: Final = tuple(SCHEDULE_RECORDS)
#: The schedule of a run that names none (scan labels omit it).
DEFAULT_SCHEDULE: Final = "alternating"
#: The schedules of the scan, the stability table and the command line.
LISTED_SCHEDULES: Final = tuple(s.name for s in SCHEDULE_RECORDS.values() if s.listed)
#: The schedules of the lattice mode.
LATTICE_SCHEDULES: Final = tuple(s.name for s in SCHEDULE_RECORDS.values() if s.lattice)


def schedule(name: str) -> Schedule:
    """The record of schedule ``name`` (:class:`~rgflow.errors.InputError` if unknown)."""
    if name not in SCHEDULE_RECORDS:
        raise InputError(f"schedule: unknown {name!r}; allowed: {', '.join(SCHEDULES)}")
    return SCHEDULE_RECORDS[name]


def check_schedule(name: str, dim: int, mode: str, normal: int | None = None) -> Schedule:
    """Validate a joining schedule for a run (InputError naming the parameter); its record."""
    record = schedule(name)
    if mode == "lattice" and not record.lattice:
        raise InputError(
            "schedule: lattice mode halves the grid along x, y(, z) in turn and "
            f"needs schedule={' or '.join(repr(s) for s in LATTICE_SCHEDULES)}"
        )
    if record.needs_normal:
        if normal is None or isinstance(normal, bool) or not isinstance(normal, (int, np.integer)):
            raise InputError(f"normal: schedule {name!r} needs an axis index 0..{dim - 1}")
        if not 0 <= int(normal) < dim:
            raise InputError(f"normal: axis index must be in 0..{dim - 1}, got {normal}")
    return record


def check_listed(name: str, what: str = "schedules") -> Schedule:
    """A schedule of :data:`LISTED_SCHEDULES` (InputError naming ``what`` otherwise)."""
    if name not in LISTED_SCHEDULES:
        raise InputError(f"{what}: each must be one of {', '.join(LISTED_SCHEDULES)}, "
                         f"got {name!r}")  # fmt: skip
    return SCHEDULE_RECORDS[name]
