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
# # Where generic broad ensembles flow: a point, or a non-trivial fixed distribution?
#
# Paper: "we are not assured to have exhausted the fixed points".  The symbolic analysis found
# that in d = 2 every angular central Gaussian law (``q_M`` a centred Gaussian vector) is an
# exact fixed *distribution*; the ``gaussian`` ensemble is one of them.  Here broad ensembles
# are iterated to the asymptotic regime (d = 2: 60 generations, d = 3: 120) with the
# axis-aligned (``alternating``) and the isotropic (``random_direction``) schedule:
# ``gaussian``; ``fpa_random_axes`` with a broad isotropic part; random-frame FPA
# (``fpa_random_axes`` with no isotropic part: exactly traceless, disordered frames); and a
# broad ``near_pressureless`` cloud (eps = 0.5).  A distribution that has stopped moving has
# KS(chi at g, chi at g + d) at the level of two independent replicas at the same generation
# (the noise floor); a flow to a point has a 10-90 % spread of chi that shrinks to zero.
# The verdict is ``rgflow.verdicts.law_verdict`` (a named view of the one rate rule, applied to
# the growth rate of the width); the growth rates of the same laws are in the table of
# ``stability_spectrum.py`` (part E), which rows P19n read.
# Every case also runs at N/4: the generations up to which the N and N/4 chi medians agree
# (``rgflow.verdicts.trusted_horizon``) are the ones the pool supports, and the verdict is
# read at that generation.  The landmark distances (``rgflow.verdicts``) say where each
# population ends: the FPA and pressureless sets and the axis-aligned special constraints.
#
# Run: `python studies/broad_flow.py [--fast|--full]`.
# Time: 407 s in full mode (`elapsed_s` in the provenance of the committed result,
# commit 1083560, on the 2-core vm).

# %%
import numpy as np
from _common import Study, fmt, ks_distance, mean_se, plt

import rgflow
from rgflow import representation as rep
from rgflow import trust
from rgflow import verdicts as vd
from rgflow.pool.result import QUANTILE_MEDIAN
from rgflow.pool.statistics import QUANTILES

study = Study("broad_flow", "broad ensembles: fixed distribution or point")
N = study.pick(2048, 65536)
GENERATIONS = {2: study.pick(20, 60), 3: study.pick(24, 120)}
DEGENERATE_GENERATIONS = study.pick(24, 30)
REPLICAS = study.pick(2, 4)
SAMPLE = study.pick(2048, 16384)
ENSEMBLES = {
    "gaussian": {},
    "fpa_random_axes(iso=0.3,eps=0.3)": {"isotropic": 0.3, "eps": 0.3},
    "fpa_random_axes(iso=0,eps=0)": {"isotropic": 0.0, "eps": 0.0},
    "near_pressureless(eps=0.5)": {"eps": 0.5},
}
SCHEDULES = ("alternating", "random_direction")


# %%
def generations_of(dim, ensemble, schedule):
    """The run length of one case.  Exactly traceless random-frame ensembles in d = 3 with
    axis-aligned normals approach the lab-aligned FPA point, where axis joins are degenerate
    and the first-principles join (an SVD per pair) dominates the cost: they run
    ``DEGENERATE_GENERATIONS`` only (fpa_axes_drift.py covers the same flow at eps = 0.01 to
    120 generations)."""
    if dim == 3 and schedule == "alternating" and ensemble == "fpa_random_axes(iso=0,eps=0)":
        return min(GENERATIONS[dim], DEGENERATE_GENERATIONS)
    return GENERATIONS[dim]


