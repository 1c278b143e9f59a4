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
# # How far the pool method can be trusted
#
# A pool of N members resamples its own members every generation, so after about log2 N
# generations the members share ancestors and the population is no longer a sample of
# independent blocks.  The lattice mode joins neighbours of a grid of independent cells and has
# no repeated ancestors.  Exact benchmark: ``fpa_random_axes`` in d = 2 (isotropic 0) has
# uniformly random principal axes; ``t = tan 2 theta = b / (sqrt2 a)`` of ``q = (a, -a, b)`` is
# standard Cauchy, and this law is an exact fixed law of the join (Cauchy is stable under
# averaging, and the uniform-axis law is the FPA slice of an angular central Gaussian law).  The
# distortion is the KS distance of the population's ``t`` from the standard Cauchy law,
# compared with the KS of N independent draws (its 95 % point is about 1.36 / sqrt N).
# "Supported generations" g*(N): the last generation before the replica-mean KS exceeds
# 3 x 1.36 / sqrt N.
#
# Run: `python studies/pool_trust.py [--fast|--full]`.
# Time: 69 s in full mode (`elapsed_s` in the provenance of the committed result,
# commit 1083560, on the 2-core vm).

# %%
import numpy as np
from _common import Study, fmt, mean_se, plt
from scipy import stats

import rgflow

study = Study("pool_trust", "pool method: distortion of an exact fixed law vs N")
NS = study.pick((2**10, 2**12), (2**10, 2**12, 2**14, 2**16, 2**18))
GENERATIONS = study.pick(16, 40)
REPLICAS = study.pick(3, 4)
LATTICE_N = study.pick(2**12, 2**18)


# %%
def ks_series(n, mode, seed, generations):
    out, chi_max = [], []

    def collect(_g, rows):
        r = rows.reshape(-1, 3)
        t = r[:, 2] / (np.sqrt(2.0) * r[:, 0])
        out.append(stats.kstest(t, "cauchy").statistic)
        chi_max.append(float(np.max(np.abs(r[:, 0] + r[:, 1]))))

    rgflow.run_pool(2, "fpa_random_axes", n, generations, seed=seed, mode=mode,
                    on_generation=collect)
    return np.array(out), max(chi_max)


def supported(ks, n):
    limit = 3 * 1.36 / np.sqrt(n)
    over = np.flatnonzero(ks > limit)
    return int(over[0] - 1) if over.size else len(ks) - 1


pool = {}
series = {}
for n in NS:
    runs = [ks_series(n, "pool", 31 + r, GENERATIONS) for r in range(REPLICAS)]
    ks = np.array([r[0] for r in runs])
    g_star = [supported(k, n) for k in ks]
    pool[n] = {
        "ks_series_mean": ks.mean(axis=0),
        "ks_iid_95": 1.36 / np.sqrt(n),
        "supported_generations": mean_se(g_star),
        "supported_generations_replicas": g_star,
        "supported_over_log2n": float(np.mean(g_star) / np.log2(n)),
        "generations_to_ks_0.1": mean_se([int(np.argmax(k > 0.1)) if np.any(k > 0.1)
                                          else len(k) for k in ks]),
        "ks_final": mean_se(ks[:, -1]),
        "max_trace_residual": max(r[1] for r in runs),
    }
    series[n] = ks.mean(axis=0)
    print(f"N=2^{int(np.log2(n))}: g* = {fmt(pool[n]['supported_generations'])} "
          f"(log2 N = {np.log2(n):.0f}), KS > 0.1 at {fmt(pool[n]['generations_to_ks_0.1'])}, "
          f"KS final {fmt(pool[n]['ks_final'])}, "
          f"iid 95% {1.36 / np.sqrt(n):.3g}, trace residual {pool[n]['max_trace_residual']:.1e}")

# %% [markdown]
# ## Lattice mode: independent inputs, no repeated ancestors (the sample halves each step)

