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
# # FPA with random principal axes in d = 3: is the drift away from FPA real?
#
# The default scan found d = 3 ``fpa_random_axes`` drifting away from FPA at about +0.06 per
# generation in log median distance (pool-check ok).  Here the same rate is measured across
# population sizes N, schedules (alternating, random_axis, random_direction), isotropic noise
# eps and the lattice mode (independent inputs); d = 2 is the control.  A drift that does not
# depend on N, schedule or mode is a property of the map; one that changes with N is a pool
# artefact.
#
# Run: `python studies/fpa_axes_drift.py [--fast|--full]`.

# %%
import numpy as np
from _common import Study, fmt, mean_se, plt

import rgflow
from rgflow import pool as pl
from rgflow import scan

study = Study("fpa_axes_drift", "d=3 fpa_random_axes drift vs N, schedule and mode")
EPS = study.pick((0.01, 0.1), (0.01, 0.1))
NS = study.pick((4096, 16384), (4096, 16384, 65536, 262144))
SCHEDULES = ("alternating", "random_axis", "random_direction")
GENERATIONS = 12
REPLICAS = study.pick(3, 4)
LATTICE = {3: study.pick((2**12,), (2**15, 2**18)), 2: study.pick((2**12,), (2**16,))}
MEDIAN = int(np.flatnonzero(pl.QUANTILES == 0.5)[0])


# %%
def measure(dim, eps, n, schedule, mode, seed, generations):
    res = rgflow.run_pool(dim, "fpa_random_axes", n, generations, seed=seed, schedule=schedule,
                          mode=mode, isotropic=0.0, eps=eps)
    dist = res.stats["distance_fpa"].values[:, MEDIAN]
    return scan.log_slope(dist), dist


cases = {}
curves = {}
for dim in (3, 2):
    for eps in EPS:
        configs = [("pool", n, s) for n in (NS if dim == 3 else NS[:1]) for s in
                   (SCHEDULES if dim == 3 else ("alternating",))]
        configs += [("lattice", n, "alternating") for n in LATTICE[dim]]
        for mode, n, schedule in configs:
            gens = GENERATIONS if mode == "pool" else min(
                GENERATIONS, pl.max_lattice_generations(dim, n) - 3)
            runs = [measure(dim, eps, n, schedule, mode, 11 + 97 * r, gens)
                    for r in range(REPLICAS)]
            slopes = [r[0] for r in runs]
            # late slope: second half of the generations (after transients)
            late = [scan.log_slope(r[1][gens // 2:]) for r in runs]
            key = f"d{dim}|eps={eps}|{mode}|N={n}|{schedule}"
            cases[key] = {"dim": dim, "eps": eps, "mode": mode, "n": n, "schedule": schedule,
                          "generations": gens, "replicas": REPLICAS,
                          "drift": mean_se(slopes), "drift_late": mean_se(late),
                          "distance_initial": mean_se([r[1][0] for r in runs]),
                          "distance_final": mean_se([r[1][-1] for r in runs])}
            curves[key] = np.mean([r[1] for r in runs], axis=0)
            c = cases[key]
            print(f"{key:48s} drift {fmt(c['drift'])} late {fmt(c['drift_late'])}  "
                  f"dist {fmt(c['distance_initial'])} -> {fmt(c['distance_final'])}")

# %%
pyplot = plt()
fig, ax = pyplot.subplots(figsize=(5.5, 3.4))
for key, y in curves.items():
    if key.startswith("d3") and f"eps={EPS[-1]}" in key:
        ax.semilogy(y, lw=1, label=key.split("|", 2)[2])
ax.set_xlabel("generation")
ax.set_ylabel(f"median distance to FPA (d=3, eps={EPS[-1]})")
ax.legend(fontsize=5)
fig.tight_layout()
study.save_figure(fig, "distance")

# %%
d3 = {k: v for k, v in cases.items() if v["dim"] == 3}
by_eps = {}
for eps in EPS:
    sel = [v for v in d3.values() if v["eps"] == eps]
    drifts = np.array([v["drift"]["mean"] for v in sel])
    ses = np.array([v["drift"]["se"] for v in sel])
    pool_alt = [v for v in sel if v["mode"] == "pool" and v["schedule"] == "alternating"]
    lat = [v for v in sel if v["mode"] == "lattice"]
    by_eps[str(eps)] = {
        "drift_min": float(drifts.min()), "drift_max": float(drifts.max()),
        "max_se": float(np.nanmax(ses)),
        "pool_alternating_by_n": {str(v["n"]): v["drift"] for v in pool_alt},
        "lattice": {str(v["n"]): v["drift"] for v in lat},
        "by_schedule_largest_n": {v["schedule"]: v["drift"] for v in sel
                                  if v["mode"] == "pool" and v["n"] == max(NS)},
    }
parts = []
for eps, b in by_eps.items():
    pa = ", ".join(f"N={n}: {fmt(d, 2)}" for n, d in b["pool_alternating_by_n"].items())
    sc = ", ".join(f"{s}: {fmt(d, 2)}" for s, d in b["by_schedule_largest_n"].items())
    la = ", ".join(f"lattice N={n}: {fmt(d, 2)}" for n, d in b["lattice"].items())
    parts.append(f"eps={eps}: pool alternating {pa}; schedules at N={max(NS)} {sc}; {la}")
d2 = [v for v in cases.values() if v["dim"] == 2 and v["mode"] == "pool"]
text = ("d=3 drift of log median distance to FPA per generation (fpa_random_axes, isotropic 0): "
        + " | ".join(parts) + " | d=2 control (pool): "
        + ", ".join(f"eps={v['eps']}: {fmt(v['drift'], 2)}" for v in d2))
positive = [b for b in by_eps.values() if b["drift_min"] > 0.03]
verdict = ("new: the d=3 drift away from FPA is real (positive for every N, schedule and in "
           "lattice mode)" if positive and len(positive) == len(by_eps) else
           "new: the d=3 drift depends on eps/N/schedule; see cases (not a uniform drift)")
summary = {"text": text, "verdict": verdict, "by_eps": by_eps}
print(text)
print(verdict)
study.write({"eps": EPS, "ns": NS, "schedules": SCHEDULES, "generations": GENERATIONS,
             "replicas": REPLICAS, "lattice": LATTICE},
            {"cases": cases, "summary": summary})
