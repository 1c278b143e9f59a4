"""Run every study in one mode, then regenerate the claims table.

Usage: ``python studies/run_all.py [--fast|--full] [--out DIR] [--only NAME ...]
[--stale | --rerun-stale]``.

Each study runs in its own process (``RGFLOW_STUDIES_MODE`` and ``RGFLOW_STUDIES_OUT`` are
passed on); a failing study makes the exit status non-zero, the others still run.  Full mode
writes ``studies/results/full`` and ``studies/CLAIMS.md``; fast mode writes
``studies/results/fast`` and ``studies/results/fast/CLAIMS.md`` (or ``DIR/<mode>``).

Full mode runs from one clean commit: it refuses to start when the working tree has
uncommitted changes other than the study outputs (``--allow-dirty`` runs anyway, and every
study's provenance then says ``git_dirty: true``), and passes the commit it started from to
every study (``run_all_commit`` in each JSON); a study finding HEAD moved records its own.

``--stale`` lists, one per line (``name.json: why``), the results of the mode whose content
hash differs at HEAD (``_common.staleness``: the study script or a project module it imported
has another blob at HEAD, or the file predates provenance by content), and the studies with
no result; it prints nothing and exits 0 when every result is current, else exits 1.
``--rerun-stale`` reruns exactly those studies (then the claims), nothing else.  In every run
a result that is not current with the working tree's sources is set aside
(``<name>.json.stale``) while its study runs, so that a study resuming from its own previous
file (trust_calibration) resumes only from numbers of the same code; it is restored if the
run fails.

Measured times in full mode on the 2-core vm (``elapsed_s`` in the committed results'
provenance; commits 60f9ed7 to c82f7f5, three or four studies sharing the two cores, load
average 3-6, so each is roughly twice its quiet time): rigidity_counting 0 s, block_map 41 s,
fixed_point_classes 70 s, mc_stability 316 s, broad_flow 293 s, pool_trust 51 s,
trust_calibration 11 s recorded (re-evaluated from its kept runs; a run from scratch on the
tree route took about 47 minutes, commit ee00cf8), fpa_axes_drift 370 s, propagation_type
10 s, grains_ensembles 449 s, rule_vs_direct 1238 s, stability_spectrum 4170 s (the table's
tree route to g = 24 / 22 is most of it), response_vs_rule 1360 s, real_packings 491 s,
isostatic_packings 1663 s (its committed file re-analysed the kept runs in 1 s; every run's
seconds are in it), dem_response 209 s: 179 minutes of study time without
trust_calibration, run here as three or four streams at once in about 90 minutes of wall
time.  The 45-minute budget for the existing studies and the 90-minute one for all are not met
(issue 34).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

STUDIES_DIR = Path(__file__).resolve().parent
if str(STUDIES_DIR) not in sys.path:
    sys.path.insert(0, str(STUDIES_DIR))

from _common import blobs_at, git_state, staleness  # noqa: E402  (after the path set-up)

#: Every study, in running order (cheap exact ones first).
STUDIES = (
    "rigidity_counting",
    "block_map",
    "fixed_point_classes",
    "mc_stability",
    "broad_flow",
    "pool_trust",
    "trust_calibration",
    "fpa_axes_drift",
    "propagation_type",
    "grains_ensembles",
    "rule_vs_direct",
    "stability_spectrum",
    "response_vs_rule",
    "real_packings",
    "isostatic_packings",
    "dem_response",
)


def stale_results(folder: Path, names=None, commit: str = "HEAD") -> dict[str, str]:
    """``name -> why`` of the results in ``folder`` that are stale at ``commit``, and of the
    studies ``names`` (default :data:`STUDIES`) that have no result there; sorted by name."""
    docs = {}
    for path in sorted(folder.glob("*.json")):
        try:
            docs[path.stem] = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            docs[path.stem] = {"unreadable": str(exc)}
    wanted = list(names) if names else list(STUDIES)
    paths = {p for doc in docs.values() for p in doc.get("provenance", {}).get("inputs") or {}}
    blobs = blobs_at(paths, commit)
    out = {}
    for name in sorted(set(wanted) | (set(docs) if not names else set())):
        if name not in docs:
            out[name] = "missing"
        elif "unreadable" in docs[name]:
            out[name] = "unreadable: " + docs[name]["unreadable"]
        elif (why := staleness(docs[name], commit, blobs=blobs)) is not None:
            out[name] = why
    return out


def _stale_in_tree(result: Path) -> bool:
    """Whether ``result`` is not current with the working tree's sources (unreadable counts
    as stale)."""
    try:
        doc = json.loads(result.read_text())
    except (OSError, ValueError):
        return True
    return staleness(doc, commit=None) is not None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--fast", action="store_true")
    group.add_argument("--full", action="store_true")
    parser.add_argument("--out", default=None, help="output root (default studies/results)")
    parser.add_argument("--only", nargs="*", default=None, help="run only these studies")
    parser.add_argument(
        "--allow-dirty",
        action="store_true",
        help="run --full with uncommitted changes (each JSON records git_dirty: true)",
    )
    stale = parser.add_mutually_exclusive_group()
    stale.add_argument("--stale", action="store_true",
                       help="list the results not current at HEAD (exit 1 if any), run nothing")
    stale.add_argument("--rerun-stale", action="store_true",
                       help="rerun only the studies whose results are not current at HEAD")
    args = parser.parse_args(argv)
    mode = "fast" if args.fast else "full" if args.full else os.environ.get(
        "RGFLOW_STUDIES_MODE", "full")
    root = Path(args.out).resolve() if args.out else Path(
        os.environ.get("RGFLOW_STUDIES_OUT") or STUDIES_DIR / "results")
    names = args.only or STUDIES
    if args.stale or args.rerun_stale:
        stale_now = stale_results(root / mode, args.only)
        if args.stale:
            for name, why in stale_now.items():
                print(f"{name}.json: {why}")
            return 1 if stale_now else 0
        names = [name for name in stale_now if name in STUDIES or name in (args.only or ())]
        if not names:
            print("== every result is current at HEAD; nothing to rerun", flush=True)
            return 0
    env = dict(os.environ, RGFLOW_STUDIES_MODE=mode)
    commit, dirty = git_state()
    if mode == "full" and dirty is not False and not args.allow_dirty:
        state = "uncommitted changes" if dirty else "an unknown git state"
        print(
            f"run_all --full: the working tree has {state} (git status); commit them, or "
            "pass --allow-dirty to record git_dirty: true in every result",
            file=sys.stderr,
        )
        return 2
    env["RGFLOW_STUDIES_COMMIT"] = commit
    if args.out:
        env["RGFLOW_STUDIES_OUT"] = str(Path(args.out).resolve())
    failed = []
    t0 = time.time()
    for name in names:
        if not (STUDIES_DIR / f"{name}.py").exists():
            print(f"== {name}: missing", flush=True)
            failed.append(name)
            continue
        start = time.time()
        print(f"== {name} ({mode})", flush=True)
        # a result not current with the code about to run is set aside while its study
        # runs, so that a study resuming from its own previous file (trust_calibration)
        # cannot carry numbers of older code into a result that then looks current; it
        # comes back if the run fails
        result = root / mode / f"{name}.json"
        aside = result.with_name(result.name + ".stale")
        if result.exists() and _stale_in_tree(result):
            result.replace(aside)
        proc = subprocess.run([sys.executable, str(STUDIES_DIR / f"{name}.py"), f"--{mode}"],
                              env=env, cwd=STUDIES_DIR)
        if aside.exists():
            if proc.returncode == 0 and result.exists():
                aside.unlink()
            else:
                aside.replace(result)
        status = "ok" if proc.returncode == 0 else f"FAILED (exit {proc.returncode})"
        print(f"== {name}: {status} in {time.time() - start:.0f} s", flush=True)
        if proc.returncode != 0:
            failed.append(name)
    claims = subprocess.run([sys.executable, str(STUDIES_DIR / "make_claims.py"), f"--{mode}"],
                            env=env, cwd=STUDIES_DIR)
    if claims.returncode != 0:
        failed.append("make_claims")
    print(f"== all done in {time.time() - t0:.0f} s; failed: {failed or 'none'}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
