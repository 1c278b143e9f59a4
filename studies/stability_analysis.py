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
# # Stability of a disordered ensemble near the fixed-point classes
#
# Blocks are iid perturbations $\xi$ of a base constraint $Q^*$ in the chart centred at $Q^*$
# ($Q = Q^* + \xi N$).  One join: $\xi = (\xi'+\xi'')/2 + $ second order, so
# $m' = m + K_a : C$, $C' = C/2$.  Cycles x, y (d = 2) and x, y, z (d = 3); accumulated drift
# $= \frac{2^p}{2^p-1}\sum_k K_{a_k} : C_0 / 2^k$.
# Run as a script: `python studies/stability_analysis.py` (writes `studies/out/stability.json`).

# %%
import json
import pathlib
import time

from symbolic.notebook import show
from symbolic.stability import (
    accumulated_drift,
    cycle_drift,
    expand_join,
    stability_summary,
    standard_charts,
    symbolic_covariance,
)

start = time.perf_counter()

# %% [markdown]
# ## d = 2, complete: FPA point $q^* = (a, -a, b)$ (symbolic) and the pressureless point

# %%
cov = symbolic_covariance(2)
for name in ("d2_pressureless", "d2_fpa"):
    ch = standard_charts()[name]
    print(f"--- {name}: coordinates {ch.coordinate_names()}, transverse "
          f"{[ch.coordinate_names()[k] for k in ch.transverse]}")
    for normal in (0, 1):
        exp = expand_join(ch, normal)
        show(f"{name} normal {'xy'[normal]}: linear part", exp.linear)
        show(f"{name} normal {'xy'[normal]}: drift K:C", exp.drift(cov))
    show(f"{name}: two-step (x then y) mean change", cycle_drift(ch, cov))
    show(f"{name}: accumulated drift over infinitely many steps", accumulated_drift(ch, cov))
t2 = time.perf_counter() - start
print(f"d = 2 stability analysis took {t2:.1f} s")

# %% [markdown]
# ## Summary (d = 2 and the d = 3 representative points) and verdicts

# %%
summary = stability_summary()
for name in ("d2_pressureless", "d2_fpa", "d3_pressureless", "d3_fpa"):
    print(f"--- {name} (transverse: {summary[name]['transverse_coordinates']})")
    for kind, res in summary[name]["types"].items():
        print(f"  {kind:10s} accumulated transverse drift: "
              f"{res.get('accumulated_transverse')}; {res['verdict']}")
# The confrontation with the paper's claims is computed from these numbers in
# studies/claims (rows P15, P16, P18 of studies/CLAIMS.md), not written here.

# %%
out = pathlib.Path(__file__).resolve().parent / "out" if "__file__" in globals() else (
    pathlib.Path("out"))
out.mkdir(parents=True, exist_ok=True)
(out / "stability.json").write_text(json.dumps(summary, indent=1))
print(f"wrote {out / 'stability.json'}")
print(f"stability_analysis finished in {time.perf_counter() - start:.1f} s")
