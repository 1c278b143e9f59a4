# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # The 2x1 block map in d = 2 and d = 3: derivation identity and numeric cross-check
#
# Paper, "Renormalisation of Stress Constraints": in d = 2 the join gives
# $p_{kl} = B(p'^{-1}_{tt} p'_{kl} + p''^{-1}_{tt} p''_{kl})$, "this extends to higher
# dimensions but the inversion indicated is less trivial".
#
# 1. Exact: ``symbolic`` derives the composite from force balance and proves the polynomial
#    identity with the published form (every normal, d = 2, 3), and an exact rank check at
#    random rational points against the first-principles null space.
# 2. Numeric: at random points, ``rgflow.combine`` (compiled closed form) against
#    ``rgflow.combine_reference`` (first-principles SVD) against the sympy formula evaluated in
#    floating point; gauge-invariant comparison by projector distance.  Oblique normals: combine
#    vs combine_reference.
#
# Run: `python studies/block_map.py [--fast|--full]`.
# Time: 148 s in full mode (`elapsed_s` in the provenance of the committed result,
# commit 1083560, on the 2-core vm).

# %%
import numpy as np
import sympy as sp
from _common import Study, plt

import rgflow
from rgflow import representation as rep
from symbolic.derivation import block_map, paper_form_residual, rank_check, verify_identity

study = Study("block_map", "block map identity and numeric cross-check")
n_points = study.pick(300, 3000)
rng = np.random.default_rng(20030731)

# %% [markdown]
# ## Exact identities (both modes identical)

# %%
exact = {}
for dim in (2, 3):
    for normal in range(dim):
        key = f"d{dim}_n{'xyz'[normal]}"
        exact[key] = {
            "identity_with_published_form": bool(verify_identity(dim, normal)),
            # d = 3: ~9 s per normal with sympy.cancel, so only in full mode
            "published_form_residual_zero": bool(
                paper_form_residual(dim, normal).is_zero_matrix)
            if dim == 2 or not study.fast else None,
            "rank_check_rational_points": bool(rank_check(dim, normal)),
        }
        print(key, exact[key])


# %% [markdown]
# ## Numeric cross-check at random points

# %%
def random_p(dim: int, size: int) -> np.ndarray:
    c, m = rep.n_constraints(dim), rep.n_components(dim)
    return rep.rows_to_p(rng.standard_normal((size, c, m)))


def projectors_of_rows(rows: np.ndarray) -> np.ndarray:
    return rep.projector_from_rows(rep.canonical_rows(rows))


numeric = {}
errors_for_plot = {}
for dim in (2, 3):
    c, m = rep.n_constraints(dim), rep.n_components(dim)
    for normal in range(dim):
        key = f"d{dim}_n{'xyz'[normal]}"
        p1, p2 = random_p(dim, n_points), random_p(dim, n_points)
        fast = rgflow.combine(p1, p2, normal)
        ref = rgflow.combine_reference(p1, p2, normal)
        bm = block_map(dim, normal)
        r1, r2 = rep.p_to_rows(p1), rep.p_to_rows(p2)
        symbols = list(bm.symbols1) + list(bm.symbols2)
        args = [*r1.reshape(n_points, -1).T, *r2.reshape(n_points, -1).T]
        sym_rows = np.stack(  # one vectorised lambdify per Mandel entry of the composite
            [np.broadcast_to(np.asarray(sp.lambdify(symbols, e, "numpy")(*args), dtype=float),
                             (n_points,)) for e in bm.composite],
            axis=-1,
        ).reshape(n_points, c, m)
        d_fast_ref = rep.projector_distance(fast, ref)
        pf = rep.projector(fast)
        d_fast_sym = np.linalg.norm(pf - projectors_of_rows(sym_rows), axis=(-2, -1))
        numeric[key] = {
            "n_points": n_points,
            "max_distance_combine_vs_reference": float(d_fast_ref.max()),
            "max_distance_combine_vs_sympy": float(d_fast_sym.max()),
            "median_distance_combine_vs_reference": float(np.median(d_fast_ref)),
        }
        errors_for_plot[key] = (d_fast_ref, d_fast_sym)
        print(key, numeric[key])
    # oblique normals: compiled closed form vs first principles
    normals = rng.standard_normal((n_points, dim))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    p1, p2 = random_p(dim, n_points), random_p(dim, n_points)
    dist = np.array([
        float(rep.projector_distance(rgflow.combine(p1[i], p2[i], normals[i]),
                                     rgflow.combine_reference(p1[i], p2[i], normals[i])))
        for i in range(n_points)
    ])
    numeric[f"d{dim}_oblique"] = {"n_points": n_points,
                                  "max_distance_combine_vs_reference": float(dist.max())}
    print(f"d{dim} oblique", numeric[f"d{dim}_oblique"])

# %%
pyplot = plt()
fig, ax = pyplot.subplots(figsize=(5, 3.2))
for key, (a, _b) in errors_for_plot.items():
    ax.hist(np.log10(np.maximum(a, 1e-17)), bins=30, histtype="step", label=f"{key} vs ref")
ax.set_xlabel("log10 projector distance, combine vs combine_reference")
ax.set_ylabel("pairs")
ax.legend(fontsize=6)
fig.tight_layout()
study.save_figure(fig, "errors")

# %%
max_err = max(v["max_distance_combine_vs_reference"] for v in numeric.values())
max_sym = max(v.get("max_distance_combine_vs_sympy", 0.0) for v in numeric.values())
study.write(
    {"n_points": n_points, "distribution": "iid standard normal Mandel rows", "seed": 20030731},
    {
        "exact": exact,
        "all_exact_identities_hold": all(all(v.values()) for v in exact.values()),
        "numeric": numeric,
        "max_distance_combine_vs_reference": max_err,
        "max_distance_combine_vs_sympy": max_sym,
    },
)
