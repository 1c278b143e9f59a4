"""rgflow: the renormalisation group of stress constraints in granular matter.

Core numerics (representation, block map) live here; see ``rgflow.representation`` and
``rgflow.blockmap``.  The derivation engine is the sibling package ``symbolic``.
"""

from importlib.metadata import PackageNotFoundError, version

from rgflow.blockmap import (
    DegenerateJoinError,
    JoinReport,
    combine,
    combine_reference,
    tangential_basis,
)
from rgflow.representation import (
    admits_compressive_stress,
    canonical_p,
    characteristic_directions,
    from_mandel,
    isotropic_fraction,
    p_to_q,
    p_to_rows,
    projector,
    projector_distance,
    propagation_type,
    q_to_p,
    rows_to_p,
    to_mandel,
)

try:
    __version__ = version("rgflow")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

__all__ = [
    "DegenerateJoinError",
    "JoinReport",
    "__version__",
    "admits_compressive_stress",
    "canonical_p",
    "characteristic_directions",
    "combine",
    "combine_reference",
    "from_mandel",
    "isotropic_fraction",
    "p_to_q",
    "p_to_rows",
    "projector",
    "projector_distance",
    "propagation_type",
    "q_to_p",
    "rows_to_p",
    "tangential_basis",
    "to_mandel",
]