def chi_samples(dim, ensemble, params, schedule, seed, n):
    samples, landmarks = [], []

    def collect(_g, rows):
        flat = rows.reshape(-1, *rows.shape[-2:])
        samples.append(rep.isotropic_fraction_rows(flat[:SAMPLE]))
        marks = vd.landmark_medians(flat[:: max(1, flat.shape[0] // 2048)], dim, None,
                                    orthonormal=True)
        landmarks.append([marks[k] for k in vd.point_landmarks(dim)])

    name = ensemble.split("(")[0]
    res = rgflow.run_pool(dim, name, n, generations_of(dim, ensemble, schedule), seed=seed,
                          schedule=schedule,
                          on_generation=collect, **params)
    return np.array(samples), res.stats, np.array(landmarks)


cases = {}
curves = {}
MEDIAN = QUANTILE_MEDIAN
for dim in (2, 3):
    for ensemble, params in ENSEMBLES.items():
        for schedule in SCHEDULES:
            G = generations_of(dim, ensemble, schedule)
            reps = [chi_samples(dim, ensemble, params, schedule, 100 + r, N)
                    for r in range(REPLICAS)]
            quarter = [chi_samples(dim, ensemble, params, schedule, 500 + r, N // 4)[1]
                       for r in range(REPLICAS)]
            chis = [r[0] for r in reps]
            # generations the pool supports: N and N/4 chi medians agree (rgflow.verdicts)
            # on chi (unless it sits at rounding level: exactly traceless ensembles) and on the
            # median distance to the median constraint (gauge-free, sees the frames too)
            def log_median(stats_list, name):
                return np.log(np.maximum([st[name].values[:, MEDIAN] for st in stats_list],
                                         1e-300))

            full_stats = [r[1] for r in reps]
            trusted = vd.trusted_horizon(log_median(full_stats, "distance_median"),
                                         log_median(quarter, "distance_median"))
            if np.median([st["chi"].values[:, MEDIAN] for st in full_stats]) > 1e-12:
                trusted = min(trusted, vd.trusted_horizon(log_median(full_stats, "chi"),
                                                          log_median(quarter, "chi")))
            # the whole-law criterion (rgflow.trust): law check over the quantiles of chart
            # spread and chi, and the genealogy bound of heavy-tailed laws
            law_runs = [{"chart_spread": st["chart_spread"].values, "chi": st["chi"].values}
                        for st in full_stats]
            law_quarter = [{"chart_spread": st["chart_spread"].values, "chi": st["chi"].values}
                           for st in quarter]
            horizon = trust.trust_horizon(law_runs, law_quarter, N)
            trusted_distance = trusted
            trusted = min(trusted, horizon.trusted)
            lag = dim
            ks_lag = np.array([[ks_distance(c[g], c[g + lag]) for g in range(G + 1 - lag)]
                               for c in chis])
            ks_noise = np.array([ks_distance(chis[0][g], chis[1][g]) for g in range(G + 1)])
            ks_from_start = np.array([[ks_distance(c[0], c[g]) for g in range(G + 1)]
                                      for c in chis])
            q = np.array([[np.quantile(c[g], [0.1, 0.5, 0.9]) for g in range(G + 1)]
                          for c in chis])  # (R, G+1, 3)
            end = max(trusted, lag + 3)  # read the verdict at the last trusted generation
            tail = slice(end - lag - 2, end - lag + 1)
            noise_level = float(np.mean(ks_noise[end - 2: end + 1]))
            late_ks = mean_se(ks_lag[:, tail].mean(axis=1))
            spread0 = mean_se(q[:, 0, 2] - q[:, 0, 0])
            spread = mean_se(q[:, end, 2] - q[:, end, 0])
            ratio = late_ks["mean"] / max(noise_level, 1e-12)
            # the population's own width: median distance to its median constraint
            width = mean_se([st["distance_median"].values[end, MEDIAN] for st in full_stats])
            width_slope = mean_se(vd.window_slopes(
                log_median(full_stats, "distance_median"), max(0, end - 2 * lag * 3), end))
            chi_degenerate = spread["mean"] < 1e-12  # every member on the FPA set
            # the verdict is rgflow.verdicts.law_verdict (rule LAW_VERDICT_RULE): a named view
            # of rate_verdict on the width's late log-slope; the KS test of the chi law only
            # where chi is not degenerate (every member on the FPA set: KS blind)
            verdict = vd.law_verdict(
                width_slope["mean"], width_slope["se"] if width_slope["se"] else np.nan,
                width_final=width["mean"],
                ks_over_noise=None if chi_degenerate else ratio,
                trusted=trusted >= lag + 3)
            marks = np.mean([r[2] for r in reps], axis=0)  # (G+1, landmark)
            names = list(vd.point_landmarks(dim))
            dist_sets = {
                "fpa_set": mean_se([r[1]["distance_fpa"].values[end, MEDIAN] for r in reps]),
                "pressureless_set": mean_se(
                    [r[1]["distance_pressureless"].values[end, MEDIAN] for r in reps]),
            }
            key = f"d{dim}|{ensemble}|{schedule}"
            cases[key] = {
                "dim": dim, "ensemble": ensemble, "schedule": schedule, "n": N,
                "generations": G, "trusted_generations": trusted, "verdict_generation": end,
                "trust": {"distance_and_chi": trusted_distance, "law": horizon.law,
                          "genealogy": horizon.genealogy, "heavy_tailed": horizon.heavy_tailed,
                          "tail_ratio": horizon.tail_ratio_max,
                          "limited_by": horizon.limited_by if horizon.trusted < trusted_distance
                          else "distance_and_chi" if trusted_distance < G else "",
                          "beyond": trust.beyond_horizon(dim, N, trusted, G)},
                # the per-generation series the verdict rests on (replica means)
                "series": {
                    "chi_quantiles": np.mean([st["chi"].values for st in full_stats], axis=0),
                    "chart_spread_quantiles": np.mean(
                        [st["chart_spread"].values for st in full_stats], axis=0),
                    "distance_median": np.mean(
                        [st["distance_median"].values for st in full_stats], axis=0),
                    "quantile_levels": QUANTILES,
                },
                "replicas": REPLICAS, "sample": SAMPLE, "lag": lag,
                "ks_lag_late": late_ks, "ks_noise_late": noise_level,
                "ks_lag_over_noise": ratio,
                "ks_lag_series_mean": ks_lag.mean(axis=0),
                "ks_noise_series": ks_noise,
                "ks_from_generation0_final": mean_se(ks_from_start[:, end]),
                "chi_quantiles_initial": q[:, 0].mean(axis=0),
                "chi_quantiles_final": q[:, end].mean(axis=0),
                "chi_median_final": mean_se(q[:, end, 1]),
                "chi_spread_initial": spread0, "chi_spread_final": spread,
                "width_final": width, "width_late_slope": width_slope,
                "landmark_final": {**{k: float(marks[end, i]) for i, k in enumerate(names)},
                                   **{k: v["mean"] for k, v in dist_sets.items()}},
                "nearest_point": names[int(np.argmin(marks[end]))],
                "verdict": verdict,
            }
            curves[key] = (ks_lag.mean(axis=0), ks_noise, ks_from_start.mean(axis=0))
            c = cases[key]
            print(f"{key:55s} trusted {trusted}/{G}: KS(g,g+{lag}) {fmt(late_ks)} noise "
                  f"{noise_level:.3g} ratio {ratio:.2f}; chi q50 {fmt(c['chi_median_final'])}, "
                  f"spread {fmt(spread0)} -> {fmt(spread)}; nearest {c['nearest_point']} "
                  f"{c['landmark_final'][c['nearest_point']]:.2g} => {verdict}")

# %%
pyplot = plt()
fig, axes = pyplot.subplots(1, 2, figsize=(8, 3.2), sharey=True)
for key, (ks_lag, ks_noise, _ks0) in curves.items():  # noqa: B007
    ax = axes[int(key[1]) - 2]
    (line,) = ax.semilogy(ks_lag, label=key.split("|", 1)[1], lw=1)
    ax.semilogy(ks_noise, ":", color=line.get_color(), lw=0.8)
for ax, dim in zip(axes, (2, 3), strict=True):
    ax.set_title(f"d = {dim}: KS(chi_g, chi_g+d) (solid), replica noise (dotted)", fontsize=7)
    ax.set_xlabel("generation g")
axes[0].legend(fontsize=6)
fig.tight_layout()
study.save_figure(fig, "ks")

# %%
g2 = cases["d2|gaussian|alternating"]
parts = []
for key, c in cases.items():
    parts.append(f"{key}: trusted to g={c['trusted_generations']} of {c['generations']}, "
                 f"KS(g,g+d)/noise {c['ks_lag_over_noise']:.2f}, chi median "
                 f"{fmt(c['chi_median_final'], 2)}, 10-90% spread {fmt(c['chi_spread_final'], 2)}, "
                 f"width {fmt(c['width_final'], 2)}"
                 f", nearest {c['nearest_point']} {c['landmark_final'][c['nearest_point']]:.2g}"
                 f" -> {c['verdict']}")
verdicts = {c["verdict"] for c in cases.values()}
by_verdict = {v: sorted(k for k, c in cases.items() if c["verdict"] == v) for v in verdicts}
summary = {
    "text": (f"N={N} (and N/4 for the pool check), d=2: {GENERATIONS[2]} generations, d=3: "
             f"{GENERATIONS[3]}, {REPLICAS} replicas; each verdict read at the last generation "
             "the pool supports. " + "; ".join(parts)),
    "by_verdict": by_verdict,
    "d2_gaussian_ks_from_start": g2["ks_from_generation0_final"],
    "d2_gaussian_ks_noise": g2["ks_noise_late"],
    "cases_short": {k: {"verdict": c["verdict"], "trusted": c["trusted_generations"],
                        "generations": c["generations"], "nearest": c["nearest_point"],
                        "nearest_distance": c["landmark_final"][c["nearest_point"]],
                        "chi_median": c["chi_median_final"],
                        "chi_spread": c["chi_spread_final"], "width": c["width_final"]}
                    for k, c in cases.items()},
}
print(summary["by_verdict"])
study.write({"n": N, "generations": GENERATIONS, "replicas": REPLICAS, "sample": SAMPLE,
             "ensembles": ENSEMBLES, "schedules": SCHEDULES, "verdict_rule": vd.LAW_VERDICT_RULE},
            {"cases": cases, "summary": summary})
