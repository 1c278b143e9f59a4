"""The d = 2 hyperbolic depth march: a Cauchy problem in depth from the loaded surface.

Both traction components are given on the surface plane (the point load) and nothing at the
bottom; the stress at depth z depends only on the cone of characteristics above it, so the
response is independent of the period until rays wrap round.  Scheme: conservative f-wave
finite volumes, second order with a wave limiter (:mod:`rgflow.kernels.response_march`).

Linearity (:data:`SUPERPOSITION_DEFECT`): the wave limiter makes the default march nonlinear
in the load (positively homogeneous, ``resp(c a) = c resp(a)`` for ``c > 0``, but not
additive).  The linear modes are ``limiter="unlimited"`` (Lax-Wendroff: second order, linear
to rounding, L2-stable: the row norm of the traction never grows, measured on near-FPA fields,
but dispersive: oscillations of both signs behind each ray) and ``limiter="none"``
(first-order upwind: linear, monotone for a constant field, diffusive).
"""

from __future__ import annotations

from typing import Final

import numpy as np

from rgflow.errors import InputError
from rgflow.kernels import response_march as _k
from rgflow.response.fields import Field2, characteristic_slopes, substeps_per_row

LIMITERS: Final = {
    "none": _k.LIMITER_NONE,
    "vanleer": _k.LIMITER_VANLEER,
    "mc": _k.LIMITER_MC,
    "unlimited": _k.LIMITER_UNLIMITED,
}
DEFAULT_LIMITER: Final = "vanleer"
#: The default (van Leer) march's superposition defect, measured: two unit normal loads 40
#: columns apart on near-FPA fields of 128 x 64 cells, max over planes of
#: ``|resp(a + b) - resp(a) - resp(b)|_1 / |resp(a) + resp(b)|_1`` for ``s_zz`` (5 seeds;
#: on 256 x 128 cells the same, and 10-21 % for a normal load with a nearby opposite load of
#: both components); the linear modes give < 1e-15.  Measured alongside: the negative mass
#: at the bottom for a unit load, whose oscillation the limiter suppresses.
SUPERPOSITION_DEFECT: Final = {
    "near_fpa eps=0.01": {"vanleer": (0.008, 0.011), "negative_mass_vanleer": (0.014, 0.021),
                          "negative_mass_unlimited": (0.39, 0.40)},
    "near_fpa eps=0.1": {"vanleer": (0.030, 0.043), "negative_mass_vanleer": (0.13, 0.18),
                         "negative_mass_unlimited": (0.54, 0.65)},
}  # fmt: skip
#: The first-moment sum rule ``M1(z) = F_x z`` (``dM1/dz = sum s_xz``, exact for the
#: continuum and any field) in the march, as the largest ``|M1 - F_x z| / sum_x |s_zz|`` of a
#: plane (a centroid offset in cells, per unit of absolute load carried; ray centres carry it
#: too).  Constant hyperbolic fields: ``"unlimited"`` and ``"none"`` keep the rule to rounding;
#: the limiters do not (their wave flux is not linear in the waves), and their offset grows
#: with depth and saturates: measured 0.06-0.20 (van Leer) and 0.06-0.19 (MC) at z = 256 over
#: slopes (-0.5, 0.8), (0.3, 0.9), (-0.9, -0.2), (-2.5, 1.7), (-0.1, 0.1), (-0.05, 0.6) and
#: loads (0, 1), (0.3, 1), (1, 0), (-0.7, 0.4), 1024 x 256 cells; the bound stated (and
#: tested) is 0.25.  Disordered fields: only ``"unlimited"`` keeps the rule (to rounding);
#: with van Leer, MC and upwind the offset is not bounded in depth (near-FPA eps 0.1, 2 seeds:
#: 0.3-0.5 for the limiters and 0.8-1.0 for upwind at z = 128; eps 0.01: 0.05 and 0.02).
FIRST_MOMENT_OFFSET: Final = {
    "constant field": {"vanleer": 0.25, "mc": 0.25, "unlimited": 0.0, "none": 0.0},
    "near_fpa eps=0.1, z <= 128": {"vanleer": (0.32, 0.48), "mc": (0.29, 0.43),
                                   "unlimited": 0.0, "none": (0.77, 0.95)},
}  # fmt: skip


def march_traction(
    field: Field2,
    surface: np.ndarray,
    *,
    limiter: str = DEFAULT_LIMITER,
    max_substeps: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Traction ``(H + 1, L, 2)`` on every plane, the slopes ``(H, L, 2)`` and sub-steps ``(H,)``.

    ``field`` must be hyperbolic (checked by the caller); ``surface`` ``(L, 2)`` is the
    traction ``(s_xz, s_zz)`` on plane 0 (the load).
    """
    if limiter not in LIMITERS:
        raise InputError(f"limiter: expected one of {', '.join(LIMITERS)}, got {limiter!r}")
    slopes = characteristic_slopes(field)
    substeps = substeps_per_row(slopes, max_substeps)
    n_cols, n_rows = field.shape
    with np.errstate(divide="ignore", invalid="ignore"):
        a11 = np.ascontiguousarray(-2.0 * field.qxz / field.qxx)
        a12 = np.ascontiguousarray(-field.qzz / field.qxx)
    t0 = np.ascontiguousarray(surface, dtype=np.float64)
    out = np.empty((n_rows + 1, n_cols, 2))
    _k.march_d2(a11, a12, np.ascontiguousarray(slopes), substeps, t0, LIMITERS[limiter], out)
    return out, slopes, substeps
