"""rgflow: the renormalisation group of stress constraints in granular matter.

Core numerics (representation, block map) live here; see ``rgflow.representation`` and
``rgflow.blockmap``.  The derivation engine is the sibling package ``symbolic``.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("rgflow")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

from rgflow.blockmap import (  # noqa: E402
    DegenerateJoinError,
    JoinReport,
    combine,
    combine_reference,
    combine_rows,
    tangential_basis,
)
from rgflow.ensembles import ENSEMBLES  # noqa: E402
from rgflow.representation import (  # noqa: E402
    admits_compressive_stress,
    canonical_p,
    canonical_rows,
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
from rgflow.runner import PoolResult, run_pool  # noqa: E402
from rgflow.scan import ScanSpec, run_scan  # noqa: E402

__all__ = [
    "ENSEMBLES",
    "DegenerateJoinError",
    "PoolResult",
    "ScanSpec",
    "run_pool",
    "run_scan",
    "JoinReport",
    "__version__",
    "admits_compressive_stress",
    "canonical_p",
    "canonical_rows",
    "characteristic_directions",
    "combine",
    "combine_reference",
    "combine_rows",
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
