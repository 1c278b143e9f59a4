"""Marginal-rigidity counting: ``z_c = 2 f / g``.

Each grain has ``f`` degrees of freedom, each with one balance condition (force or torque);
each contact carries ``g`` force components (constraints) and is shared by two grains, so
``N f = (z N / 2) g`` at marginal rigidity, i.e. ``z_c = 2 f / g``.

Counting per case (rigid grains):

* translations ``d``; rotations ``d(d-1)/2`` (1 in 2D, 3 in 3D).
* rough contact (infinite static friction): the full contact force, ``g = d``.
* smooth contact: normal force only, ``g = 1``.
* smooth *spherical* grains: every contact force passes through the centre, so no torque can
  arise; rotations carry no balance condition and ``f = d``.
* rough spherical grains: tangential forces exert torques, rotations count, ``f = d + d(d-1)/2``
  (sphericity does not matter for rough grains).
"""

from __future__ import annotations

import sympy as sp

from symbolic.conventions import check_dim

#: Values of z_c stated in the paper (first section), keyed by (dim, rough, spherical).
#: ``None`` = not stated.  The paper states the 2D rough value for aspherical grains only and
#: the 3D rough value without qualification (taken for aspherical grains here).
PAPER_VALUES: dict[tuple[int, bool, bool], int | None] = {
    (2, True, False): 3,
    (2, False, False): 6,
    (2, False, True): 4,
    (3, True, False): 6,
    (3, False, False): 12,
    (3, False, True): 6,
    (2, True, True): None,
    (3, True, True): None,
}


def degrees_of_freedom(dim: int, rough: bool, spherical: bool) -> int:
    """Degrees of freedom ``f`` per grain that carry a balance condition."""
    check_dim(dim)
    translations = dim
    rotations = dim * (dim - 1) // 2
    if spherical and not rough:
        return translations
    return translations + rotations


def constraints_per_contact(dim: int, rough: bool) -> int:
    """Constraints (force components) ``g`` per contact: ``d`` rough, 1 smooth."""
    check_dim(dim)
    return dim if rough else 1


def critical_coordination(dim: int, rough: bool, spherical: bool) -> sp.Rational:
    """Exact critical coordination number ``z_c = 2 f / g``.

    Parameters
    ----------
    dim : int
        Spatial dimension, 2 or 3.
    rough : bool
        Perfectly rough (no sliding) if True, perfectly smooth if False.
    spherical : bool
        Discs/spheres if True, aspherical grains if False.

    Returns
    -------
    sympy.Rational
        ``z_c``.

    Examples
    --------
    >>> critical_coordination(2, rough=True, spherical=False)
    3
    >>> critical_coordination(3, rough=True, spherical=False)
    4
    """
    f = degrees_of_freedom(dim, rough, spherical)
    g = constraints_per_contact(dim, rough)
    return sp.Rational(2 * f, g)


def coordination_table() -> list[dict[str, object]]:
    """All eight cases with ``f``, ``g``, ``z_c``, the paper's value and an agreement flag."""
    rows = []
    for dim in (2, 3):
        for rough in (True, False):
            for spherical in (False, True):
                z = critical_coordination(dim, rough, spherical)
                paper = PAPER_VALUES[(dim, rough, spherical)]
                rows.append({
                    "dim": dim,
                    "rough": rough,
                    "spherical": spherical,
                    "f": degrees_of_freedom(dim, rough, spherical),
                    "g": constraints_per_contact(dim, rough),
                    "z_c": int(z) if z.is_integer else str(z),
                    "paper": paper,
                    "agrees": None if paper is None else bool(z == paper),
                })
    return rows


def paper_disagreements() -> list[dict[str, object]]:
    """Cases where the paper's stated value differs from ``2 f / g``.

    Only rough grains in 3D: ``f = 6``, ``g = 3`` give ``z_c = 4`` (= d + 1, the known
    isostatic value for frictional spheres), while the paper states 6.  The paper's 6 would need
    ``g = 2`` constraints per rough contact, which contradicts the 2D counting it uses (``g = d``).
    """
    return [row for row in coordination_table() if row["agrees"] is False]
