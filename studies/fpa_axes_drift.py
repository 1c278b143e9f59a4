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
# # FPA with random principal axes in d = 3: where does the drift away from FPA go?
#
# Over its first 12 generations the default scan saw d = 3 ``fpa_random_axes`` drift away from
# FPA at about +0.06 per generation in log median distance.  A slope over a short window is a
# transient until shown otherwise, so here the same ensembles run to the asymptotic regime
# (120 generations with axis-aligned joining normals, 240 with oblique ones, which settle
# later) with replicas, the finite-pool check (N/4) and three population sizes, through the
# scan API (``rgflow.scan.run_scan``), whose verdicts follow the rules of ``rgflow.verdicts``
# (trusted horizon, early / previous / late windows, turnovers, landmark distances).  The
# lattice mode (independent inputs, no shared ancestors) reaches only ``3 log2 L - 6``
# generations, so it can test the early drift but not the asymptotics.  d = 2 is the control.
#
# Run: `python studies/fpa_axes_drift.py [--fast|--full]`.

# %%
import numpy as np
from _common import Study, fmt, plt, scan_cases

from rgflow.scan import run as scan_run

study = Study("fpa_axes_drift", "d=3 fpa_random_axes: transient drift, asymptotics, landmarks")
EPS = (0.01, 0.1)
NS = study.pick((1024,), (4096, 16384, 65536))
AXIS_SCHEDULES = ("alternating", "random_axis")
OBLIQUE_SCHEDULES = ("random_direction",)
GENERATIONS = {"axis": study.pick(40, 120), "oblique": study.pick(40, 240),
               "d2": study.pick(40, 60)}
REPLICAS = study.pick(3, 4)
LATTICE_N = study.pick(2**9, 2**18)

common = {"ensembles": ["fpa_random_axes"], "eps": list(EPS), "offset": [0.0],
          "replicas": REPLICAS, "workers": 1, "seed": 11}
runs = {
    "axis": scan_run.run_scan(dims=[3], n=list(NS), schedules=list(AXIS_SCHEDULES),
                          generations=GENERATIONS["axis"], **common),
    "oblique": scan_run.run_scan(dims=[3], n=list(NS), schedules=list(OBLIQUE_SCHEDULES),
                             generations=GENERATIONS["oblique"], **common),
    "lattice": scan_run.run_scan(dims=[3], n=[LATTICE_N], modes=["lattice"], generations="auto",
                             **common),
    "d2": scan_run.run_scan(dims=[2], n=[NS[-1]], schedules=["alternating", "random_direction"],
                        generations=GENERATIONS["d2"], **common),
}
cases = {}
for group, ds in runs.items():
    for label, case in scan_cases(ds).items():
        case["group"] = group
        cases[label] = case
        print(f"{label:55s} {case['verdict']:>12s}  early {fmt(case['slope_early'], 2)}  late "
              f"{fmt(case['slope_late'], 2)}  turnover g={case['turnover_generation']}  "
              f"nearest {case['landmark_nearest']} "
              f"{case['landmark_final'].get(case['landmark_nearest'], float('nan')):.2g}  "
              f"chi {fmt(case['chi_median_final'], 2)}")

# %%
pyplot = plt()
fig, axes = pyplot.subplots(1, 2, figsize=(8, 3.2), sharey=True)
for case in cases.values():
    if case["dim"] != 3 or case["mode"] != "pool" or case["n"] != max(NS):
        continue
    ax = axes[EPS.index(case["eps"])]
    ax.plot(np.exp(case["curve_distance_set"]), lw=1, label=case["schedule"])
    if np.isfinite(case["turnover_generation"]):
        ax.axvline(case["turnover_generation"], lw=0.5, ls=":", color="0.5")
for ax, eps in zip(axes, EPS, strict=True):
    ax.set_yscale("log")
    ax.set_xlabel("generation")
    ax.set_title(f"d = 3 fpa_random_axes, eps = {eps}, N = {max(NS)}", fontsize=8)
axes[0].set_ylabel("median distance to the FPA set")
axes[0].legend(fontsize=7)
fig.tight_layout()
study.save_figure(fig, "distance")


# %% [markdown]
# ## Summary: computed from the cases by stated rules
#
# Per group (axis-aligned pool, oblique pool, lattice, d = 2): the set of verdicts over every
# N and eps; the early-window slope range (what a 12-generation fit sees); the turnover
# generations; the nearest named constraint at the end and its distance.

# %%
def group_summary(name):
    sel = [c for c in cases.values() if c["group"] == name]
    early = [c["slope_early"]["mean"] for c in sel]
    turns = [c["turnover_generation"] for c in sel if np.isfinite(c["turnover_generation"])]
    nearest = sorted({c["landmark_nearest"] for c in sel})
    return {
        "verdicts": sorted({c["verdict"] for c in sel}),
        "asymptotic_all": all(c["asymptotic"] for c in sel),
        "n_cases": len(sel),
        "early_slope_range": [min(early), max(early)],
        "late_slope_range": [min(c["slope_late"]["mean"] for c in sel),
                             max(c["slope_late"]["mean"] for c in sel)],
        "turnover_range": [min(turns), max(turns)] if turns else None,
        "n_turnovers": len(turns),
        "nearest": nearest,
        "lab_fpa_final_range": [min(c["landmark_final"]["lab_fpa"] for c in sel),
                                max(c["landmark_final"]["lab_fpa"] for c in sel)],
        "fpa_set_final_range": [min(c["landmark_final"]["fpa_set"] for c in sel),
                                max(c["landmark_final"]["fpa_set"] for c in sel)],
        "chi_final_range": [min(c["chi_median_final"]["mean"] for c in sel),
                            max(c["chi_median_final"]["mean"] for c in sel)],
        "generations": sorted({c["generations"] for c in sel}),
        "ns": sorted({c["n"] for c in sel}),
        "schedules": sorted({c["schedule"] for c in sel}),
    }


summary = {name: group_summary(name) for name in runs}
for name, s in summary.items():
    print(name, s)
study.write({"eps": EPS, "ns": NS, "axis_schedules": AXIS_SCHEDULES,
             "oblique_schedules": OBLIQUE_SCHEDULES, "generations": GENERATIONS,
             "replicas": REPLICAS, "lattice_n": LATTICE_N},
            {"cases": {k: {kk: vv for kk, vv in v.items() if kk != "curve_distance_set"}
                       for k, v in cases.items()},
             "summary": summary})
