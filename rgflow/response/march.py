"""The d = 2 hyperbolic depth march: a Cauchy problem in depth from the loaded surface.

Both traction components are given on the surface plane (the point load) and nothing at the
bottom; the stress at depth z depends only on the cone of characteristics above it, so the
response is independent of the period until rays wrap round.  Scheme: conservative f-wave
finite volumes, second order with a wave limiter (:mod:`rgflow.kernels.response_march`).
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
