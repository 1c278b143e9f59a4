"""Marginal-rigidity counting on a packing (paper, "Marginally Rigid State").

A packing is marginally rigid (isostatic) when the degrees of freedom of its grains equal the
number of constraints imposed by its contacts, so that force and torque balance alone fix all
contact forces.  With ``f`` degrees of freedom per grain and ``g`` constraints per contact, and
every contact shared by two grains, ``f G = g C = g z G / 2`` gives ``z_c = 2 f / g``.
"""

from __future__ import annotations

from dataclasses import dataclass

from rgflow.errors import InputError
from rgflow.grains.packing import Packing

#: Degrees of freedom per grain in two dimensions (two translations, one rotation).
DOF_PER_GRAIN_2D = 3
#: Constraints per rough (non-sliding) contact in 2D: normal and tangential force.
CONSTRAINTS_PER_ROUGH_CONTACT_2D = 2
#: Constraints per smooth (frictionless) contact: the normal force only.
CONSTRAINTS_PER_SMOOTH_CONTACT = 1


def critical_coordination(dof_per_grain: int, constraints_per_contact: int) -> float:
    """Isostatic coordination number ``z_c = 2 f / g``.

    Parameters
    ----------
    dof_per_grain : int
        ``f``: 3 for a 2D grain, 6 for a 3D grain (2 and 3 for discs and spheres, whose
        rotations are never loaded when contacts are smooth).
    constraints_per_contact : int
        ``g``: ``d`` for a rough contact in ``d`` dimensions, 1 for a smooth one.

    Returns
    -------
    float
    """
    if dof_per_grain <= 0 or constraints_per_contact <= 0:
        raise InputError("critical_coordination: f and g must be positive")
    return 2.0 * dof_per_grain / constraints_per_contact


@dataclass(frozen=True)
class RigidityCount:
    """Counting of degrees of freedom against contact constraints.

    Attributes
    ----------
    n_grains, n_contacts : int
    degrees_of_freedom : int
        ``f G`` with ``f = 3``.
    constraints : int
        ``g C`` with ``g = 2`` (rough) or 1 (smooth).
    mean_coordination : float
        ``z = 2 C / G``.
    critical_coordination : float
        ``z_c = 2 f / g`` (3 for rough grains, 6 for smooth ones).
    excess : int
        ``constraints - degrees_of_freedom``: 0 marginally rigid, < 0 floppy (mechanisms),
        > 0 hyperstatic.  On a torus the two global translations are rigid-body modes that
        exchange no force, so an isostatic periodic network has ``excess = 0`` exactly.
    verdict : str
        ``"marginally rigid"``, ``"hypostatic"`` or ``"hyperstatic"``.
    """

    n_grains: int
    n_contacts: int
    degrees_of_freedom: int
    constraints: int
    mean_coordination: float
    critical_coordination: float
    excess: int
    verdict: str


def rigidity_count(packing: Packing, *, rough: bool = True) -> RigidityCount:
    """Count degrees of freedom and constraints of a 2D packing and compare ``z`` with ``z_c``.

    Parameters
    ----------
    packing : Packing
    rough : bool
        Rough contacts (two constraints each, default) or smooth ones (one).

    Returns
    -------
    RigidityCount
    """
    g = CONSTRAINTS_PER_ROUGH_CONTACT_2D if rough else CONSTRAINTS_PER_SMOOTH_CONTACT
    f = DOF_PER_GRAIN_2D
    dof = f * packing.n_grains
    cons = g * packing.n_contacts
    excess = cons - dof
    verdict = "marginally rigid" if excess == 0 else ("hypostatic" if excess < 0 else "hyperstatic")
    return RigidityCount(
        n_grains=packing.n_grains,
        n_contacts=packing.n_contacts,
        degrees_of_freedom=dof,
        constraints=cons,
        mean_coordination=2.0 * packing.n_contacts / packing.n_grains,
        critical_coordination=critical_coordination(f, g),
        excess=excess,
        verdict=verdict,
    )