# %%
lat_gens = int(np.log2(LATTICE_N)) - 6  # keep >= 64 cells
lat = [ks_series(LATTICE_N, "lattice", 71 + r, lat_gens)[0] for r in range(REPLICAS)]
lat = np.array(lat)
cells = LATTICE_N / 2.0 ** np.arange(lat_gens + 1)
lattice = {
    "n": LATTICE_N, "generations": lat_gens,
    "ks_series_mean": lat.mean(axis=0),
    "ks_over_iid95": lat.mean(axis=0) / (1.36 / np.sqrt(cells)),
    "max_ks_over_iid95": float(np.max(lat.mean(axis=0) / (1.36 / np.sqrt(cells)))),
}
print("lattice KS / iid 95%:", np.round(lattice["ks_over_iid95"], 2))

# %%
logs = np.log2(np.array(NS, dtype=float))
gs = np.array([pool[n]["supported_generations"]["mean"] for n in NS])
g01 = np.array([pool[n]["generations_to_ks_0.1"]["mean"] for n in NS])
slope, intercept = np.polyfit(logs, gs, 1) if len(NS) > 1 else (np.nan, np.nan)
slope01, intercept01 = np.polyfit(logs, g01, 1) if len(NS) > 1 else (np.nan, np.nan)
pyplot = plt()
fig, ax = pyplot.subplots(figsize=(5, 3.2))
for n, s in series.items():
    ax.semilogy(s, label=f"pool N=2^{int(np.log2(n))}", lw=1)
    ax.axhline(1.36 / np.sqrt(n), lw=0.5, ls=":", color="gray")
ax.semilogy(lattice["ks_series_mean"], "k--", label=f"lattice N=2^{int(np.log2(LATTICE_N))}")
ax.set_xlabel("generation")
ax.set_ylabel("KS distance of tan 2theta from Cauchy")
ax.legend(fontsize=6)
fig.tight_layout()
study.save_figure(fig, "cauchy_ks")

# %%
text = ("d=2 fpa_random_axes, exact fixed law (t = tan 2theta standard Cauchy): generations "
        "before the pool's KS exceeds 3x the iid 95% level: " + ", ".join(
            f"N=2^{int(np.log2(n))}: {fmt(pool[n]['supported_generations'], 3)}" for n in NS)
        + f"; fit g* = {slope:.2f} log2 N + {intercept:.1f}; KS reaches 0.1 after " + ", ".join(
            f"{fmt(pool[n]['generations_to_ks_0.1'], 3)}" for n in NS)
        + " generations; the final KS ("
        + ", ".join(f"{fmt(pool[n]['ks_final'], 2)}" for n in NS)
        + ") shows the population collapsing towards a point. Lattice mode (independent inputs) "
        f"stays within {lattice['max_ks_over_iid95']:.2f}x the iid 95% level.")
text += f" Fit of the KS > 0.1 generation: {slope01:.2f} log2 N {intercept01:+.1f}."
summary = {
    "text": text,
    "verdict": (f"new: the pool distorts an exact Cauchy-tailed fixed law detectably after about "
                f"{np.mean(gs):.0f} generations whatever N (fit slope {slope:.2f} per log2 N), "
                f"and grossly (KS > 0.1) after about {slope01:.1f} log2 N {intercept01:+.0f} "
                "generations, ending near a point (shared ancestors); lattice mode with "
                "independent inputs shows no distortion"),
    "fit_slope": slope, "fit_intercept": intercept,
    "fit_slope_ks_0.1": slope01, "fit_intercept_ks_0.1": intercept01,
}
print(text)
study.write({"ns": NS, "generations": GENERATIONS, "replicas": REPLICAS,
             "lattice_n": LATTICE_N, "criterion": "KS > 3 * 1.36 / sqrt(N)"},
            {"pool": {str(k): v for k, v in pool.items()}, "lattice": lattice,
             "summary": summary})
