"""The direct solve: the exact effective constraint of a periodic field, against the 2x1 rule.

* :mod:`rgflow.homogenize.solve`: :func:`~rgflow.homogenize.solve.homogenize` (one field);
  the methods are solver classes (:mod:`rgflow.homogenize.solvers`) on the operators
  (:mod:`~rgflow.homogenize.operators`) and null spaces (:mod:`~rgflow.homogenize.nullspace`),
  the result :mod:`~rgflow.homogenize.result`, the refinement ladder
  :mod:`~rgflow.homogenize.refine`, the 2x1 rule :func:`~rgflow.homogenize.rule.hierarchical_rule`;
* :mod:`rgflow.homogenize.batch`: replicas of an ensemble's field, as a labelled Dataset;
* :mod:`rgflow.homogenize.files`: fields from ``.npy`` files, ``homogenize.nc``.

The package is callable: ``rgflow.homogenize(p_field, ...)`` is
:func:`rgflow.homogenize.solve.homogenize`, and ``rgflow.homogenize.hierarchical_rule`` is the
rule (:mod:`rgflow.homogenize.rule`), so no function hides its module.
"""

import sys
import types

from rgflow.homogenize.batch import homogenize_ensemble, homogenize_field
from rgflow.homogenize.solve import (
    DEFAULT_STENCIL,
    METHODS,
    STENCILS,
    Homogenized,
    field_rows,
    hierarchical_rule,
    homogenize,
    refine_field,
)

__all__ = [
    "DEFAULT_STENCIL",
    "METHODS",
    "STENCILS",
    "Homogenized",
    "field_rows",
    "hierarchical_rule",
    "homogenize",
    "homogenize_ensemble",
    "homogenize_field",
    "refine_field",
]


class _CallableModule(types.ModuleType):
    """This package, callable as its main function."""

    def __call__(self, *args, **kwargs) -> Homogenized:
        return homogenize(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
