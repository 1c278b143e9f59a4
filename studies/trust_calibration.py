# %% [markdown]
# # The pool's trust, calibrated against the exact tree route
#
# ``rgflow.trust`` ends a pool run's trusted horizon at the shorter of the N vs N/4 distance
# check and the replica-agreement check (``AGREEMENT_RULE``: the spread of independent replica
# pools, sharing one realisation of the normals, against the sampling error one pool's members
# imply: the pool's measured design effect; with the N vs N/4 size check of ``SIZE_RULE``).
# Here every run of the stability table (its smallest kick, every schedule; the observables of
# one run share its pools) and the broad
# laws (the d = 2 Cauchy axis law, the angular Gaussian law in d = 2 and 3), under the
# alternating and random-direction schedules, are run as pools
# of N = 4096 and 16384 and by the tree route (``rgflow.tree.run_tree``: every node an exact
# draw of the law at its generation) to g = 24 in d = 2 and 22 in d = 3, on the same normals.
# Per case and N: the generation at which one pool's law leaves the tree's by more than 10 %
# beyond its members' iid sampling error (``departure``, ``rgflow.trust.DEPARTURE_RULE``: excess
# scatter and bias, from all 8 replica pools; null if none within the run) with its bootstrap
# interval over the replica pools, and the horizon of every criterion (from the first 4
# replicas and 4 pools of N/4, as ``growth_rates`` runs them).  The criterion is blind if
# ``horizon`` passes the interval's late end somewhere and needlessly short if it ends more
# than 4 generations before the interval's early end (or, without a departure, before the run
# less 4).
#
# Trade-offs (time: about 100 minutes on the busy two-core machine, 47 when quiet; the tree runs
# are a fifth of it): the departure is itself a statistical truth (8 replicas); where a pool's
# excess error grows by a few % per generation near the 10 % tolerance its first crossing is
# uncertain by several generations, which the interval states.  ``random_axis`` joins along
# axes as ``alternating`` does, in random order, and is calibrated through the two schedules
# that bracket it; N = 65536 only for the broad laws, where the pool is known to be limited.
#
# Run: `python studies/trust_calibration.py [--fast|--full]`.

# %%
import json
import sys

import numpy as np
from _common import Study

from rgflow import trust
from rgflow.pool import run_pool
from rgflow.pool.trace import member_trace
from rgflow.stability.growth import (
    INVARIANT_SETS,
    KICK_PARAMETERS,
    _agreement_observables,
    replica_seed,
)
from rgflow.stability.table import TABLE_CASES, TABLE_SCHEDULES
from rgflow.tree import run_tree

study = Study("trust_calibration", "pool trust vs the exact tree route")
NS = study.pick((4096,), (4096, 16384))
#: the broad laws (where the pool is known to be limited) also at N = 65536
BROAD_NS = study.pick((4096,), (4096, 16384, 65536))
GENERATIONS = {2: study.pick(12, 24), 3: study.pick(10, 22)}
#: random_axis joins along axes as alternating does, in random order: its pools are
#: calibrated through the two that bracket it (a stated omission, for the study's time)
SCHEDULES = tuple(s for s in TABLE_SCHEDULES if s != "random_axis")
REPLICAS = 8  # pools of N per case (departure); the horizon uses the first CHECK_REPLICAS
CHECK_REPLICAS = 4
TREE_RUNS = 4
TREE_MEMBERS = study.pick(16, 8)  # per tree run: TREE_RUNS x this top-level blocks per case
TREE_SAMPLE = study.pick(4096, 16384)
SLACK = 4  # "needlessly short": horizon < departure - SLACK
SEED = 2027


def table_runs():
    """Unique pool runs of the stability table: (dim, ensemble, params) -> observables."""
    runs: dict[tuple, dict] = {}
    for case in TABLE_CASES:
        kick_parameter = case.kick_parameter or KICK_PARAMETERS[case.ensemble][case.observable]
        params = {**case.fixed, kick_parameter: float(case.kicks[0])}
        key = (case.dim, case.ensemble, tuple(sorted(params.items())))
        entry = runs.setdefault(key, {"observables": [], "labels": []})
        entry["observables"].append(case.observable)
        entry["labels"].append(f"{case.fixed_point}/{case.perturbation}")
    return runs


