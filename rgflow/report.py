"""Plain-text reports of results (pure functions of a Dataset: no files, no printing).

* :func:`verdict_table`: a scan's verdicts, one row per grid point;
* :func:`homogenize_report`: a direct solve, one field in full or a table over replicas.
"""

from __future__ import annotations

import math

import numpy as np

from rgflow.homogenize.dataset import rule_error_summary
from rgflow.scan.fit import TOLERANCE


def _fmt(x: float, width: int = 6, digits: int = 3) -> str:
    if not math.isfinite(x):
        return "-".rjust(width)
    return f"{x:{width}.{digits}f}"


def _number(point, name: str) -> float:
    """A per-point number, NaN if the file predates the variable."""
    return float(point[name]) if name in point else math.nan


def _text(point, name: str) -> str:
    return str(point[name].values) if name in point else ""


def verdict_table(ds) -> str:
    """Plain-text table of a scan's verdicts, one row per grid point.

    Format-2 files show the asymptotic verdict (late-window slope, its window, turnover,
    trusted horizon, nearest landmark); format-1 files their fixed-window fits.
    """
    if "slope_late" not in ds:
        return _verdict_table_v1(ds)
    header = (
        f"{'grid point':<50} {'axes':>10} {'contraction':>11} {'theory':>6} {'late slope/gen':>17} "
        f"{'window':>9} {'net':>6} {'turnover':>8} {'trust':>5} {'set dist.':>9} "
        f"{'nearest point':>22} "
        f"{'verdict':>12}"
    )
    lines = [header, "-" * len(header)]
    for i in range(ds.sizes["point"]):
        p = ds.isel(point=i)
        late = f"{_fmt(float(p.slope_late), 7, 4)} ± {_fmt(float(p.slope_late_se), 6, 4)}"
        start, end = float(p.window_start), float(p.window_end)
        window = f"{start:.0f}-{end:.0f}" if math.isfinite(start) else "-"
        turn = float(p.turnover_generation)
        trust = float(p.trusted_generations)
        set_distance = math.nan
        cls = _text(p, "verdict_class")
        if cls in ("fpa", "pressureless"):
            set_distance = float(p.landmark_final.sel(landmark=f"{cls}_set"))
        k = _text(p, "landmark_nearest")
        nearest = "-"
        if k:
            dist = float(p.landmark_final.sel(landmark=k))
            nearest = f"{k} {dist:.1e}"
        lines.append(
            f"{str(p.label.values)[:50]:<50} {_text(p, 'axes'):>10} "
            f"{_fmt(float(p.contraction), 11)} {_fmt(float(p.contraction_predicted))} "
            f"{late:>17} {window:>9} "
            f"{_fmt(float(p.net_change), 6, 2)} "
            f"{(f'g={turn:.0f}' if math.isfinite(turn) else '-'):>8} "
            f"{(f'{trust:.0f}' if math.isfinite(trust) else '-'):>5} "
            f"{(f'{set_distance:9.1e}' if math.isfinite(set_distance) else '-'):>9} "
            f"{nearest:>22} "
            f"{str(p.verdict.values):>12}"
        )
    lines.append("")
    lines.append(
        "contraction: chart-spread ratio child/parent per generation over the run (theory: "
        "1/sqrt2 near a fixed point, 1 for Cauchy-distributed axes in d = 2); "
        "late slope: slope of log median distance to the point's invariant set (FPA or "
        "pressureless) in the late window (generations shown), replica mean ± standard error; "
        "net: change of log distance over the trusted run; turnover: generation where the "
        "drift changed sign (transient growth then decay, or the reverse); trust: last "
        "generation at which N and N/4 agree; set dist.: median distance to the tested set at "
        "the end; nearest point: the named axis-aligned constraint (or the start point) "
        "nearest to the population at the end, with its median distance; axes: fixed (one "
        "principal-axis frame) or disordered (random frames). Verdict rules (rate tolerance "
        f"{ds.attrs.get('rate_tolerance', '?')}/gen, windows of at least "
        f"{ds.attrs.get('min_window', '?')} generations): see the file's attrs verdict_rules "
        "or rgflow.verdicts; 'transient' means the run is too short or the rate still changes."
    )
    return "\n".join(lines)


def _verdict_table_v1(ds) -> str:
    header = (
        f"{'grid point':<54} {'contraction [95% CI]':>24} {'theory':>6} "
        f"{'drift/gen [95% CI]':>26} {'theory':>6} {'final d':>8} {'pool':>5} {'fluct.':>9} "
        f"{'verdict':>9}"
    )
    lines = [header, "-" * len(header)]
    for i in range(ds.sizes["point"]):
        p = ds.isel(point=i)
        c = (
            f"{_fmt(float(p.contraction))} [{_fmt(float(p.contraction_lo), 5)},"
            f"{_fmt(float(p.contraction_hi), 5)}]"
        )
        # older format-1 files lack some variables: shown as '-'
        drift = "drift_distance" if "drift_distance" in p else "drift_chi"
        d = (
            f"{_fmt(_number(p, drift), 7)} [{_fmt(_number(p, drift + '_lo'), 7)},"
            f"{_fmt(_number(p, drift + '_hi'), 7)}]"
        )
        final = _number(p, "distance_final")
        limited = _number(p, "pool_limited")
        pool = "-" if not math.isfinite(limited) else ("LIM" if int(limited) else "ok")
        lines.append(
            f"{str(p.label.values)[:54]:<54} {c:>24} "
            f"{_fmt(_number(p, 'contraction_predicted'))} "
            f"{d:>26} {_fmt(_number(p, 'drift_predicted'))} "
            f"{(f'{final:8.1e}' if math.isfinite(final) else '-'):>8} {pool:>5} "
            f"{(_text(p, 'verdict_fluctuations') or '-'):>9} {str(p.verdict.values):>9}"
        )
    lines.append("")
    lines.append(
        "contraction: chart-spread ratio child/parent per generation (theory: linear "
        "1/sqrt2 near a fixed point, 1 for Cauchy-distributed axes in d = 2); drift: "
        "slope of log median distance to the point's invariant set per generation (theory: "
        "linear, -ln(2)/2 for a centred ensemble, 0 for a persisting mean offset); "
        "pool: LIM if N and N/4 disagree beyond 3 standard errors; verdict: "
        f"stable/neutral/unstable/undecided at tolerance {TOLERANCE} per generation."
    )
    return "\n".join(lines)


