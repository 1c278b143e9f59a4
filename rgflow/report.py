"""Plain-text reports of results (pure functions of a Dataset: no files, no printing).

* :func:`verdict_table`: a scan's verdicts, one row per grid point;
* :func:`homogenize_report`: a direct solve, one field in full or a table over replicas.
"""

from __future__ import annotations

import math

import numpy as np

from rgflow import representation as rep
from rgflow import verdicts as vd
from rgflow.homogenize.dataset import rule_error_summary
from rgflow.numbers import interval, number, plus_minus
from rgflow.scan.fit import TOLERANCE


def _fmt(x: float, width: int = 6, digits: int = 3) -> str:
    """A number right-aligned in ``width`` characters, in a notation that shows its size."""
    return number(x, digits).rjust(width)


def _number(point, name: str) -> float:
    """A per-point number, NaN if the file predates the variable."""
    return float(point[name]) if name in point else math.nan


def _text(point, name: str) -> str:
    return str(point[name].values) if name in point else ""


#: The invariant set each verdict class tests, in words.
_SET_NAMES = {"fpa": "the FPA set", "pressureless": "the pressureless set"}


def _decided_by(p) -> str:
    """The number the verdict was decided by (stored by the verdict rules), or '-'."""
    quantity = _text(p, "decided_by")
    if not quantity:
        return "-"
    value, se = _number(p, "decided_value"), _number(p, "decided_se")
    text = f"{quantity} {plus_minus(value, se, signed=math.isfinite(se))}"
    low, high = _number(p, "decided_lo"), _number(p, "decided_hi")
    if math.isfinite(low) and math.isfinite(high):
        text += f", 95 % interval {interval(low, high)}"
    rule = _text(p, "decided_rule")
    return text + (f" ({rule})" if rule else "")


def _numbers(p) -> str:
    """The other numbers of a point: contraction, late slope, net change, trust, distances."""
    theory = _number(p, "contraction_predicted")
    contraction = plus_minus(_number(p, "contraction"), _number(p, "contraction_se"))
    parts = [
        f"contraction {contraction}"
        + ("/gen" if contraction != "-" else "")
        + (f" (theory {number(theory)})" if math.isfinite(theory) else "")
    ]
    start, end = _number(p, "window_start"), _number(p, "window_end")
    if math.isfinite(start) and math.isfinite(end):
        late = plus_minus(_number(p, "slope_late"), _number(p, "slope_late_se"), signed=True)
        parts.append(f"late slope {late}/gen (g = {start:.0f}-{end:.0f})")
    net = _number(p, "net_change")
    if math.isfinite(net):
        parts.append(
            f"net change {plus_minus(net, _number(p, 'net_change_se'), signed=True)} "
            f"{interval(_number(p, 'net_change_lo'), _number(p, 'net_change_hi'))}"
        )
    turn = _number(p, "turnover_generation")
    if math.isfinite(turn):
        parts.append(f"turnover at g = {turn:.0f}")
    trust = _number(p, "trusted_generations")
    if math.isfinite(trust):
        parts.append(f"trusted to g = {trust:.0f} of {int(p.generations)}")
    cls = _text(p, "verdict_class")
    if cls in _SET_NAMES and "landmark_final" in p:
        dist = float(p.landmark_final.sel(landmark=f"{cls}_set"))
        parts.append(f"distance to {_SET_NAMES[cls]} {number(dist, 2)}")
    k = _text(p, "landmark_nearest")
    if k:
        short, _ = vd.landmark_meaning(k, int(p.dim))
        dist = float(p.landmark_final.sel(landmark=k))
        parts.append(f"nearest named point: {short} (distance {number(dist, 2)})")
    return "; ".join(parts)