def broad_runs():
    return {
        (2, "fpa_random_axes", (("eps", 0.0), ("isotropic", 0.0))): {
            "observables": ["width"], "labels": ["Cauchy axis law (exact fixed law)"]},
        (2, "gaussian", ()): {"observables": ["width"], "labels": ["angular Gaussian law"]},
        (3, "gaussian", ()): {"observables": ["width"], "labels": ["angular Gaussian law"]},
    }


def pools(dim, ensemble, params, schedule, n, replicas, size_index, shared, trace):
    out = []
    for r in range(replicas):
        traced = []

        def callback(_g, rows, traced=traced):
            traced.append(member_trace(rows, dim))

        res = run_pool(dim, ensemble, n, GENERATIONS[dim],
                       seed=replica_seed(SEED, n, r, size_index), schedule=schedule,
                       schedule_seed=shared, progress=False, reuse_buffers=True,
                       on_generation=callback if trace else None, **params)
        stats = {v: res.stats[v].values.astype(float) for v in STAT_VARIABLES}
        out.append((stats, trust.trace_summary(np.array(traced)) if trace else None))
    return out


STAT_VARIABLES = ("chi", "one_minus_chi", "chart_spread", "distance_median", "distance_fpa",
                  "distance_pressureless")


def run_name(dim, ensemble, params, schedule):
    items = "_".join(f"{k}{v:g}" for k, v in sorted(params.items()))
    return f"d{dim}_{ensemble}_{schedule}_{items or 'default'}"


def save_pools(path, full, quarter):
    arrays = {"full_summary": np.stack([t for _, t in full]),
              "quarter_summary": np.stack([t for _, t in quarter])}
    for tag, pools_ in (("full", full), ("quarter", quarter)):
        for v in STAT_VARIABLES:
            arrays[f"{tag}_{v}"] = np.stack([s[v] for s, _ in pools_])
    np.savez_compressed(path, **arrays)


def load_pools(path):
    with np.load(path) as z:
        full = [({v: z[f"full_{v}"][r] for v in STAT_VARIABLES}, z["full_summary"][r])
                for r in range(z["full_summary"].shape[0])]
        quarter = [({v: z[f"quarter_{v}"][r] for v in STAT_VARIABLES}, z["quarter_summary"][r])
                   for r in range(z["quarter_summary"].shape[0])]
    return full, quarter


def observable_series(stats, observable, ensemble):
    name = ("distance_median" if observable == "width"
            else f"distance_{INVARIANT_SETS.get(ensemble, 'fpa')}")
    return np.log(np.maximum(stats[name][:, 3], 1e-12))


def agreement_observables(observable, ensemble):
    if ensemble == "gaussian" or observable == "offset":
        return trust.AGREEMENT_OBSERVABLES
    return _agreement_observables(observable, ensemble)


def law_observables(observable, ensemble):
    if observable == "width":
        return ("chart_spread", "distance_median")
    return ("chart_spread", f"distance_{INVARIANT_SETS.get(ensemble, 'fpa')}")


