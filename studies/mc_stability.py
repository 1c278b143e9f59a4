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
# # Monte Carlo stability of the pressureless and FPA classes, d = 2 and d = 3
#
# Paper: pressureless fixed points are "linearly stable to fluctuations in d = 2, by both
# analytic calculations and numerical investigation"; FPA fixed points "can be neutrally stable
# with respect to the perturbation of small isotropic parts ... by analytic calculations in
# d = 2 and with numerical indications in d = 3".
#
# **Part A** (quantitative test of the exact second-order recursion of ``symbolic.stability``):
# blocks are drawn *in the symbolic chart* centred at the base point, ``Q = Q* + xi N`` with
# ``xi ~ eps N(0, C)`` (``C`` the unit covariance of one perturbation type) and iterated with
# ``rgflow.run_pool`` (pool and lattice modes).  The measured mean of the transverse chart
# coordinates is compared with ``m_g = eps^2 sum_k K_{a_k}:C / 2^k`` and the variance with
# ``eps^2 / 2^g``.  The initial population is antithetic (``xi`` and ``-xi``), so its sample
# mean is exactly zero; the pool's resampling still adds a noise of order ``eps / sqrt(N)``.
# A run with a non-zero initial mean offset tests "the mean offset persists".
#
# **Part B**: the toolkit's standard ensembles near_pressureless and near_fpa (pool, several N,
# and lattice mode), with the scan's rates: contraction of the chart spread (theory 1/sqrt 2)
# and the drift of the log median distance to the set.
#
# Run: `python studies/mc_stability.py [--fast|--full]`.

# %%
import numpy as np
import sympy as sp
from _common import Study, fmt, mean_se, plt, scan_cases

import rgflow
from rgflow import representation as rep
from rgflow.pool import statistics as pst
from rgflow.pool import step as pl
from rgflow.scan import fit as scan_fit
from rgflow.scan import run as scan_run
from symbolic.stability import expand_join, standard_charts

study = Study("mc_stability", "Monte Carlo stability vs the analytic recursion")
REPLICAS = study.pick(3, 4)
EPS_A = study.pick((0.1,), (0.05, 0.1))
N_POOL_A = study.pick((4096,), (16384, 65536))
GEN_A = {2: study.pick(12, 16), 3: study.pick(9, 12)}
LATTICE_N = {2: study.pick(2**12, 2**16), 3: study.pick(2**12, 2**15)}
MEDIAN = int(np.flatnonzero(pst.QUANTILES == 0.5)[0])

# %% [markdown]
# ## Part A: the symbolic charts, numerically

# %%
SUBS = {sp.Symbol("a", real=True): 1, sp.Symbol("b", real=True): 0}
CASES = {  # name: (chart, perturbation type, offset coordinate or None)
    "d2_pressureless": ("d2_pressureless", "all", None),
    "d2_pressureless_offset": ("d2_pressureless", "all", 1),
    "d2_fpa_isotropic": ("d2_fpa", "isotropic", None),
    "d3_pressureless": ("d3_pressureless", "transverse", None),
    "d3_fpa_isotropic": ("d3_fpa", "isotropic", None),
}


class NumericChart:
    """Float version of a ``symbolic.stability.CentredChart``."""

    def __init__(self, chart):
        self.dim = chart.dim
        self.base = np.array(chart.base.subs(SUBS), dtype=float)
        self.comp = np.array(chart.complement.subs(SUBS), dtype=float)
        self.qp = self.base.T @ np.linalg.inv(self.base @ self.base.T)
        self.np_ = self.comp.T @ np.linalg.inv(self.comp @ self.comp.T)
        self.transverse = list(chart.transverse)
        self.c, self.k = self.base.shape[0], self.comp.shape[0]

    def rows(self, xi):  # xi (N, c*k)
        return self.base + xi.reshape(-1, self.c, self.k) @ self.comp

    def coords(self, rows):  # rows (N, c, m) -> (N, c*k)
        a = rows @ self.qp
        b = rows @ self.np_
        return np.linalg.solve(a, b).reshape(rows.shape[0], -1)


def predicted_mean(chart, cov, generations):
    """Exact second-order mean of every chart coordinate after each join (x first)."""
    out, m = [np.zeros(chart.n_coords)], np.zeros(chart.n_coords)
    for g in range(generations):
        drift = expand_join(chart, g % chart.dim).drift(cov).subs(SUBS)
        m = m + np.array(drift, dtype=float).ravel() / 2**g
        out.append(m.copy())
    return np.array(out)


