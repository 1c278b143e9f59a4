"""The paper's claims, each confronted with the studies' results as a typed record.

One module per part of the paper: :mod:`.marginally_rigid` (the marginally rigid state and
its experimental test), :mod:`.transmission` (the stress transmission calculations),
:mod:`.renormalisation` (the renormalisation of stress constraints), and the new rows in two
modules, :mod:`.new_flow` (the RG flow itself) and :mod:`.new_fields` (the 2x1 rule against
the direct solve, the point-load response and simulated packings).  :mod:`.base` holds the
results reader, the :class:`~.base.Record`, the registry and the shared thresholds;
:mod:`.render` writes CLAIMS.md.  ``studies/make_claims.py`` is the command that writes it.

Each claim is a function registered with :func:`~.base.claim`; :func:`build_rows` runs them
all on a :class:`Results` and returns one :class:`Record` per claim, in :data:`ORDER`.
"""

from . import (  # noqa: F401
    _path,  # noqa: F401  (first: the studies' folder on sys.path)
    marginally_rigid,
    new_fields,
    new_flow,
    renormalisation,
    transmission,
)
from .base import (
    BASES,
    CLAIMS,
    EXACT_BASES,
    Missing,
    Record,
    Results,
    Row,
    claim,
    helper_thresholds,
    num,
)
from .render import (
    build_rows,
    currency,
    exact_rows,
    generated_at,
    render,
    stale_summary,
)

#: The order of the claims in CLAIMS.md (the paper's order, the new rows after the part they
#: extend was written).
ORDER = ("P1", "P2", "P3", "P4", "P5", "P6", "P7", "P8", "P9", "P10", "P11", "N1", "P12",
         "P13", "P14", "P15", "P15n", "P16", "P16n", "P17", "P18", "P18n", "P19", "P19n", "N2",
         "N3", "N6", "N4", "N5", "N7", "N8", "N9", "N10", "N11", "N12", "N13", "N14", "N17",
         "N18", "N15", "N16")
if sorted(c[0] for c in CLAIMS) != sorted(ORDER):
    raise RuntimeError("claims.ORDER and the registered claims differ")
CLAIMS.sort(key=lambda c: ORDER.index(c[0]))

__all__ = ["BASES", "CLAIMS", "EXACT_BASES", "ORDER", "Missing", "Record", "Results", "Row",
           "build_rows", "claim", "currency", "exact_rows", "generated_at", "helper_thresholds",
           "num", "render", "stale_summary"]
