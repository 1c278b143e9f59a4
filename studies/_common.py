"""Shared plumbing of the studies: mode (fast/full), output folder, provenance, statistics.

Mode: ``--fast`` / ``--full`` on the command line, else ``RGFLOW_STUDIES_MODE=fast|full``,
else ``full``.  Output root: ``--out DIR`` or ``RGFLOW_STUDIES_OUT``, else ``studies/results``;
each study writes ``<root>/<mode>/<name>.json`` and its figures ``<root>/<mode>/<name>_*.png``.

Provenance by content
---------------------
Every result records what produced it (``provenance["inputs"]``): the git blob hash (the
SHA-1 ``git hash-object`` gives, computed here from the bytes, so no git is needed to
write it) of its study script and of every project module it imported, found as the
entries of ``sys.modules`` whose file lies in the repository (``rgflow/``, ``symbolic/``,
``studies/_*.py``; not the virtual environment) at the moment the result is written; with
the mode and a hash of its parameters they make ``provenance["content_hash"]``.  A result is
*current* at a commit when every recorded file has the same blob there (:func:`staleness`),
which ``git ls-tree`` answers for every file in one call.

Why ``sys.modules`` at write time, not :mod:`modulefinder`: it is the set of modules that
actually ran, including the imports made inside functions (``from rgflow.verdicts import
...`` in a verdict helper) that a static scan resolves only partly, and without the
conditional imports a static scan adds though they never ran.  It is closed under change:
a study can only start importing a new module through an edit of a file it already
imports, which changes that file's blob and so makes the result stale.  Not covered:
modules imported only by worker processes (``rgflow.parallel`` workers import what the
parent imports), third-party packages (their versions are in the provenance), and data a
study reads at run time (none reads another study's result; ``trust_calibration`` resumes
from its own previous file).  The parameters are a function of the sources and the mode, so
a change of parameters is always a change of a recorded source; their hash is recorded so
that the content hash names the whole input.

Why not a workflow tool (pytask, snakemake): both decide staleness from dependencies
declared per task (files, and for snakemake the rule's own code), so every study would have
to list the project modules it imports by hand, which is what goes wrong; and their state
lives in a local database (``.pytask``, ``.snakemake``) that is not committed, whereas a
reader of the committed results, and CLAIMS, must see from the JSON files alone whether each
is current.  A hash of the imported modules, written into each result, does both with no new
dependency.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Final

import numpy as np

STUDIES_DIR = Path(__file__).resolve().parent
REPO = STUDIES_DIR.parent
if str(REPO) not in sys.path:  # run as a script from anywhere
    sys.path.insert(0, str(REPO))

from rgflow import verdicts as vd  # noqa: E402 (after the path set-up)


class Study:
    """Context of one study run: mode, output folder, provenance, JSON writer."""

    def __init__(self, name: str, description: str = "") -> None:
        parser = argparse.ArgumentParser(description=description)
        group = parser.add_mutually_exclusive_group()
        group.add_argument("--fast", action="store_true", help="CI mode: small N, few generations")
        group.add_argument("--full", action="store_true", help="committed results (default)")
        parser.add_argument("--out", default=None, help="output root (default studies/results)")
        args, _unknown = parser.parse_known_args()  # tolerate ipykernel's own arguments
        if args.fast:
            mode = "fast"
        elif args.full:
            mode = "full"
        else:
            mode = os.environ.get("RGFLOW_STUDIES_MODE", "full")
        if mode not in ("fast", "full"):
            raise ValueError(f"RGFLOW_STUDIES_MODE: expected fast or full, got {mode!r}")
        self.name = name
        self.mode = mode
        self.fast = mode == "fast"
        root = args.out or os.environ.get("RGFLOW_STUDIES_OUT") or str(STUDIES_DIR / "results")
        self.out = Path(root) / mode
        self.out.mkdir(parents=True, exist_ok=True)
        self.start = time.time()
        self.figures: list[str] = []
        self.script = STUDIES_DIR / f"{name}.py"
        self.command = f"python studies/{name}.py --{mode}"

    def pick(self, fast: Any, full: Any) -> Any:
        """``fast`` in fast mode, ``full`` otherwise."""
        return fast if self.fast else full

    def figure_path(self, tag: str) -> Path:
        path = self.out / f"{self.name}_{tag}.png"
        self.figures.append(path.name)
        return path

    def save_figure(self, fig, tag: str) -> None:
        fig.savefig(self.figure_path(tag), dpi=72)
        import matplotlib.pyplot as plt

        plt.close(fig)

    def provenance(self) -> dict[str, Any]:
        """Where the numbers come from: the commit (full hash), whether the working tree had
        uncommitted changes (``git_dirty``; the study outputs themselves do not count), and
        the commit ``run_all.py`` started from (``run_all_commit``, when it ran this)."""
        commit, dirty = git_state()
        from rgflow import __version__

        return {
            "command": self.command,
            "mode": self.mode,
            "machine": platform.node(),
            "cpu_count": os.cpu_count(),
            "platform": platform.platform(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "rgflow_version": __version__,
            "git_commit": commit,
            "git_dirty": dirty,
            "run_all_commit": os.environ.get("RGFLOW_STUDIES_COMMIT") or None,
            "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "elapsed_s": round(time.time() - self.start, 1),
        }

    def previous_result(self) -> dict[str, Any] | None:
        """This study's previous result in its output folder, if it is current with the
        working tree's sources (:func:`staleness`), else None: the only file a study may
        resume from (a file of other code would pass its numbers off as this code's)."""
        path = self.out / f"{self.name}.json"
        try:
            doc = json.loads(path.read_text())
        except (OSError, ValueError):
            return None
        return doc if staleness(doc, commit=None) is None else None

    def write(self, parameters: dict[str, Any], results: dict[str, Any]) -> Path:
        """Write ``<out>/<name>.json`` with provenance, parameters, results and figure names.

        The provenance holds the content of what produced the file (module docstring):
        ``inputs`` (path -> git blob hash of the script and of every project module
        imported), ``parameters_hash`` and ``content_hash``."""
        provenance = self.provenance()
        inputs = imported_sources(extra=[self.script])
        params_hash = parameters_digest(parameters)
        provenance.update(inputs=inputs, parameters_hash=params_hash,
                          content_hash=content_hash(inputs, params_hash, self.mode))
        doc = {
            "study": self.name,
            "provenance": provenance,
            "parameters": parameters,
            "results": results,
            "figures": self.figures,
        }
        path = self.out / f"{self.name}.json"
        # compact: the stored per-generation series make indented files several MB
        path.write_text(json.dumps(jsonable(doc), separators=(",", ":")) + "\n")
        print(f"wrote {path} ({doc['provenance']['elapsed_s']} s)")
        return path


#: Paths the studies write (their own outputs do not make the tree dirty).
OUTPUT_PATHS: Final = ("studies/results/", "studies/CLAIMS.md")


def git_state() -> tuple[str, bool | None]:
    """``(commit, dirty)`` of the repository: the full HEAD hash ('' outside git) and whether
    tracked or untracked files other than the study outputs differ from it (None: unknown)."""
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True,
            timeout=10, check=False,
        ).stdout.strip()
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=normal"], cwd=REPO,
            capture_output=True, text=True, timeout=30, check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return "", None
    if not commit or status.returncode != 0:
        return commit, None
    changed = [line[3:] for line in status.stdout.splitlines() if line.strip()]
    dirty = any(not path.startswith(OUTPUT_PATHS) for path in changed)
    return commit, dirty