# %%
def write(complete):
    summary = {
        "cases": len(cases),
        "complete": complete,
        "runs_done": sorted({(r["dim"], r["ensemble"], r["schedule"],
                              json.dumps(r["parameters"], sort_keys=True)) for r in cases}),
        "blind": sum(r["blind"] for r in cases),
        "needlessly_short": sum(r["needlessly_short"] for r in cases),
        "departures": sum(r["departure"] is not None for r in cases),
        "genealogy_needed": sum(r["genealogy_needed"] for r in cases),
        "genealogy_would_cut": sum(r["genealogy_would_cut"] for r in cases),
        "rule": (f"blind iff horizon > the late end of the departure's interval; needlessly "
                 f"short iff horizon < its early end - {SLACK} (run length - {SLACK} without "
                 "a departure); the genealogy bound is needed iff the criterion is blind on a "
                 "case where the bound would have ended the horizon in time"),
    }
    summary["calibrated"] = summary["blind"] == 0 and summary["needlessly_short"] == 0
    # the alternative the numbers decide between: the measured checks with the expected-
    # ancestry formula of heavy-tailed laws (rgflow.trust.genealogy_horizon) as a safeguard
    with_bound = []
    for r in cases:
        h = min(r["horizon"], r["horizon_genealogy"])
        early, late = r["departure_interval"]
        target = early if early is not None else r["generations"]
        with_bound.append((late is not None and h > late, h < target - SLACK))
    summary["with_genealogy_bound"] = {
        "blind": sum(b for b, _ in with_bound),
        "needlessly_short": sum(s for _, s in with_bound),
        "rule": "horizon = min(measured horizon, genealogy bound of heavy-tailed laws); "
                "blind and needlessly short as above",
    }
    study.write(
        {"ns": NS, "generations": GENERATIONS, "schedules": SCHEDULES, "replicas": REPLICAS,
         "check_replicas": CHECK_REPLICAS, "tree_runs": TREE_RUNS,
         "tree_members": TREE_MEMBERS, "tree_sample": TREE_SAMPLE, "slack": SLACK,
         "broad_ns": BROAD_NS, "seed": SEED, "runs_planned": len(runs),
         "trust_rules": trust.TRUST_RULES, "agreement_rule": trust.AGREEMENT_RULE,
         "size_rule": trust.SIZE_RULE, "departure_rule": trust.DEPARTURE_RULE},
        {"cases": cases, "summary": summary},
    )
    return summary



# %% [markdown]
# ## The runs, kept
# Every run's pools and tree are reduced to what the checks read (``trust.trace_summary`` of
# the traced members, the pools' quantile statistics, the tree's log quantiles and node
# counts) and kept under ``studies/out/trust_calibration/<mode>/`` (not committed: a function
# of the parameters and seed, remade by running the study).  The kept runs are the
# checkpoint: an interrupted study resumes from them, and ``--evaluate`` re-applies the
# criteria to them without running anything.

# %%
CACHE = study.out.parent.parent / "out" / "trust_calibration" / study.mode
CACHE.mkdir(parents=True, exist_ok=True)
# the broad laws and the random-frame laws first: where the pool is known to be limited
table = table_runs()
first = [k for k in table if k[1] == "fpa_random_axes"]
broad = broad_runs()
all_runs = {**broad, **{k: table[k] for k in first},
            **{k: v for k, v in table.items() if k not in first}}
if study.fast:  # CI: the Cauchy axis law, one random-frame law, one narrow cloud
    keep = [next(iter(broad)), first[0], next(k for k in table if k not in first)]
    all_runs = {k: all_runs[k] for k in keep}
EVALUATE_ONLY = "--evaluate" in sys.argv


def sizes(key):
    return BROAD_NS if key in broad else NS


def compute(index, dim, ensemble, params, schedule):
    """Run (or find kept) the tree and the pools of one run; return the kept file paths."""
    name = run_name(dim, ensemble, params, schedule)
    shared = replica_seed(SEED, dim, index, 9)
    tree_path = CACHE / f"{name}_tree.npz"
    if not tree_path.exists() and not EVALUATE_ONLY:
        tree_nodes = [[] for _ in range(GENERATIONS[dim] + 1)]
        for t in range(TREE_RUNS):
            tr = run_tree(dim, ensemble, TREE_MEMBERS, GENERATIONS[dim],
                          seed=replica_seed(SEED, 1, t, 3), schedule=schedule,
                          schedule_seed=shared, sample=TREE_SAMPLE, **params)
            for g, rows in enumerate(tr.samples):
                tree_nodes[g].append(member_trace(rows, dim, members=rows.shape[0]))
        trees = [np.concatenate(nodes, axis=1) for nodes in tree_nodes]
        reference = np.array([[trust._log_quantiles(level[k]) for k in range(level.shape[0])]
                              for level in trees])
        np.savez_compressed(tree_path, summary=reference,
                            nodes=np.array([level.shape[1] for level in trees]))
    pool_paths = {}
    for n in sizes((dim, ensemble, tuple(sorted(params.items())))):
        path = CACHE / f"{name}_N{n}.npz"
        if not path.exists() and not EVALUATE_ONLY:
            full = pools(dim, ensemble, params, schedule, n, REPLICAS, 0, shared, True)
            quarter = pools(dim, ensemble, params, schedule, n // 4, CHECK_REPLICAS, 1, shared,
                            True)
            save_pools(path, full, quarter)
        pool_paths[n] = path
    return tree_path, pool_paths


