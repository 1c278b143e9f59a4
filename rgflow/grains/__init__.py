"""Grain-level stress constraints from the contact geometry of 2D rough-grain packings.

From a packing (grains, contacts, loops; :mod:`rgflow.grains.packing`) to the constraint
tensor of every grain (paper eq. 2, loop-force construction; :mod:`rgflow.grains.constraints`),
the sign dilemma (:mod:`rgflow.grains.signs`; exact best sign choice in
:mod:`rgflow.grains.ground_state`), marginal-rigidity counting
(:mod:`rgflow.grains.rigidity`) and initial ensembles for the RG
(:mod:`rgflow.grains.ensemble`).  The JSON file format is in :mod:`rgflow.grains.io`.
"""

from rgflow.grains.constraints import (
    LEVI_CIVITA_2D,
    GrainConstraints,
    grain_constraints,
    loop_centroids,
)
from rgflow.grains.ensemble import (
    FlowReport,
    ReplicaFlowReport,
    classify_flow,
    flow_report,
    grain_ensemble,
    grain_grid,
    local_pool_iteration,
    median_and_error,
    replica_flow_report,
    replica_verdict,
)
from rgflow.grains.generators import (
    BRICK_BONDS,
    honeycomb_packing,
    mean_contact_spacing,
    open_patch,
    perturb_packing,
    voronoi_packing,
    voronoi_points,
)
from rgflow.grains.ground_state import (
    SignGroundState,
    brute_force_signs,
    count_frustrated,
    exact_signs,
    greedy_descent,
)
from rgflow.grains.io import load_packing, packing_from_dict, packing_to_dict, save_packing
from rgflow.grains.packing import Packing, PackingError, minimum_image
from rgflow.grains.rigidity import RigidityCount, critical_coordination, rigidity_count
from rgflow.grains.signs import (
    Frustration,
    PowerLawFit,
    even_grain_signs,
    fit_power_law,
    frustration,
    neighbour_correlation,
    spatial_average_decay,
    window_averages,
)

__all__ = [
    "BRICK_BONDS",
    "FlowReport",
    "ReplicaFlowReport",
    "median_and_error",
    "replica_flow_report",
    "replica_verdict",
    "classify_flow",
    "flow_report",
    "grain_ensemble",
    "grain_grid",
    "local_pool_iteration",
    "LEVI_CIVITA_2D",
    "Frustration",
    "GrainConstraints",
    "Packing",
    "PackingError",
    "PowerLawFit",
    "RigidityCount",
    "SignGroundState",
    "brute_force_signs",
    "count_frustrated",
    "exact_signs",
    "greedy_descent",
    "critical_coordination",
    "even_grain_signs",
    "fit_power_law",
    "frustration",
    "grain_constraints",
    "honeycomb_packing",
    "load_packing",
    "loop_centroids",
    "mean_contact_spacing",
    "minimum_image",
    "neighbour_correlation",
    "open_patch",
    "packing_from_dict",
    "packing_to_dict",
    "perturb_packing",
    "rigidity_count",
    "save_packing",
    "spatial_average_decay",
    "voronoi_packing",
    "voronoi_points",
    "window_averages",
]