def blob_hash(data: bytes) -> str:
    """The git blob hash of ``data`` (what ``git hash-object`` prints), without git."""
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


def _project_path(file: str | os.PathLike | None, root: Path) -> str | None:
    """``file`` relative to ``root`` (posix) if it is a project source there, else None
    (outside the repository, or in a hidden folder such as ``.venv``)."""
    if not file:
        return None
    try:
        rel = Path(file).resolve().relative_to(root)
    except (ValueError, OSError):
        return None
    if rel.suffix != ".py" or any(part.startswith(".") or part == "site-packages"
                                  for part in rel.parts):
        return None
    return rel.as_posix()


def imported_sources(extra=(), root: Path | None = None,
                     modules: dict | None = None) -> dict[str, str]:
    """``path -> git blob hash`` of every module in ``modules`` (default ``sys.modules``)
    whose file is a project source under ``root`` (default the repository), and of the
    files ``extra`` (the study script), sorted by path."""
    root = (root or REPO).resolve()
    files = {}
    for module in list((modules if modules is not None else sys.modules).values()):
        rel = _project_path(getattr(module, "__file__", None), root)
        if rel is not None:
            files[rel] = root / rel
    for file in extra:
        rel = _project_path(file, root)
        if rel is not None and (root / rel).exists():
            files[rel] = root / rel
    return {rel: blob_hash(path.read_bytes()) for rel, path in sorted(files.items())}


