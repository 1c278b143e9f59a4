"""Point-load response of a slab of local stress constraints (d = 2; d = 3 by the march).

The well-posed test of coarse-graining where the periodic direct solve has no truth: the
stress under a point load on the free surface.  Hyperbolic fields are marched in depth
(:mod:`rgflow.response.march`), elliptic fields solved as a boundary-value problem
(:mod:`rgflow.response.elliptic`); mixed fields are refused.  Functionals (profiles, moments,
rays, negative mass) are in :mod:`rgflow.response.functionals`; coarse-grained fields for the
comparison with the 2x1 rule in :mod:`rgflow.response.coarse`; the d = 3 split march in
:mod:`rgflow.response.march3`.
"""

from rgflow.response.core import METHODS, Response, point_load, surface_load

__all__ = ["METHODS", "Response", "point_load", "surface_load"]
