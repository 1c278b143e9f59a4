"""The tree route: exact per-generation laws of the block map, no resampling.

:func:`run_tree` streams full binary join trees of fresh draws depth first in compiled code
(memory ``O(G)``), so every generation's sample is i.i.d. from the map's law at that
generation; :func:`materialised_tree` is its whole-level reference for small ``G``.
"""

from rgflow.tree.run import (
    DEFAULT_SAMPLE,
    MAX_GENERATIONS,
    TreeResult,
    keep_per_member,
    materialised_tree,
    run_tree,
)

__all__ = ["DEFAULT_SAMPLE", "MAX_GENERATIONS", "TreeResult", "keep_per_member",
           "materialised_tree", "run_tree"]
