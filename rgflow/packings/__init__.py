"""Real packings: frictional-disk (and sphere) packings from LAMMPS, importers of measured
contact networks, the Love-Weber stress and the grain constraint tested against it.

* :mod:`rgflow.packings.simulate` (edge, needs the optional extra ``dem``): :func:`simulate`.
  Imported eagerly (importing it does not load LAMMPS, only calling it does): a lazy wrapper
  of the same name as the submodule was replaced by the submodule itself the first time the
  wrapper imported it, so a second call raised ``TypeError: 'module' object is not callable``
  (issue 33).
* :mod:`rgflow.packings.importers` (edge, files): LAMMPS / LIGGGHTS dumps, PeGS / PeGS2
  outputs, a plain text pair.
* :mod:`rgflow.packings.network` (numerics): contacts of disks, rattler pruning, assembly onto
  :class:`rgflow.grains.Packing`.
* :mod:`rgflow.packings.stress` (numerics): Love-Weber stress, force balance, residuals.
* :mod:`rgflow.packings.spheres` (numerics): d = 3 sphere packings (``simulate(..., dim=3)``),
  their rattlers, Love-Weber stress and balance.
* :mod:`rgflow.packings.slab` (edge, needs ``dem``): :func:`slab_response`, the point-load
  response of a gravity-held slab; its states, sum rules and binning are numerics in
  :mod:`rgflow.packings.slab_state`.
"""

from rgflow.packings.engine import EngineUnavailableError, engine_available, load_lammps
from rgflow.packings.network import assemble_packing, contacts_from_disks, prune_network
from rgflow.packings.simulate import simulate
from rgflow.packings.stress import (
    ForceBalance,
    coarse_stress,
    constraint_residual,
    fit_constraint,
    force_balance,
    love_weber_stress,
    pressure,
)


def slab_response(*args, **kwargs):
    """See :func:`rgflow.packings.slab.slab_response` (imported lazily: it loads LAMMPS)."""
    from rgflow.packings.slab import slab_response as _slab_response

    return _slab_response(*args, **kwargs)


__all__ = [
    "EngineUnavailableError",
    "ForceBalance",
    "assemble_packing",
    "coarse_stress",
    "constraint_residual",
    "contacts_from_disks",
    "engine_available",
    "fit_constraint",
    "force_balance",
    "load_lammps",
    "love_weber_stress",
    "pressure",
    "prune_network",
    "simulate",
    "slab_response",
]