def verdict_table(ds) -> str:
    """Plain-text table of a scan's verdicts, a block of lines per grid point.

    Format-2 files: per point its full label, axes and verdict; the number the verdict was
    decided by with its standard error and 95 % interval (``decided_*``); the reason
    (``detail``); the other numbers (contraction, late slope, net change, trusted horizon,
    distance to the tested set, nearest named point). Format-1 files: their fixed-window
    fits. Numbers are written in a notation that shows their size.

    Parameters
    ----------
    ds : xarray.Dataset
        A scan result (:func:`rgflow.scan.run_scan`, :func:`rgflow.scan.store.open_scan`).

    Returns
    -------
    str
        The table and a legend.
    """
    if "slope_late" not in ds:
        return _verdict_table_v1(ds)
    n = ds.sizes["point"]
    replicas = ds.sizes.get("replica", 0)
    lines = [
        f"verdicts of {n} grid points (± is the standard error over {replicas} replicas, "
        "intervals are 95 %; the finite-pool check runs at N/4)",
        "",
    ]
    labels = [str(v) for v in ds.label.values]
    width = max(len(label) for label in labels)
    dims = sorted({int(d) for d in ds.dim.values})
    for i in range(n):
        p = ds.isel(point=i)
        axes = _text(p, "axes")
        lines.append(
            f"{i + 1:>3}  {labels[i]:<{width}}  {(axes + ' axes') if axes else '':<15} "
            f"{str(p.verdict.values)}"
        )
        lines.append(f"       decided by: {_decided_by(p)}")
        reason = _text(p, "reason") or _text(p, "detail") or "-"
        lines.append(f"       reason:     {reason}")
        lines.append(f"       numbers:    {_numbers(p)}")
    named = sorted({(int(d), str(k)) for d, k in zip(ds.dim.values, ds.landmark_nearest.values,
                                                     strict=True) if str(k)})
    lines.append("")
    lines.append(
        "decided by: the number the verdict rule compared, with the comparison; reason: the "
        "rule's branch and the numbers it rests on; contraction: chart-spread ratio "
        "child/parent per generation over the trusted run (theory: 1/sqrt2 near a fixed point, "
        "1 for Cauchy-distributed axes in d = 2); late slope: slope of the log median distance "
        "to the point's invariant set (FPA or pressureless) in the late window; net change: "
        "change of that log distance over the trusted run; trusted to g: last generation at "
        "which the pool is trusted (N and N/4 agree, and the pool's shared ancestry does not "
        "yet bias the law); axes: fixed (one principal-axis frame) or disordered (random "
        f"frames). Verdict rules (rate tolerance {ds.attrs.get('rate_tolerance', '?')}/gen, "
        f"windows of at least {ds.attrs.get('min_window', '?')} generations) are in the "
        "results file, attribute verdict_rules; 'transient': the run is too short or the rate "
        "still changes."
    )
    if named:
        lines.append(
            "named points: "
            + "; ".join(
                f"{vd.landmark_meaning(k, d)[0]} (d = {d}): {vd.landmark_meaning(k, d)[1]}"
                for d, k in named
            )
            + ("" if len(dims) < 2 else "")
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
            f"{str(p.label.values):<54} {c:>24} "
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
    fixed point x perturbation x schedule: rate +- se, route, window, horizon, verdict; under
    a row whose verdict is neutral only for want of replicas, its reason (more replicas
    needed, and how many)."""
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
        reason = str(r.reason.values) if "reason" in r else ""
        if reason.startswith("more replicas needed"):  # neutral only for want of replicas
            lines.append(f"  -> {reason}")
    lines.append("")
    lines.append("rule: " + str(ds.attrs.get("table_rule", "")))
    lines.append("verdict: " + str(ds.attrs.get("verdict_rule", "")))
    return "\n".join(lines)


def response_report(result, depths, smooth: float) -> str:
    """The printed table of a point-load response (:class:`rgflow.response.Response`): one
    line per plane in ``depths`` (``rgflow response``)."""
    types = {rep.PROPAGATION_NAMES[c]: int(np.sum(result.types == c)) for c in (-1, 0, 1)}
    lines = [
        f"rgflow response: {result.width} x {result.depth} cells, method {result.method}, "
        f"load {result.force} at x0 = {result.x0}; cells {types}",
    ]
    if result.substeps is not None:
        lines.append(f"march sub-steps per row: max {int(result.substeps.max())}, "
                     f"total {int(result.substeps.sum())}")  # fmt: skip
    lines.append(f"{'z':>5} {'sum s_zz':>11} {'sum s_xz':>11} {'sum s_xx':>11} {'centre':>9} "
                 f"{'M2':>11} {'neg. mass':>10} {'peak':>9}" + (
                     f" {'ray weights (lo, hi)':>24}" if result.slopes is not None else ""))
    sums, m2, neg, centre = result.row_sums, result.m2, result.negative_mass, result.centre
    peak = result.profiles(smooth).max(axis=1)
    rays = result.rays if result.slopes is not None else None
    for z in depths:
        line = (f"{z:5d} {sums[z, 2]:11.6f} {sums[z, 1]:11.6f} {sums[z, 0]:11.6f} "
                f"{centre[z]:9.3f} {m2[z]:11.4g} {neg[z]:10.4g} {peak[z]:9.4g}")  # fmt: skip
        if rays is not None:
            line += f"   ({rays['weight'][z, 0]:9.5f}, {rays['weight'][z, 1]:9.5f})"
        lines.append(line)
    return "\n".join(lines)