def run_case(name, eps, n, mode, seed):
    chart_name, kind, offset = CASES[name]
    chart = standard_charts()[chart_name]
    num = NumericChart(chart)
    from symbolic.stability import type_covariance

    cov = type_covariance(chart, kind)
    sd = np.sqrt(np.diag(np.array(cov, dtype=float)))
    rng = np.random.default_rng(seed)
    half = eps * rng.standard_normal((n // 2, chart.n_coords)) * sd
    xi = np.concatenate([half, -half])[rng.permutation(n)]  # antithetic: sample mean exactly 0
    if offset is not None:
        xi[:, offset] += eps
    p = rep.rows_to_p(num.rows(xi))
    dim = chart.dim
    generations = GEN_A[dim]
    if mode == "lattice":
        p = p.reshape(pl.lattice_shape(dim, n) + p.shape[1:])
        generations = min(generations, pl.max_lattice_generations(dim, n) - 4)
    means, medians, variances = [], [], []

    def collect(_g, rows):
        x = num.coords(rows.reshape(-1, *rows.shape[-2:]))
        means.append(x.mean(axis=0))
        medians.append(np.median(x, axis=0))
        variances.append(x.var(axis=0, ddof=1))

    res = rgflow.run_pool(dim, "from_array", n, generations, seed=seed, mode=mode,
                          population=p, on_generation=collect)
    pred = predicted_mean(chart, eps**2 * np.array(cov, dtype=float), generations)
    return {
        "mean": np.array(means), "median": np.array(medians), "var": np.array(variances),
        "predicted_mean": pred, "transverse": num.transverse,
        "contraction": scan_fit.contraction_of_run(
            res.stats["chart_spread"].values[:, MEDIAN], res.stats["parent_chart_spread"].values),
        "offset": offset,
    }


part_a = {}
examples = {}
for name, (_chart_name, _kind, offset) in CASES.items():
    dim = int(name[1])
    for eps in EPS_A:
        for mode, ns in (("pool", N_POOL_A), ("lattice", (LATTICE_N[dim],))):
            for n in ns:
                runs = [run_case(name, eps, n, mode, 1000 * r + 17) for r in range(REPLICAS)]
                tr = runs[0]["transverse"]
                pred = runs[0]["predicted_mean"][-1]
                # measured drift: final mean minus the generation-0 sample mean
                final = np.array([r["mean"][-1] - r["mean"][0] for r in runs])
                if offset is not None:
                    final[:, offset] += eps
                # variance ratio per step of the perturbed coordinates (theory 1/2)
                k0 = tr[0] if offset is None else offset
                var_ratio = [float(np.exp(np.mean(np.diff(np.log(r["var"][:, k0])))))
                             for r in runs]
                entry = {
                    "case": name, "eps": eps, "n": n, "mode": mode, "replicas": REPLICAS,
                    "generations": int(runs[0]["mean"].shape[0] - 1),
                    "coordinates": [f"xi[{k}]" for k in tr],
                    "predicted_final_transverse": [float(pred[k]) for k in tr],
                    "measured_final_transverse": [mean_se(final[:, k]) for k in tr],
                    "variance_ratio_per_step": mean_se(var_ratio),
                    "contraction_chart_spread": mean_se([r["contraction"] for r in runs]),
                }
                if offset is not None:
                    entry["offset_coordinate"] = f"xi[{offset}]"
                    entry["initial_offset"] = eps
                    entry["measured_final_offset"] = mean_se(final[:, offset])
                    entry["predicted_final_offset"] = float(eps + pred[offset])
                # ratio measured / predicted on the largest predicted transverse coordinate
                kmax = tr[int(np.argmax(np.abs([pred[k] for k in tr])))]
                if abs(pred[kmax]) > 0:
                    entry["ratio_measured_over_predicted"] = mean_se(final[:, kmax] / pred[kmax])
                part_a[f"{name}|eps={eps}|{mode}|N={n}"] = entry
                examples.setdefault(name, (runs[0], eps, mode, n))
                m = entry["measured_final_transverse"]
                print(f"{name:24s} eps={eps:<6g} {mode:7s} N={n:<6d} pred "
                      f"{np.round(entry['predicted_final_transverse'], 6)} meas "
                      f"{[fmt(x) for x in m]}  var ratio {fmt(entry['variance_ratio_per_step'])}"
                      f"  ratio {fmt(entry.get('ratio_measured_over_predicted', {'mean': 0}))}")

# %%
pyplot = plt()
fig, axes = pyplot.subplots(1, len(examples), figsize=(3.0 * len(examples), 3.0))
for ax, (name, (run, eps, mode, n)) in zip(axes, examples.items(), strict=True):
    for k in run["transverse"]:
        shift = (run["mean"][:, k] - run["mean"][0, k]) / eps**2
        ax.plot(shift, "o", ms=3, label=f"xi[{k}] measured")
        ax.plot(run["predicted_mean"][:, k] / eps**2, "-", lw=1, label=f"xi[{k}] theory")
    ax.set_title(f"{name}\neps={eps} {mode} N={n}", fontsize=7)
    ax.set_xlabel("generation")
axes[0].set_ylabel("mean transverse coordinate / eps^2")
axes[0].legend(fontsize=6)
fig.tight_layout()
study.save_figure(fig, "mean_drift")

# %% [markdown]
# ## Part B: the toolkit's near_pressureless and near_fpa ensembles, to the asymptotic regime
#
# A scan (``rgflow.scan.run_scan``, ``generations="auto"``: pool d = 2 60 generations, d = 3
# 120; lattice ``d log2 L - 2d``) over the standard ensembles, with replicas and the N/4
# check.  The verdicts are the scan's asymptotic verdicts (``rgflow.verdicts``).  Also the
# d = 2 FPA ensemble with disordered principal axes (``fpa_random_axes``, no isotropic part):
# its axis law (``tan 2 theta`` standard Cauchy) is an exact fixed law, whose chart spread
# should not contract at all (theory 1) — the contrast with a narrow single-axis cloud.

# %%
EPS_B = study.pick((0.01, 0.1), (0.01, 0.1))
N_POOL_B = study.pick((1024,), (16384, 65536))
scans_b = [
    scan_run.run_scan(dims=[2, 3], ensembles=["near_pressureless", "near_fpa"], eps=list(EPS_B),
                  offset=[0.0], n=list(N_POOL_B), generations="auto", replicas=REPLICAS,
                  seed=5, workers=1),
    scan_run.run_scan(dims=[2], ensembles=["near_pressureless", "near_fpa"], eps=list(EPS_B),
                  offset=[0.0], n=[LATTICE_N[2]], modes=["lattice"], generations="auto",
                  replicas=REPLICAS, seed=5, workers=1),
    scan_run.run_scan(dims=[3], ensembles=["near_pressureless", "near_fpa"], eps=list(EPS_B),
                  offset=[0.0], n=[LATTICE_N[3]], modes=["lattice"], generations="auto",
                  replicas=REPLICAS, seed=5, workers=1),
    scan_run.run_scan(dims=[2], ensembles=["fpa_random_axes"], eps=[0.0], offset=[0.0],
                  n=list(N_POOL_B), generations=study.pick(6, 8), replicas=REPLICAS, seed=5,
                  workers=1),
]
part_b = {}
for ds in scans_b:
    for label, case in scan_cases(ds).items():
        case.pop("curve_distance_set")
        part_b[label] = case
        print(f"{label:48s} contraction {fmt(case['contraction'])}  late "
              f"{fmt(case['slope_late'])}  {case['verdict']}")

# %%
contr = np.array([v["contraction"]["mean"] for v in part_b.values()
                  if v["ensemble"] != "fpa_random_axes"])
contr_a = np.array([v["contraction_chart_spread"]["mean"] for v in part_a.values()])
ratios = [v["ratio_measured_over_predicted"] for v in part_a.values()
          if "ratio_measured_over_predicted" in v]
varr = np.array([v["variance_ratio_per_step"]["mean"] for v in part_a.values()])
study.write(
    {"replicas": REPLICAS, "eps_a": EPS_A, "n_pool_a": N_POOL_A, "generations_a": GEN_A,
     "lattice_n": LATTICE_N, "eps_b": EPS_B, "n_pool_b": N_POOL_B, "generations_b": "auto"},
    {
        "part_a": part_a,
        "part_b": part_b,
        "summary": {
            "contraction_range_part_b": [float(contr.min()), float(contr.max())],
            "contraction_range_part_a": [float(contr_a.min()), float(contr_a.max())],
            "variance_ratio_range_part_a": [float(varr.min()), float(varr.max())],
            "ratio_measured_over_predicted_range": [
                float(min(r["mean"] for r in ratios)), float(max(r["mean"] for r in ratios))],
            "theory_contraction": 2**-0.5,
        },
    },
)