def _rows_text(rows, indent: str = "  ") -> str:
    rows = np.asarray(rows, float)
    rows = rows[np.all(np.isfinite(rows), axis=-1)]
    if rows.size == 0:
        return f"{indent}(none)"
    return "\n".join(indent + "[" + ", ".join(f"{x: .10f}" for x in r) + "]" for r in rows)


def homogenize_report(ds) -> str:
    """Plain text of a direct-solve Dataset: one field in full, or a table over replicas."""
    lines = [
        f"rgflow homogenize: {ds.attrs.get('label', '')}, {ds.attrs.get('cells', '?')} cells, "
        f"method {ds.attrs.get('method', '?')}, stencil {ds.attrs.get('stencil', '?')}, "
        f"refine {ds.attrs.get('refine', 1)}"
    ]
    if ds.sizes["replica"] == 1:
        r = ds.isel(replica=0)
        sv = r.singular_values.values
        sv = sv[np.isfinite(sv)]
        lines += [
            f"effective constraints: {int(r.n_effective)} (a block has c = {int(r.n_block)})",
            "singular values: "
            + ", ".join(f"{x:.6e}" for x in sv)
            + f"; gap {float(r.rank_gap):.6g} (rank_tol {ds.attrs.get('rank_tol')})",
            f"nullity {int(r.nullity)}, residual {float(r.residual):.3e}",
            "p_eff (Mandel rows):",
            _rows_text(r.rows_effective.values),
            "rule p (Mandel rows):",
            _rows_text(r.rows_rule.values),
            f"projector distance |P_eff - P_rule| = {float(r.rule_distance):.10g}",
            f"chi: exact {float(r.chi_exact):.10g}, rule {float(r.chi_rule):.10g}",
        ]
        if int(r.n_effective) != int(r.n_block):
            lines.append(
                "the effective constraint is no block constraint (n_effective != c): no "
                "distance to the rule"
            )
        return "\n".join(lines)
    header = f"{'replica':>7} {'n_eff':>5} {'gap':>10} {'nullity':>7} {'distance':>14} " \
        f"{'chi exact':>12} {'chi rule':>12}"  # fmt: skip
    lines += [header, "-" * len(header)]
    for i in range(ds.sizes["replica"]):
        r = ds.isel(replica=i)
        lines.append(
            f"{i:>7d} {int(r.n_effective):>5d} {float(r.rank_gap):>10.3g} {int(r.nullity):>7d} "
            f"{float(r.rule_distance):>14.10g} {float(r.chi_exact):>12.5g} "
            f"{float(r.chi_rule):>12.5g}"
        )
    s = rule_error_summary(ds)
    lines.append(
        f"rule distance: mean {s['mean']:.10g} +- {s['se']:.10g} (standard error) over "
        f"{s['n']} replicas; {s['n_excluded']} excluded (n_effective != c)"
    )
    return "\n".join(lines)


def stability_report(ds) -> str:
    """Plain-text stability table (:func:`rgflow.stability.stability_table`), one row per
    fixed point x perturbation x schedule: rate +- se, route, window, horizon, verdict."""
    header = (f"{'d':>1s} {'fixed point':17s} {'perturbation':22s} {'schedule':16s} "
              f"{'rate/gen':>9s} {'se':>7s} {'exact':>7s} {'route':5s} {'window':>7s} "
              f"{'horizon':>7s} {'linear':6s} verdict")
    lines = [header, "-" * len(header)]
    for i in range(ds.sizes["row"]):
        r = ds.isel(row=i)
        lines.append(
            f"{int(r.dim):1d} {str(r.fixed_point.values):17s} {str(r.perturbation.values):22s} "
            f"{str(r.schedule.values):16s} {_fmt(float(r.rate), 9, 4)} "
            f"{_fmt(float(r.rate_error), 7, 4)} "
            f"{_fmt(float(r.exact_rate) if 'exact_rate' in r else math.nan, 7, 4)} "
            f"{str(r.route.values):5s} "
            f"{int(r.window_start):>3d}-{int(r.window_stop):<3d} {int(r.horizon):>7d} "
            f"{'yes' if bool(r.linear) else 'no':6s} {str(r.verdict.values)}")
    lines.append("")
    lines.append("rule: " + str(ds.attrs.get("table_rule", "")))
    lines.append("verdict: " + str(ds.attrs.get("verdict_rule", "")))
    return "\n".join(lines)
