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
# # The 2x1 block map in d = 2, derived from force balance
#
# Two blocks with uniform stresses $s' = s + D$, $s'' = s - D$ and constraints $q' : s' = 0$,
# $q'' : s'' = 0$ are joined across a plane with normal $e_a$.  Force balance
# $s'\cdot n = s''\cdot n$ leaves only the tangential jump; eliminating it gives the constraint
# on the average stress $s$.  Coefficients are Mandel components $(xx, yy, \sqrt2\,xy)$.
# Run as a script: `python studies/derivation_d2.py`.

# %%
import time

import sympy as sp

from symbolic import block_map, coordination_table
from symbolic.derivation import paper_form_residual, rank_check, verify_identity
from symbolic.fixed_points import (
    FINDINGS,
    chart_mean_residual,
    elliptic_cone_residual,
    hyperbolic_counterexample,
    invariance_table,
    quadric_midpoint_identity,
)
from symbolic.notebook import show
from symbolic.symmetries import SCHEDULES, symmetries, symmetry_algebra, trivial_comparisons

start = time.perf_counter()

# %% [markdown]
# ## Derivation for each normal

# %%
for normal in (0, 1):
    bm = block_map(2, normal)
    axis = "xy"[normal]
    show(f"normal {axis}: force balance gives", bm.force_balance)
    show(f"normal {axis}: tangential components {bm.tangential}; composite q", bm.composite)
    show(f"normal {axis}: identity with q''_tt q' + q'_tt q'' holds", verify_identity(2, normal))
    show(f"normal {axis}: published form B(q'_tt^-1 q' + q''_tt^-1 q'') residual",
         paper_form_residual(2, normal))
    show(f"normal {axis}: exact rank check vs null-space route", rank_check(2, normal))
    show(f"normal {axis}: chart mean residual", chart_mean_residual(2, normal))
    print(bm.latex())

# %% [markdown]
# ## Fixed points and invariant sets

# %%
for key, row in invariance_table().items():
    if key.startswith("d2"):
        show(f"{key}: identities (True = proven)", row)
show("quadric midpoint identity residual", quadric_midpoint_identity())
show("elliptic cone weight identity residual (normal x)", elliptic_cone_residual(0))
ex = hyperbolic_counterexample(0)
show("hyperbolic blocks det", (ex["det_q1"], ex["det_q2"]))
show("their composite det (elliptic)", ex["det_composite"])
for key, text in FINDINGS.items():
    print(f"- {key}: {text}")

# %% [markdown]
# ## Marginal rigidity $z_c = 2f/g$

# %%
for row in coordination_table():
    print(row)

# %% [markdown]
# ## Exact symmetries of the join, and the comparisons they make trivial
#
# A linear map $R$ of Mandel space with $F_n(R q', R q'') \propto R\,F_n(q', q'')$ for every
# normal of a schedule commutes with the whole pool iteration: an ensemble and its image are
# one measurement.  `symbolic.symmetries` searches every signed permutation of the Mandel
# components (lab axis flips and swaps, and flips of single components such as
# $q_{yy} \to -q_{yy}$), deciding each exactly; `symmetry_algebra` gives the continuous
# (non-orthogonal) symmetries, all maps whose transpose keeps the tangential jump space of
# every normal.  With the normals $x, y$ the mirror $q_{yy} \to -q_{yy}$ maps the pressureless
# point $(1, 1, 0)$ onto the lab-aligned FPA point $(1, -1, 0)$; an oblique normal removes it.

# %%
for normals in (["x", "y"], ["x", "y", (1, 1)], [(1, 1)]):
    group = symmetries(2, normals)
    show(f"normals {normals}: finite group", list(group.names))
    show(f"normals {normals}: non-lab elements",
         [group.name_of(e) for e in group.non_lab()])
    show(f"normals {normals}: dimension of the symmetry algebra",
         len(symmetry_algebra(2, normals)))
for schedule in SCHEDULES:
    for entry in trivial_comparisons(2, schedule):
        print(f"- {schedule}: {entry['a']} ~ {entry['b']} by {entry['map']} "
              f"({entry['kind']}; orthogonal {entry['orthogonal']}); "
              f"perturbations map {entry['perturbation_map']}")

# %%
elapsed = time.perf_counter() - start
print(f"derivation_d2 finished in {elapsed:.1f} s")
assert verify_identity(2, 0) and verify_identity(2, 1)
_ = sp  # sympy is available for interactive exploration
