"""Regenerate the example figures of docs/figures (run from the repository root):

    .venv/bin/python docs/figures/make_examples.py [plane] [moments] [moments_d3] [cobweb] [summary]

Small populations (seconds); the scan summary uses the test builder of the scan schema
(tests/plot/scan_builder.py), not the scan CLI.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import rgflow as rg  # noqa: E402
from rgflow import plot  # noqa: E402
from rgflow.moments import moment_trajectory, population_history  # noqa: E402
from rgflow.plot._style import save  # noqa: E402

OUT = Path(__file__).resolve().parent


def plane_and_distributions() -> None:
    kw = {"eps": 0.15, "isotropic": 0.1, "angle": 0.3}
    hist = population_history(2, "near_fpa", 20000, 10, seed=3, **kw)
    stats = rg.run_pool(2, "near_fpa", 20000, 10, seed=3, **kw).stats
    fig, _ = plot.plot_constraint_plane(
        hist, [0, 2, 4, 8], title="d = 2 near_fpa (ε = 0.15, isotropic 0.1, angle 0.3)"
    )
    save(fig, OUT / "plane_near_fpa.png")
    fig, _ = plot.plot_distributions(hist, stats, title="d = 2 near_fpa (ε = 0.15)")
    save(fig, OUT / "distributions_near_fpa.png")
    hist = population_history(2, "near_pressureless", 20000, 10, seed=3, eps=0.2)
    stats = rg.run_pool(2, "near_pressureless", 20000, 10, seed=3, eps=0.2).stats
    fig, _ = plot.plot_constraint_plane(hist, [0, 2, 5, 10], title="d = 2 near_pressureless")
    save(fig, OUT / "plane_near_pressureless.png")
    fig, _ = plot.plot_distributions(hist, stats, title="d = 2 near_pressureless (ε = 0.2)")
    save(fig, OUT / "distributions_near_pressureless.png")
    hist = population_history(2, "gaussian", 20000, 6, seed=3)
    fig, _ = plot.plot_constraint_plane(hist, [0, 6], title="d = 2 gaussian (uniform on RP²)")
    save(fig, OUT / "plane_gaussian.png")


def _moment_panels(trajs, name: str) -> None:
    from rgflow.plot._style import new_grid
    from rgflow.plot.moments import move_legend

    dim = trajs[0].dim
    fig, axes = new_grid(None, 2, ncols=2, panel=(5.4, 4.2))
    plot.plot_moment_flow(trajs, ax=axes[0], title=f"off-set mean vs spread (d = {dim})")
    plot.plot_moment_flow(trajs, ax=axes[1], relative=True, title=f"drift of the mean (d = {dim})")
    move_legend(axes[0], axes[1])
    save(fig, OUT / f"{name}.png")


def moment_flow() -> None:
    fpa = []
    for iso in (-0.06, 0.0, 0.06):
        kw = {"eps": 0.1, "isotropic": iso, "angle": 0.3}
        hist = population_history(2, "near_fpa", 20000, 10, seed=3, **kw)
        fpa.append(moment_trajectory(hist, "fpa", f"near_fpa, isotropic {iso:+.2f}"))
    pl = []
    for eps in (0.05, 0.1, 0.15):
        hist = population_history(2, "near_pressureless", 20000, 10, seed=3, eps=eps)
        pl.append(moment_trajectory(hist, "pressureless", f"near_pressureless, ε = {eps}"))
    _moment_panels(fpa, "moment_flow_fpa")
    _moment_panels(pl, "moment_flow_pressureless")


def moment_flow_d3() -> None:
    """d = 3 at the ensembles' base points: eps = 0.01..0.03 without offset and one offset run."""
    for cls, ensemble, key, n in (
        ("fpa", "near_fpa", "isotropic", 20000),
        ("pressureless", "near_pressureless", "offset", 50000),
    ):
        trajs = []
        for eps, off in ((0.01, 0.0), (0.02, 0.0), (0.03, 0.0), (0.02, 0.02)):
            kw = {"eps": eps, key: off}
            hist = population_history(3, ensemble, n, 9, seed=3, **kw)
            label = f"{ensemble}, ε = {eps}, {key} {off:+.2f}"
            trajs.append(moment_trajectory(hist, cls, label))
        _moment_panels(trajs, f"moment_flow_d3_{cls}")


def cobweb() -> None:
    seqs = {}
    for iso in (0.01, 0.03, 0.1, 0.3):
        kw = {"eps": 0.1, "isotropic": iso, "angle": 0.3}
        stats = rg.run_pool(2, "near_fpa", 20000, 12, seed=1, **kw).stats
        seqs[f"isotropic {iso}"] = stats["chi"].sel(quantile=0.5).values
    fig, _ = plot.plot_cobweb(seqs, step=2, title="d = 2 near_fpa (ε = 0.1): two-step map")
    save(fig, OUT / "cobweb_near_fpa.png")


def example_scan():
    from tests.plot.scan_builder import build_scan

    points = []
    for eps in (0.02, 0.05, 0.1, 0.2):
        points.append(
            {"dim": 2, "ensemble": "near_fpa", "eps": eps, "isotropic": 0.05, "angle": 0.3}
        )
        points.append({"dim": 2, "ensemble": "near_pressureless", "eps": eps})
    for eps in (0.02, 0.05, 0.1):
        points.append({"dim": 3, "ensemble": "near_fpa", "eps": eps, "isotropic": 0.05})
    return build_scan(points, n=4096, generations=8, replicas=3)


def scan_summary(ds) -> None:
    fig, _ = plot.plot_scan_summary(ds, title="example scan (test builder, N = 4096)")
    save(fig, OUT / "scan_summary.png")


PARTS = ("plane", "moments", "moments_d3", "cobweb", "summary")

if __name__ == "__main__":
    # optional arguments: a subset of PARTS (default: all)
    parts = sys.argv[1:] or PARTS
    unknown = sorted(set(parts) - set(PARTS))
    if unknown:
        raise SystemExit(f"unknown part {unknown[0]!r}; allowed: {', '.join(PARTS)}")
    if "plane" in parts:
        plane_and_distributions()
    if "moments" in parts:
        moment_flow()
    if "moments_d3" in parts:
        moment_flow_d3()
    if "cobweb" in parts:
        cobweb()
    if "summary" in parts:
        scan_summary(example_scan())
    for path in sorted(OUT.glob("*.png")):
        print(f"{path.name}: {path.stat().st_size / 1024:.0f} kB")
