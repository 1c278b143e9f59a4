"""Speed of the point-load response (run by hand: ``python benchmarks/bench_response.py``).

The issue's targets, each measured with a baseline in the same run:

* d = 2 march of a 1024 x 1024 near-FPA field (eps 0.1) in at most 5 s; baseline: one numpy
  pass over the same cells (the characteristic slopes, ``np.sqrt`` and divisions of the
  ``(H, L)`` coefficient arrays), reported as the ratio march / pass;
* elliptic solve of a 512 x 512 near-pressureless field (eps 0.1) in at most 60 s; baseline:
  a sparse LU (``scipy.sparse.linalg.splu``) of the five-point Laplacian of a grid with the
  same number of unknowns;
* the same for the isotropic field ``q = I`` (``q_xz = 0``: the matrix must not store the zero
  shear coefficients, which made this solve 20x slower), same target and baseline;
* a 16-realisation comparison at 256 x 256 (near-FPA eps 0.1: micro, 2x1 rule and naive
  coarse fields at k = 3, their responses and smoothed profiles) in at most 2 minutes;
  baseline: the 16 fields' draws alone.
* d = 3 march of a 64 x 64 x 128 field (the frame-fixed FPA constraint ``s_xx = s_yy = s_zz``,
  ``s_xy = 0`` plus Gaussian noise 0.05 on its rows) in at most 60 s; baseline: one numpy pass
  over the same cells (the per-cell 3 x 3 solve ``M = -Q_tt^{-1} Q_tn``).

Every line is one JSON record; ``--quick`` runs smaller sizes (a smoke test, no target);
``--only NAME`` runs one row (``march``, ``elliptic``, ``elliptic_isotropic``, ``comparison``,
``march3``).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def _field(ensemble, n_cols, n_rows, seed, **params):
    from rgflow import ensembles as ens
    from rgflow import representation as rep

    rows = ens.draw_ensemble(2, ensemble, n_cols * n_rows, seed, **params)
    return rep.rows_to_p(rows).reshape(n_cols, n_rows, 2, 2, 2, 2)


def _timed(func, *args, **kwargs):
    begin = time.perf_counter()
    out = func(*args, **kwargs)
    return time.perf_counter() - begin, out


def march(side: int) -> dict:
    from rgflow.response import point_load
    from rgflow.response.fields import characteristic_slopes, validate_field

    point_load(_field("near_fpa", 16, 8, 0, eps=0.1), 8)  # compile / load the cache
    field = _field("near_fpa", side, side, 0, eps=0.1)
    seconds, result = _timed(point_load, field, side // 2)
    cells = validate_field(field)
    base, _ = _timed(characteristic_slopes, cells)
    return {"what": "march d=2", "cells": side * side, "seconds": seconds,
            "baseline": "numpy pass (characteristic slopes)", "baseline_seconds": base,
            "ratio": seconds / base, "substeps_total": int(result.substeps.sum()),
            "target_seconds": 5.0, "met": seconds <= 5.0}  # fmt: skip


def _laplacian(n_cols: int, n_rows: int):
    import scipy.sparse as sp

    def ring(n):
        m = sp.lil_matrix(sp.diags([np.full(n, -2.0), np.ones(n - 1), np.ones(n - 1)], [0, -1, 1]))
        m[0, n - 1] = m[n - 1, 0] = 1.0
        return sp.csr_matrix(m)

    total = sp.kron(ring(n_cols), sp.identity(n_rows)) + sp.kron(sp.identity(n_cols), ring(n_rows))
    return (total - 1e-3 * sp.identity(n_cols * n_rows)).tocsc()


def elliptic(side: int) -> dict:
    import scipy.sparse.linalg as spla

    from rgflow.response import point_load

    field = _field("near_pressureless", side, side, 0, eps=0.1)
    seconds, _ = _timed(point_load, field, side // 2)
    # the response has ~2 unknowns per cell: the baseline grid has 2 L x L unknowns
    base, _ = _timed(spla.splu, _laplacian(2 * side, side))
    return {"what": "elliptic d=2", "cells": side * side, "seconds": seconds,
            "baseline": "splu of the 5-point Laplacian, 2 L x L grid", "baseline_seconds": base,
            "ratio": seconds / base, "target_seconds": 60.0, "met": seconds <= 60.0}  # fmt: skip


def elliptic_isotropic(side: int) -> dict:
    import scipy.sparse.linalg as spla

    from rgflow import representation as rep
    from rgflow.response import point_load

    field = np.broadcast_to(rep.q_to_p(np.eye(2)[None]), (side, side, 2, 2, 2, 2))
    seconds, _ = _timed(point_load, field, side // 2)
    base, _ = _timed(spla.splu, _laplacian(2 * side, side))
    return {"what": "elliptic d=2, q = I", "cells": side * side, "seconds": seconds,
            "baseline": "splu of the 5-point Laplacian, 2 L x L grid", "baseline_seconds": base,
            "ratio": seconds / base, "target_seconds": 60.0, "met": seconds <= 60.0}  # fmt: skip


def comparison(side: int, replicas: int, k: int) -> dict:
    from rgflow.response import point_load
    from rgflow.response.coarse import block_naive, block_rule
    from rgflow.response.functionals import smoothed_profiles

    def one(seed):
        field = _field("near_fpa", side, side, seed, eps=0.1)
        out = []
        for f in (field, block_rule(field, k), block_naive(field, k)):
            out.append(smoothed_profiles(point_load(f, side // 2).stress, 2.0**k))
        return out

    one(99)  # warm-up
    seconds, _ = _timed(lambda: [one(s) for s in range(replicas)])
    base, _ = _timed(lambda: [_field("near_fpa", side, side, s, eps=0.1)
                              for s in range(replicas)])  # fmt: skip
    return {"what": f"{replicas}-realisation comparison (micro, rule, naive; k = {k})",
            "cells": side * side, "seconds": seconds, "baseline": "the fields' draws alone",
            "baseline_seconds": base, "ratio": seconds / base, "target_seconds": 120.0,
            "met": seconds <= 120.0}  # fmt: skip


def march3(side: int, depth: int) -> dict:
    import math

    from rgflow import representation as rep
    from rgflow.response.march3 import march_d3, traction_map

    s2, s6 = 1 / math.sqrt(2), 1 / math.sqrt(6)
    base = np.array([[s2, -s2, 0, 0, 0, 0], [s6, s6, -2 * s6, 0, 0, 0], [0, 0, 0, 0, 0, 1.0]])
    rng = np.random.default_rng(0)
    field = rep.rows_to_p(base + 0.05 * rng.standard_normal((side, side, depth, 3, 6)))
    march_d3(field[:8, :8, :2], (4, 4))  # compile / load the cache
    seconds, result = _timed(march_d3, field, (side // 2, side // 2))
    base_s, _ = _timed(traction_map, field)
    return {"what": "march d=3", "cells": side * side * depth, "seconds": seconds,
            "baseline": "numpy pass (per-cell 3x3 solve of the in-plane stresses)",
            "baseline_seconds": base_s, "ratio": seconds / base_s,
            "substeps_total": int(result.substeps.sum()), "target_seconds": 60.0,
            "met": seconds <= 60.0}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes (smoke test)")
    names = ("march", "elliptic", "elliptic_isotropic", "comparison", "march3")
    parser.add_argument("--only", choices=names, help="run one row")
    args = parser.parse_args()
    sizes = (128, 64, 64, 4, 16, 16) if args.quick else (1024, 512, 256, 16, 64, 128)
    rows = {"march": lambda: march(sizes[0]), "elliptic": lambda: elliptic(sizes[1]),
            "elliptic_isotropic": lambda: elliptic_isotropic(sizes[1]),
            "comparison": lambda: comparison(sizes[2], sizes[3], 3),
            "march3": lambda: march3(sizes[4], sizes[5])}  # fmt: skip
    for name in (args.only,) if args.only else names:
        row = rows[name]()
        if args.quick:  # the targets are for the full sizes only
            row.pop("target_seconds")
            row.pop("met")
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
