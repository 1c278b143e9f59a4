"""Initial ensembles of block constraints, with parameters named in physics terms.

Every ensemble returns canonical Mandel rows ``(N, c, m)``; member ``i`` depends on
(seed, i) only.  Amplitudes are in units of the unit-norm base constraint.

==================  =====================================================================
name                members
==================  =====================================================================
near_pressureless   ``q* + offset D + eps G``: ``q*`` has the identity as its first row
                    (d = 3: plus two fixed traceless rows), ``D`` a fixed traceless unit
                    direction added to that row (a mean displacement off the pressureless
                    set), ``G`` GOE noise on every row.
near_fpa            ``R(angle) q_FPA R(angle)^T + isotropic I/sqrt(d) + eps G``: one fixed
                    principal-axis orientation (d = 3: rotation by ``angle`` about z of a
                    fixed generic FPA constraint; isotropic part on the first row).
fpa_random_axes     ``R_i q_FPA R_i^T + (isotropic + eps xi_i) I/sqrt(d)`` with ``R_i``
                    uniformly random (Haar) rotations: isotropically random principal axes.
gaussian            every Mandel component i.i.d. standard normal (rotation invariant).
staggered           lattice field ``(-1)^parity (q_base + eps delta)`` with neighbour
                    perturbations anticorrelated (correlation ``-anticorrelation``).
from_array          a user-supplied population of full ``p`` tensors.
==================  =====================================================================
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np

from rgflow import representation as rep
from rgflow.errors import InputError
from rgflow.kernels import ensembles as _ens
from rgflow.kernels import tree as _tree
from rgflow.kernels.convert import PAIRS2, PAIRS3
from rgflow.kernels.rng import PURPOSE_ENSEMBLE, generation_key

STAGGERED_BASES: Final = ("fpa", "pressureless")


#: Contraction of the chart spread per join near a fixed point: the join averages two
#: independent chart coordinates, which halves their variance.
LINEAR_CONTRACTION: Final = 1.0 / math.sqrt(2.0)


@dataclass(frozen=True)
class Ensemble:
    """What the rest of rgflow needs to know about an initial ensemble, in one place.

    Attributes
    ----------
    name : str
        The ensemble's name (a key of :data:`PARAMETERS`).
    fixed_point_class : {"pressureless", "fpa", "none"}
        The invariant set its members start near and are tested against ("none": no set).
    offset_parameter : str or None
        The parameter that displaces the mean off that set (None: there is none).
    axes : {"fixed", "disordered", "unknown"}
        Whether the members share one principal-axis frame (a narrow, single-frame
        perturbation of one base point) or have disordered axes, random per member
        ("unknown": a user's population).
    lattice_only : bool
        A field of the lattice mode (no pool-mode meaning).
    description : str
        What the ensemble is, in a few words (help texts and legends).
    parameters : mapping
        Allowed parameters: name -> (default, low, high) for numbers.
    leaf : callable or None
        ``leaf(dim, values) -> (law, base, eps, isotropic, noise_mask)``: the compiled law of
        an ensemble of independent members (the tree route's leaves, :func:`leaf_law`); None
        for the others.
    kicks : mapping or None
        The stability analysis' kicked parameter per observable (``distance``, ``width``,
        ``offset``; :mod:`rgflow.stability`); None: not analysed there.
    drawn : bool
        Drawn from its parameters (False: a user's population).
    """

    name: str
    fixed_point_class: str
    offset_parameter: str | None
    axes: str
    lattice_only: bool = False
    description: str = ""
    parameters: Mapping[str, tuple[Any, Any, Any]] = field(default_factory=dict)
    leaf: Callable[[int, Mapping[str, Any]], tuple] | None = None
    kicks: Mapping[str, str] | None = None
    drawn: bool = True

    @property
    def near_base_point(self) -> str | None:
        """The class of the one base point the members perturb (the centred-chart moments and
        their recursion apply), or None (disordered axes, or no invariant set)."""
        if self.axes == "fixed" and self.fixed_point_class != "none":
            return self.fixed_point_class
        return None

    def predicted_contraction(self, dim: int, eps: float) -> float:
        """Analytic contraction of the chart spread per generation, where the theory gives
        one (NaN elsewhere).

        Near a fixed point the join averages two independent chart coordinates: 1/sqrt2 per
        generation (``symbolic.stability``'s linear recursion halves the covariance).  For
        ``fpa_random_axes`` in d = 2 the chart coordinate is ``tan 2 theta``, a standard
        Cauchy variable whose law is stable under averaging: contraction 1.
        """
        if self.near_base_point is not None:
            return LINEAR_CONTRACTION
        if self.name == "fpa_random_axes" and dim == 2 and eps == 0.0:
            return 1.0
        return math.nan

    def predicted_drift(self, offset: float) -> float:
        """Linear-theory slope of log distance to the invariant set per generation (NaN where
        none).

        Near a fixed point the members' distance to the set is the fluctuation spread plus
        the mean offset: a centred ensemble approaches the set like the spread,
        ``log(1/sqrt2) = -0.347`` per generation (until the second-order drift, O(eps^2), is
        reached); a mean offset is conserved by the exact recursion, so an offset ensemble
        with small fluctuations has slope 0 (neutral).
        """
        if self.near_base_point is None:
            return math.nan
        return 0.0 if offset else math.log(LINEAR_CONTRACTION)


def _leaf_near_pressureless(dim: int, values: Mapping[str, Any]) -> tuple:
    c = rep.n_constraints(dim)
    base = pressureless_base(dim).copy()
    base[0] += values["offset"] * pressureless_offset_direction(dim)
    return _tree.LAW_BASE_PLUS_NOISE, base, float(values["eps"]), 0.0, np.ones(c, dtype=np.bool_)


def _leaf_near_fpa(dim: int, values: Mapping[str, Any]) -> tuple:
    c = rep.n_constraints(dim)
    pairs = PAIRS2 if dim == 2 else PAIRS3
    rotated = np.empty((1, c, rep.n_components(dim)))
    key = np.uint64(0)  # a fixed angle draws nothing
    _ens.draw_rotated_base(fpa_base(dim), pairs, key, values["angle"], False, rotated)
    base = rotated[0].copy()
    base[0] += values["isotropic"] * rep.isotropic_unit(dim)
    return _tree.LAW_BASE_PLUS_NOISE, base, float(values["eps"]), 0.0, np.ones(c, dtype=np.bool_)


def _leaf_fpa_random_axes(dim: int, values: Mapping[str, Any]) -> tuple:
    return (_tree.LAW_ROTATED_ISOTROPIC, np.ascontiguousarray(fpa_base(dim)),
            float(values["eps"]), float(values["isotropic"]),
            np.ones(rep.n_constraints(dim), dtype=np.bool_))  # fmt: skip


def _leaf_gaussian(dim: int, values: Mapping[str, Any]) -> tuple:
    c = rep.n_constraints(dim)
    return (_tree.LAW_GAUSSIAN, np.zeros((c, rep.n_components(dim))), 1.0, 0.0,
            np.ones(c, dtype=np.bool_))  # fmt: skip


#: Every initial ensemble's record: adding an ensemble is one record here (its draw: a leaf
#: law of the compiled kernels, or a case of :func:`draw_raw`) plus its tests.
ENSEMBLE_RECORDS: Final[Mapping[str, Ensemble]] = {
    e.name: e
    for e in (
        Ensemble("near_pressureless", "pressureless", "offset", "fixed",
                 description="near the pressureless point",
                 parameters={"eps": (0.01, 0.0, 1.0), "offset": (0.0, -1.0, 1.0)},
                 leaf=_leaf_near_pressureless,
                 kicks={"distance": "eps", "width": "eps", "offset": "offset"}),
        Ensemble("near_fpa", "fpa", "isotropic", "fixed",
                 description="near one FPA constraint, fixed principal axes",
                 parameters={"eps": (0.01, 0.0, 1.0), "isotropic": (0.0, -1.0, 1.0),
                             "angle": (0.0, -2 * math.pi, 2 * math.pi)},
                 leaf=_leaf_near_fpa,
                 kicks={"distance": "eps", "width": "eps", "offset": "angle"}),
        Ensemble("fpa_random_axes", "fpa", "isotropic", "disordered",
                 description="FPA constraints with random principal axes",
                 parameters={"isotropic": (0.0, -1.0, 1.0), "eps": (0.0, 0.0, 1.0)},
                 leaf=_leaf_fpa_random_axes,
                 kicks={"distance": "eps", "width": "eps", "offset": "isotropic"}),
        Ensemble("gaussian", "none", None, "disordered",
                 description="every component i.i.d. normal, no invariant set",
                 leaf=_leaf_gaussian),
        Ensemble("staggered", "none", None, "fixed", lattice_only=True,
                 description="a lattice field of alternating sign, lattice mode only",
                 parameters={"eps": (0.1, 0.0, 1.0), "anticorrelation": (1.0, 0.0, 1.0),
                             "base": ("fpa", None, None)}),
        Ensemble("from_array", "none", None, "unknown", drawn=False,
                 description="a user's population of p tensors",
                 parameters={"population": (None, None, None)}),
    )
}  # fmt: skip
#: Every ensemble name (the lists below are derived from the records, never kept by hand).
ENSEMBLES: Final = tuple(ENSEMBLE_RECORDS)
#: What each ensemble is, in a few words (for help texts and legends).
DESCRIPTIONS: Final[Mapping[str, str]] = {n: e.description for n, e in ENSEMBLE_RECORDS.items()}
#: Allowed parameters of each ensemble: name -> (default, low, high) for numbers.
PARAMETERS: Final[Mapping[str, Mapping[str, tuple[Any, Any, Any]]]] = {
    n: e.parameters for n, e in ENSEMBLE_RECORDS.items()
}
#: Ensembles drawn from their parameters (all but a user's population).
DRAWN_ENSEMBLES: Final = tuple(n for n, e in ENSEMBLE_RECORDS.items() if e.drawn)
#: Ensembles whose members are independent draws of one law (the tree route's leaves).
LEAF_LAWS: Final = tuple(n for n, e in ENSEMBLE_RECORDS.items() if e.leaf is not None)
#: Drawn pool ensembles near an invariant set (the default scan's).
SET_ENSEMBLES: Final = tuple(
    n for n, e in ENSEMBLE_RECORDS.items()
    if e.drawn and not e.lattice_only and e.fixed_point_class != "none"
)
#: Ensembles of the stability analysis (:mod:`rgflow.stability`): those with kicks.
STABILITY_ENSEMBLES: Final = tuple(n for n, e in ENSEMBLE_RECORDS.items() if e.kicks)


def ensemble(name: str) -> Ensemble:
    """The record of ensemble ``name`` (:class:`~rgflow.errors.InputError` if unknown)."""
    if name not in ENSEMBLE_RECORDS:
        raise InputError(f"ensemble: unknown name {name!r}; allowed: {', '.join(ENSEMBLES)}")
    return ENSEMBLE_RECORDS[name]

_S2 = 1.0 / math.sqrt(2.0)
_S6 = 1.0 / math.sqrt(6.0)


def _generic_rotation3() -> np.ndarray:
    """A fixed rotation (Euler z-y-z angles 0.3, 0.9, 1.7) that makes the d = 3 base
    constraints non-degenerate for every axis normal."""

    def rz(a: float) -> np.ndarray:
        return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])

    def ry(a: float) -> np.ndarray:
        return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])

    return rz(0.3) @ ry(0.9) @ rz(1.7)


def fpa_base(dim: int) -> np.ndarray:
    """Canonical Mandel rows of the base FPA constraint (every row traceless)."""
    if dim == 2:
        return np.array([[_S2, -_S2, 0.0]])
    simple = np.array(
        [[_S2, -_S2, 0, 0, 0, 0], [_S6, _S6, -2 * _S6, 0, 0, 0], [0, 0, 0, 0, 0, 1.0]]
    )
    rot = rep.mandel_rotation(_generic_rotation3())
    return rep.canonical_rows(simple @ rot.T)


def pressureless_base(dim: int) -> np.ndarray:
    """Canonical Mandel rows of the base pressureless constraint (identity in the row space)."""
    if dim == 2:
        return np.array([[_S2, _S2, 0.0]])
    rows = np.empty((3, 6))
    rows[0] = rep.isotropic_unit(3)
    rows[1:] = fpa_base(3)[:2]
    return rep.canonical_rows(rows)


def pressureless_offset_direction(dim: int) -> np.ndarray:
    """Unit traceless Mandel direction that moves the identity row off the pressureless set
    (orthogonal to the base's other rows)."""
    return fpa_base(dim)[0] if dim == 2 else fpa_base(3)[2]


def check_parameters(ensemble: str, params: Mapping[str, Any]) -> dict[str, Any]:
    """Validate ensemble parameters; return them with defaults filled in.

    Raises ``ValueError`` naming the parameter and its allowed range.
    """
    if ensemble not in PARAMETERS:
        raise InputError(f"ensemble: unknown name {ensemble!r}; allowed: {', '.join(ENSEMBLES)}")
    spec = PARAMETERS[ensemble]
    unknown = sorted(set(params) - set(spec))
    if unknown:
        allowed = ", ".join(spec) or "none"
        raise InputError(
            f"{unknown[0]}: not a parameter of ensemble {ensemble!r} (allowed: {allowed})"
        )
    out: dict[str, Any] = {}
    for name, (default, low, high) in spec.items():
        value = params.get(name, default)
        if name == "population":
            out[name] = value
            continue
        if name == "base":
            if value not in STAGGERED_BASES:
                raise InputError(f"base: expected one of {STAGGERED_BASES}, got {value!r}")
            out[name] = value
            continue
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise InputError(
                f"{name}: expected a number in [{low}, {high}], got {value!r}"
            ) from None
        if not (math.isfinite(number) and low <= number <= high):
            raise InputError(
                f"{name}: must lie in [{low:g}, {high:g}] for ensemble {ensemble!r}, got {value!r}"
            )
        out[name] = number
    return out


def draw_ensemble(
    dim: int,
    ensemble: str,
    n: int,
    seed: int,
    grid_shape: tuple[int, ...] | None = None,
    **params: Any,
) -> np.ndarray:
    """Draw an initial ensemble as canonical Mandel rows ``(n, c, m)``.

    Parameters
    ----------
    dim : {2, 3}
    ensemble : str
        One of :data:`ENSEMBLES`.
    n : int
        Number of members.
    seed : int
        Member ``i`` depends on ``(seed, i)`` only.
    grid_shape : tuple of int, optional
        Lattice shape (cells in C order); required by ``staggered``.
    **params
        Ensemble parameters (see :data:`PARAMETERS`).
    """
    values = check_parameters(ensemble, params)
    key = generation_key(seed, PURPOSE_ENSEMBLE, 0)
    raw = draw_raw(dim, ensemble, n, key, values, grid_shape)
    return rep.canonical_rows(raw, f"ensemble {ensemble!r}", copy=False)  # raw is ours


def draw_raw(
    dim: int,
    ensemble: str,
    n: int,
    key: np.uint64,
    values: Mapping[str, Any],
    grid_shape: tuple[int, ...] | None = None,
) -> np.ndarray:
    """Raw (not yet canonical) Mandel rows ``(n, c, m)`` of members ``0 .. n-1`` under the
    stream ``key``, with checked parameters ``values`` (:func:`check_parameters`): the batch
    draw behind :func:`draw_ensemble`, and behind each member of the tree route
    (``rgflow.tree``, one key per member)."""
    c, m = rep.n_constraints(dim), rep.n_components(dim)
    pairs = PAIRS2 if dim == 2 else PAIRS3
    raw = np.empty((n, c, m))
    if ensemble in LEAF_LAWS:
        law, base, eps, isotropic, mask = leaf_law(dim, ensemble, values)
        if law == _tree.LAW_BASE_PLUS_NOISE:
            _ens.draw_base_plus_noise(base, eps, key, mask, raw)
        elif law == _tree.LAW_ROTATED_ISOTROPIC:
            _ens.draw_rotated_base(base, pairs, key, 0.0, True, raw)
            _ens.add_isotropic_part(raw, isotropic, eps, key, 0)
        else:
            _ens.draw_gaussian(key, raw)
    elif ensemble == "staggered":
        if grid_shape is None:
            raise InputError("ensemble: 'staggered' is a lattice-mode field (use mode='lattice')")
        base = fpa_base(dim) if values["base"] == "fpa" else pressureless_base(dim)
        _ens.draw_staggered(
            base,
            values["eps"],
            values["anticorrelation"],
            key,
            np.asarray(grid_shape, dtype=np.int64),
            raw,
        )
    else:
        raise InputError("ensemble: 'from_array' populations are given, not drawn")
    return raw


def leaf_law(
    dim: int, ensemble: str, values: Mapping[str, Any]
) -> tuple[int, np.ndarray, float, float, np.ndarray]:
    """The compiled leaf law of an i.i.d. ensemble: ``(law, base, eps, isotropic,
    noise_mask)`` for ``rgflow.kernels.tree`` (``law`` one of its ``LAW_*``)."""
    record = ENSEMBLE_RECORDS.get(ensemble)
    if record is None or record.leaf is None:
        raise InputError(f"ensemble: {ensemble!r} is not a law of independent members; "
                         f"allowed: {', '.join(LEAF_LAWS)}")  # fmt: skip
    return record.leaf(dim, values)


def draw_field(
    dim: int, ensemble: str, shape: tuple[int, ...], seed: int, **params: Any
) -> np.ndarray:
    """Draw a lattice field of full constraints ``p``, shape ``shape + (dim,) * 4``.

    Cell ``(i_0, i_1, ...)`` is member ``ravel_multi_index(i, shape)`` (C order) of
    :func:`draw_ensemble` with ``grid_shape=shape``, so a field is the lattice mode's
    population of the same seed, laid out on its grid.

    Parameters
    ----------
    dim : {2, 3}
    ensemble : str
        One of :data:`ENSEMBLES` except ``from_array``.
    shape : tuple of int
        Cells along each axis; ``len(shape)`` is the number of lattice axes (a d = 2
        response field has ``(L, H)``).
    seed : int
    **params
        Ensemble parameters (see :data:`PARAMETERS`).
    """
    shape = tuple(int(n) for n in shape)
    if not shape or any(n < 1 for n in shape):
        raise InputError(f"shape: expected positive cell counts, got {shape!r}")
    rows = draw_ensemble(dim, ensemble, math.prod(shape), seed, grid_shape=shape, **params)
    return rep.rows_to_p(rows).reshape(shape + (dim,) * 4)


def rows_from_population(
    population: Any, dim: int, n: int | None = None, grid_shape: tuple[int, ...] | None = None
) -> np.ndarray:
    """Canonical rows from a user-supplied population of full ``p`` tensors.

    ``population`` has shape ``(N, d, d, d, d)`` (pool) or ``grid_shape + (d, d, d, d)``
    (lattice).  Raises ``ValueError`` naming ``population`` on a wrong shape, dimension,
    size or non-finite entries.
    """
    if population is None:
        raise InputError("population: required for ensemble 'from_array' (an array of p)")
    arr = rep.validate_p(population, "population")
    if rep.dimension_of_p(arr, "population") != dim:
        raise InputError(f"population: has d = {arr.shape[-1]}, but dim = {dim}")
    lead = arr.shape[:-4]
    if grid_shape is not None:
        if tuple(lead) != tuple(grid_shape):
            raise InputError(
                f"population: lattice mode needs shape {tuple(grid_shape)} + "
                f"(d, d, d, d), got {arr.shape}"
            )
    elif len(lead) != 1:
        raise InputError(f"population: pool mode needs shape (N, d, d, d, d), got {arr.shape}")
    elif n is not None and lead[0] != n:
        raise InputError(f"population: has {lead[0]} members but n = {n}")
    flat = arr.reshape((-1,) + arr.shape[-4:])
    return rep.canonical_rows(rep.p_to_rows(flat), "population")