def parameters_digest(parameters: dict[str, Any]) -> str:
    """SHA-256 of the parameters as canonical JSON."""
    text = json.dumps(jsonable(parameters), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def content_hash(inputs: dict[str, str | None], params_hash: str, mode: str) -> str:
    """SHA-256 of the inputs (path and blob), the parameters' hash and the mode."""
    text = json.dumps({"inputs": dict(sorted(inputs.items())), "parameters": params_hash,
                       "mode": mode}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def blobs_at(paths, commit: str | None = "HEAD", root: Path | None = None
             ) -> dict[str, str | None]:
    """``path -> git blob hash`` of ``paths`` at ``commit`` (None where the path is not in
    it), from one ``git ls-tree``; with ``commit=None``, or outside git, of the working
    tree's files."""
    root = (root or REPO).resolve()
    paths = sorted(set(paths))
    out: dict[str, str | None] = dict.fromkeys(paths)
    if commit is not None and paths:
        try:
            proc = subprocess.run(["git", "ls-tree", "-r", "--full-tree", commit, "--", *paths],
                                  cwd=root, capture_output=True, text=True, timeout=60,
                                  check=False)
        except (OSError, subprocess.SubprocessError):
            proc = None
        if proc is not None and proc.returncode == 0:
            for line in proc.stdout.splitlines():
                meta, _, path = line.partition("\t")
                kind, blob = meta.split()[1:3]
                if kind == "blob" and path in out:
                    out[path] = blob
            return out
    for path in paths:
        file = root / path
        out[path] = blob_hash(file.read_bytes()) if file.is_file() else None
    return out


def staleness(doc: dict[str, Any], commit: str | None = "HEAD",
              root: Path | None = None, blobs: dict[str, str | None] | None = None
              ) -> str | None:
    """Why the result ``doc`` is stale at ``commit`` (None if it is current): its content
    hash, recomputed with the blobs its inputs have at ``commit``, differs from the one it
    recorded.  A result written before provenance by content (no ``content_hash``) is stale.
    ``blobs`` (from :func:`blobs_at`) saves the git call when many results are checked."""
    p = doc.get("provenance", {})
    inputs = p.get("inputs")
    if not inputs or not p.get("content_hash"):
        return "no content hash (written before provenance by content)"
    if blobs is None:
        blobs = blobs_at(inputs, commit, root)
    now = {path: blobs.get(path) for path in inputs}
    if content_hash(now, p.get("parameters_hash", ""), p.get("mode", "")) == p["content_hash"]:
        return None
    changed = [path for path in sorted(inputs) if now[path] != inputs[path]]
    if not changed:
        return "content hash differs"
    return "changed: " + ", ".join(changed)


def jsonable(x: Any) -> Any:
    """Plain JSON types (NaN/inf become None, numpy scalars become Python numbers)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        return v if math.isfinite(v) else None
    if x is None or isinstance(x, str):
        return x
    return str(x)


def mean_se(values) -> dict[str, float]:
    """Mean and standard error (ddof 1) of replica values; ``n`` finite values used."""
    v = np.asarray(values, dtype=float).ravel()
    mean, se, _, _ = vd.replica_interval(v)
    return {"mean": mean, "se": se, "n": int(np.count_nonzero(np.isfinite(v)))}


def fmt(ms: dict[str, float], digits: int = 3) -> str:
    """``mean +- se`` text of a :func:`mean_se` dict."""
    if ms.get("se") is None or not math.isfinite(ms.get("se", math.nan)):
        return f"{ms['mean']:.{digits}g}"
    return f"{ms['mean']:.{digits}g} +- {ms['se']:.2g}"


def log_slope(series) -> float:
    """Least-squares slope of ``log(series)`` against its index (positive entries only)."""
    y = np.asarray(series, dtype=float)
    g = np.arange(y.size, dtype=float)
    ok = np.isfinite(y) & (y > 0)
    if np.count_nonzero(ok) < 2:
        return math.nan
    return float(np.polyfit(g[ok], np.log(y[ok]), 1)[0])


def ks_distance(a, b) -> float:
    """Two-sample Kolmogorov-Smirnov statistic."""
    from scipy import stats

    return float(stats.ks_2samp(np.asarray(a), np.asarray(b)).statistic)


def plt():
    """matplotlib.pyplot with the Agg backend (figures are files, never windows)."""
    import matplotlib

    if "ipykernel" not in sys.modules:
        matplotlib.use("Agg")
    import matplotlib.pyplot as pyplot

    return pyplot


def scan_cases(ds) -> dict[str, dict[str, Any]]:
    """Per-point summaries of a :func:`rgflow.scan.run_scan` Dataset, keyed by point label.

    Every number is read from the Dataset; the verdict is the scan's asymptotic verdict
    (``rgflow.verdicts`` rules), never set here.
    """
    median = int(np.flatnonzero(ds["quantile"].values == 0.5)[0])
    cases: dict[str, dict[str, Any]] = {}
    for i in range(ds.sizes["point"]):
        p = ds.isel(point=i)
        end = int(p.trusted_generations) if np.isfinite(p.trusted_generations) else int(
            p.generations)
        full = p.sel(pool="N")
        chi = full["chi"].values[:, : end + 1, median]  # (replica, generation)
        names = [str(k) for k in ds["landmark"].values]
        cases[str(p.label.values)] = {
            "dim": int(p.dim), "ensemble": str(p.ensemble.values), "eps": float(p.eps),
            "offset": float(p.offset), "n": int(p.n), "schedule": str(p.schedule.values),
            "mode": str(p["mode"].values), "generations": int(p.generations),
            "replicas": int(ds.sizes["replica"]), "axes": str(p.axes.values),
            "verdict": str(p.verdict.values), "detail": str(p.detail.values),
            "asymptotic": bool(p.asymptotic == 1),
            "trusted_generations": end,
            "window": [float(p.window_start), float(p.window_end)],
            "slope_early": {"mean": float(p.slope_early), "se": float(p.slope_early_se)},
            "slope_previous": {"mean": float(p.slope_previous),
                               "se": float(p.slope_previous_se)},
            "slope_late": {"mean": float(p.slope_late), "se": float(p.slope_late_se)},
            "net_change": {"mean": float(p.net_change),
                           "low": float(p.net_change_lo), "high": float(p.net_change_hi)},
            "turnover_generation": float(p.turnover_generation),
            "contraction": {"mean": float(p.contraction), "se": float(p.contraction_se)},
            "chi_median_initial": mean_se(chi[:, 0]),
            "chi_median_final": mean_se(chi[:, end]),
            "landmark_final": {k: float(v) for k, v in zip(names, p.landmark_final.values,
                                                              strict=True)},
            "landmark_slope": {k: float(v) for k, v in zip(names, p.landmark_slope.values,
                                                              strict=True)},
            "landmark_nearest": str(p.landmark_nearest.values),
            # the per-generation series the verdict rests on (a reader can re-derive it:
            # rgflow.verdicts.asymptotic_verdict(log_distance_set["N"], ...["N/4"], dim,
            # horizon=trusted_generations)), and the replica-mean quantiles of the law
            "series": _verdict_series(p, median),
            "curve_distance_set": _quiet_nanmean(
                np.log(np.maximum(full["landmark_distance"].values[:, :, 0 if p.verdict_class
                                                                      == "fpa" else 1], 1e-15)),
                axis=0),
        }
    return cases


def _verdict_series(p, median: int) -> dict[str, Any]:
    """Per-generation series of one scan point: log median distance to its set per pool and
    replica, and replica-mean quantiles of chi and chart spread at N (``quantile_levels``)."""
    distance = "distance_fpa" if str(p.verdict_class.values) == "fpa" else "distance_pressureless"
    out: dict[str, Any] = {"quantile_levels": [float(q) for q in p["quantile"].values]}
    if distance in p:
        out["log_distance_set"] = {
            str(pool): np.log(np.maximum(p[distance].sel(pool=pool).values[:, :, median],
                                         1e-15))
            for pool in p["pool"].values
        }
    full = p.sel(pool="N")
    for name in ("chi", "chart_spread"):
        out[f"{name}_quantiles"] = _quiet_nanmean(full[name].values, axis=0)
    for name in ("trusted_distance", "trusted_law", "trusted_genealogy", "tail_ratio"):
        if name in p:
            out[name] = float(p[name])
    if "trust_limited_by" in p:
        out["trust_limited_by"] = str(p["trust_limited_by"].values)
        out["beyond_horizon"] = str(p["beyond_horizon"].values)
    return out


def _quiet_nanmean(values, axis=None):
    """``np.nanmean`` without the all-NaN warning (a vanished distance is NaN throughout)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(values, axis=axis)
