"""symbolic: the derivation engine of rgflow (sympy).

Public entry points (stable names):

* :func:`block_map` -- the 2x1 block map derived from force balance, as sympy objects.
* :func:`critical_coordination` -- exact marginal-rigidity coordination ``z_c = 2 f / g``.
* :func:`symmetries` -- exact linear symmetries of the joins with given normals;
  :func:`trivial_comparisons` -- which fixed-point comparisons a schedule's symmetry makes one.

Modules: :mod:`symbolic.conventions` (Mandel order, tangential components, exact projectors),
:mod:`symbolic.derivation` (the derivation and its identity checks),
:mod:`symbolic.fixed_points` (constant, pressureless, FPA and further invariant sets),
:mod:`symbolic.stability` (second-order ensemble stability),
:mod:`symbolic.drift` (exact drift Hessians at numeric base points, for :mod:`rgflow.moments`),
:mod:`symbolic.rigidity` (coordination counting),
:mod:`symbolic.symmetries` (exact linear symmetries of the join, per schedule).
"""

from symbolic.derivation import (
    BlockMap,
    block_map,
    derive_block_map,
    first_principles_rows,
    identity_residual,
    verify_identity,
)
from symbolic.rigidity import coordination_table, critical_coordination, paper_disagreements
from symbolic.stability import stability_summary
from symbolic.symmetries import symmetries, trivial_comparisons

__all__ = [
    "BlockMap",
    "block_map",
    "coordination_table",
    "critical_coordination",
    "derive_block_map",
    "first_principles_rows",
    "identity_residual",
    "paper_disagreements",
    "stability_summary",
    "symmetries",
    "trivial_comparisons",
    "verify_identity",
]