def evaluate(dim, ensemble, params, schedule, entry, tree_path, pool_paths):
    """The calibration rows of one run: every criterion's horizon and the departure."""
    rows = []
    if not tree_path.exists():
        return rows
    with np.load(tree_path) as z:
        tree_summary, tree_nodes = z["summary"], z["nodes"]
    for n, path in pool_paths.items():
        if not path.exists():
            continue
        full, quarter = load_pools(path)
        for observable, label in zip(entry["observables"], entry["labels"], strict=True):
            compared = agreement_observables(observable, ensemble)
            departure = trust.departure_of_summaries([t for _, t in full], tree_summary,
                                                     tree_nodes, observables=compared)
            early, late = trust.departure_interval([t for _, t in full], tree_summary,
                                                   tree_nodes, seed=SEED + n,
                                                   observables=compared)
            check = full[:CHECK_REPLICAS]
            lf = np.array([observable_series(s, observable, ensemble) for s, _ in check])
            lq = np.array([observable_series(s, observable, ensemble) for s, _ in quarter])
            if observable == "width":  # as law_rates: changes since generation 0
                lf, lq = lf - lf[:, :1], lq - lq[:, :1]
            th = trust.trust_horizon([s for s, _ in check], [s for s, _ in quarter], n, lf, lq,
                                     law_observables=law_observables(observable, ensemble),
                                     agreement_observables=compared,
                                     trace_summaries=[t for _, t in check],
                                     quarter_summaries=[t for _, t in quarter])
            run_length = GENERATIONS[dim]
            # against the departure's bootstrap interval: blind past its late end, needlessly
            # short before its early end less the slack
            blind = late is not None and th.trusted > late
            target = early if early is not None else run_length
            short = th.trusted < target - SLACK
            rows.append({
                "case": f"d={dim} {ensemble} {label} [{observable}] {schedule} "
                        + " ".join(f"{k}={v:g}" for k, v in params.items()),
                "dim": dim, "ensemble": ensemble, "parameters": params,
                "schedule": schedule, "observable": observable, "N": n,
                "generations": run_length, "horizon": th.trusted,
                "departure": departure, "departure_interval": [early, late],
                "limited_by": th.limited_by or "run length",
                "horizon_distance": th.distance, "horizon_law": th.law,
                "horizon_agreement": th.agreement, "horizon_genealogy": th.genealogy,
                "blind": bool(blind), "needlessly_short": bool(short),
                "genealogy_would_cut": bool(th.genealogy < th.trusted),
                "genealogy_needed": bool(blind and th.genealogy <= (late or 0)),
            })
    return rows


cases = []
runs = [(dim, ensemble, dict(items), schedule, entry)
        for (dim, ensemble, items), entry in all_runs.items() for schedule in SCHEDULES]
for index, (dim, ensemble, params, schedule, entry) in enumerate(runs):
    paths = compute(index, dim, ensemble, params, schedule)
    new_rows = evaluate(dim, ensemble, params, schedule, entry, *paths)
    cases.extend(new_rows)
    for row in new_rows:
        print(f"{row['case']:90s} N={row['N']:<7d} horizon {row['horizon']:2d} "
              f"({row['limited_by']}) departure {row['departure']} genealogy "
              f"{row['horizon_genealogy']}" + ("  BLIND" if row["blind"] else "")
              + ("  SHORT" if row["needlessly_short"] else ""), flush=True)
    if index + 1 < len(runs):
        write(complete=False)  # every finished run is a valid (incomplete) result

print(write(complete=len(cases) == sum(len(e["observables"]) * len(sizes((d, en, tuple(
    sorted(p.items())))))for d, en, p, _, e in runs)))
