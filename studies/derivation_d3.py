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
# # The 2x1 block map in d = 3, derived from force balance
#
# Three constraint rows $q_a$ ($p_{ijkl} = \epsilon_{ija} q_{akl}$), Mandel coefficients
# $(xx, yy, zz, \sqrt2 yz, \sqrt2 xz, \sqrt2 xy)$.  For each normal the elimination of the
# tangential jump gives $R = \det(A') Q'' + A'' \operatorname{adj}(A') Q'$ (with $A = Q_{tt} S$);
# we show $\operatorname{adj}(Q''_{tt}) R = \det S\, F$ with the published division-free form
# $F = \det Q''_{tt} \operatorname{adj} Q'_{tt}\, Q' + \det Q'_{tt} \operatorname{adj} Q''_{tt}\,
# Q''$.  Run as a script: `python studies/derivation_d3.py`.

# %%
import time

from symbolic import block_map, coordination_table
from symbolic.derivation import (
    alternative_form_residual,
    identity_residual,
    paper_form_residual,
    rank_check,
)
from symbolic.fixed_points import invariance_table
from symbolic.notebook import show

start = time.perf_counter()

# %% [markdown]
# ## Derivation and identity, every normal

# %%
for normal in range(3):
    t0 = time.perf_counter()
    bm = block_map(3, normal)
    t1 = time.perf_counter()
    axis = "xyz"[normal]
    show(f"normal {axis}: force balance", bm.force_balance)
    show(f"normal {axis}: tangential components", bm.tangential)
    show(f"normal {axis}: identity residual adj(Q''_tt) R - det S F is zero",
         identity_residual(3, normal).is_zero_matrix)
    show(f"normal {axis}: det(Q''_tt) Q' + Q'_tt adj(Q''_tt) Q'' form is the same",
         alternative_form_residual(3, normal).is_zero_matrix)
    show(f"normal {axis}: exact rank check vs null-space route", rank_check(3, normal, 3))
    n_terms = sum(len(e.args) for e in bm.composite)
    print(f"  derived in {t1 - t0:.2f} s; composite has {n_terms} monomials in total")

# %%
t0 = time.perf_counter()
show("normal x: published form with inverses, residual is zero",
     paper_form_residual(3, 0).is_zero_matrix)
print(f"  (rational simplification took {time.perf_counter() - t0:.1f} s)")
show("first composite entry, normal x", block_map(3, 0).composite[0, 0])

# %% [markdown]
# ## Invariant sets (exact identities)

# %%
for key, row in invariance_table().items():
    if key.startswith("d3"):
        show(f"{key}", row)

# %%
for row in coordination_table():
    if row["dim"] == 3:
        print(row)

# %%
elapsed = time.perf_counter() - start
print(f"derivation_d3 finished in {elapsed:.1f} s")
assert all(all(v.values()) for k, v in invariance_table().items() if k.startswith("d3"))
