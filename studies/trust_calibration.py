# %% [markdown]
# # The trust criterion calibrated on laws the map keeps exactly
#
# ``rgflow.trust`` ends a pool run's trusted horizon at the shortest of the N vs N/4 distance
# check, the N vs N/4 law check (every quantile of chart spread and chi) and, for heavy-tailed
# laws, the genealogy bound (``N_eff >= N_EFF_MIN`` effective independent draws).  Here it is
# checked on three laws known exactly in d = 2: the Cauchy axis law of ``fpa_random_axes``
# (isotropic 0, eps 0: an exact fixed law), the angular central Gaussian law of the
# ``gaussian`` ensemble (exactly invariant under one join with fresh parents) and narrow
# ``near_fpa`` clouds (chart width exactly ``2^(-g/2)``).  For each law and N: the horizon
# (N and N/4, the scan's 4 replicas) against the departure generation of the pool's law from
# the exact one (``rgflow.trust.departure_generation`` over 8 replicas).  The mechanism: the
# replica scatter of the log median chart spread of the Cauchy law against ``1 / sqrt N_eff``
# and the unshared ancestry fraction of member pairs (``rgflow.pool.genealogy``).
#
# Run: `python studies/trust_calibration.py [--fast|--full]`.

# %%
import numpy as np
from _common import Study, plt

from rgflow import trust
from rgflow.pool import genealogy, run_pool
from rgflow.pool.statistics import QUANTILES

study = Study("trust_calibration", "trust criterion vs exactly known laws")
NS = study.pick((4096,), (4096, 16384, 65536, 262144))
REPLICAS = 8
CHECK_REPLICAS = 4
LAWS = {  # name: (ensemble, parameters, generations, observables with an exact law)
    "cauchy_axis": ("fpa_random_axes", {"isotropic": 0.0, "eps": 0.0}, 32, ("chart_spread",)),
    "angular_gaussian": ("gaussian", {}, study.pick(40, 48), ("chart_spread", "chi")),
    "narrow_cloud": ("near_fpa", {"eps": 1e-3, "isotropic": 0.0}, 40, ("chart_spread",)),
}
LEVELS = [int(np.flatnonzero(np.isclose(QUANTILES, q))[0]) for q in trust.LAW_QUANTILES]
MEDIAN = int(np.flatnonzero(np.isclose(QUANTILES, 0.5))[0])


def runs(law, n, replicas, seed0):
    ensemble, params, generations, _ = LAWS[law]
    out = []
    for r in range(replicas):
        ds = run_pool(2, ensemble, n, generations, seed=seed0 + 7919 * r, **params).stats
        out.append({v: ds[v].values for v in ("chart_spread", "chi")})
    return out


def log_law(law, rs):
    series = []
    for name in LAWS[law][3]:
        for k in LEVELS:
            x = np.log(np.array([r[name][:, k] for r in rs]))
            if law == "narrow_cloud":  # the exact width is 2^(-g/2) times that of g = 0
                x = x + 0.5 * np.log(2.0) * np.arange(x.shape[1])
            series.append(x)
    return series


# %%
table = {}
mechanism = {}
for law in LAWS:
    for n in NS:
        full = runs(law, n, REPLICAS, seed0=11 + n)
        quarter = runs(law, n // 4, CHECK_REPLICAS, seed0=23 + n)
        horizon = trust.trust_horizon(full[:CHECK_REPLICAS], quarter, n)
        departure = trust.departure_generation(log_law(law, full))
        generations = LAWS[law][2]
        table[f"{law}|N={n}"] = {
            "law": law, "n": n, "generations": generations,
            "trusted": horizon.trusted, "limited_by": horizon.limited_by,
            "trusted_distance_law_genealogy": [horizon.distance, horizon.law,
                                               horizon.genealogy],
            "tail_ratio": horizon.tail_ratio_max,
            "departure": departure if departure <= generations else None,
            "before_departure": horizon.trusted < departure,
        }
        if law == "cauchy_axis":
            spread = np.log(np.array([r["chart_spread"][:, MEDIAN] for r in full]))
            _, _, n_eff = genealogy.ancestry_moments(n, generations)
            tracked = genealogy.tracked_ancestry(n, 3, min(generations, 24), members=16,
                                                 stop_below=0.01)
            mechanism[f"N={n}"] = {
                "median_chart_spread": np.exp(spread.mean(axis=0)),
                "replica_sd_log_spread": spread.std(axis=0, ddof=1),
                "inverse_sqrt_n_eff": 1.0 / np.sqrt(n_eff),
                "unshared_fraction": tracked["unshared_fraction"],
                "effective_ancestors": tracked["effective_ancestors"],
            }
        row = table[f"{law}|N={n}"]
        print(f"{law:17s} N={n:<7d} trusted {row['trusted']:3d} ({row['limited_by'] or 'run'})"
              f" departure {row['departure']}  before: {row['before_departure']}")

# %%
pyplot = plt()
fig, ax = pyplot.subplots(figsize=(5, 3.2))
for key, m in mechanism.items():
    (line,) = ax.semilogy(m["replica_sd_log_spread"], label=f"{key} replica sd", lw=1)
    ax.semilogy(m["inverse_sqrt_n_eff"], ":", color=line.get_color(), lw=0.8)
ax.set_xlabel("generation g")
ax.set_title("Cauchy axis law: scatter of log median spread (solid) vs 1/sqrt N_eff (dotted)",
             fontsize=7)
ax.legend(fontsize=6)
fig.tight_layout()
study.save_figure(fig, "mechanism")

# %%
summary = {
    "all_before_departure": all(r["before_departure"] for r in table.values()),
    "text": "; ".join(
        f"{k}: trusted {r['trusted']} ({r['limited_by'] or 'run length'}), departure "
        + (str(r["departure"]) if r["departure"] is not None else f"none in {r['generations']}")
        for k, r in table.items()
    ),
}
study.write(
    {"ns": NS, "replicas": REPLICAS, "check_replicas": CHECK_REPLICAS,
     "laws": {k: {"ensemble": v[0], "parameters": v[1], "generations": v[2],
                  "observables": v[3]} for k, v in LAWS.items()},
     "trust_rules": trust.TRUST_RULES},
    {"table": table, "mechanism": mechanism, "summary": summary},
)
