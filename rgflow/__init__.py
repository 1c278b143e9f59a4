"""rgflow: the renormalisation group of stress constraints in granular matter.

The block map and its representation are :mod:`rgflow.representation` and
:mod:`rgflow.blockmap`; the pool Monte Carlo :mod:`rgflow.pool`; stability scans
:mod:`rgflow.scan`; the direct solve :mod:`rgflow.homogenize`; figures :mod:`rgflow.plot`.
The derivation engine is the sibling package ``symbolic``.
"""

import os

# numba's OpenMP threading layer: idle threads wait passively (sleep) instead of spinning, unless
# the user chose otherwise.  On a machine whose cores are shared, spinning threads take CPU from
# the thread that holds the work: measured with run_pool(2, "gaussian", N, 30), passive waiting
# was 4.5x faster at N = 10^5 and 1.8x at 10^6 beside other users' jobs, and kept the slow-down
# under one CPU-bound process per core at 1.7x and 2.3x (docs/performance.md).  Set before
# numba loads its OpenMP library (at the first parallel kernel call).
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from rgflow import homogenize  # noqa: E402  (callable: rgflow.homogenize(p_field))
from rgflow._version import __version__  # noqa: E402
from rgflow.blockmap import (  # noqa: E402
    DegenerateJoinError,
    JoinReport,
    combine,
    combine_reference,
    combine_rows,
    tangential_basis,
)
from rgflow.ensembles import ENSEMBLES  # noqa: E402
from rgflow.homogenize import Homogenized  # noqa: E402
from rgflow.notices import CompileNotice  # noqa: E402
from rgflow.notices import install as _install_compile_notice
from rgflow.pool import PoolResult, run_pool  # noqa: E402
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
from rgflow.scan import ScanSpec, run_scan  # noqa: E402

_install_compile_notice()  # the first compile of a kernel says so, once (rgflow.notices)

__all__ = [
    "CompileNotice",
    "ENSEMBLES",
    "DegenerateJoinError",
    "Homogenized",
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
    "homogenize",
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
