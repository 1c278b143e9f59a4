"""Generate ``studies/CLAIMS.md`` from the studies' JSON results (never by hand).

Usage::

    python studies/make_claims.py [--fast|--full] [--results DIR] [--output FILE]

``--results`` defaults to ``studies/results/<mode>`` (or ``$RGFLOW_STUDIES_OUT/<mode>``);
``--output`` defaults to ``studies/CLAIMS.md`` in full mode and ``<results>/CLAIMS.md`` in fast
mode.  Every row names the JSON file and key its numbers come from; the footnotes give the
command, machine and mode that produced each file, and whether it is current at the commit
CLAIMS is generated from.  Rows marked ``exact: yes`` depend only on exact (symbolic) results
and must not change between fast and full mode.

The claims themselves, their records and the rendering are the package ``studies/claims``;
this is the writer (and re-exports the package's names for older callers).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

STUDIES_DIR = Path(__file__).resolve().parent
if str(STUDIES_DIR) not in sys.path:
    sys.path.insert(0, str(STUDIES_DIR))

from claims import (  # noqa: E402,F401  (the studies' folder on the path first)
    CLAIMS,
    EXACT_BASES,
    Missing,
    Record,
    Results,
    Row,
    build_rows,
    currency,
    exact_rows,
    generated_at,
    render,
)


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--fast", action="store_true")
    group.add_argument("--full", action="store_true")
    parser.add_argument("--results", default=None)
    parser.add_argument("--output", default=None)
    args = parser.parse_args(argv)
    mode = "fast" if args.fast else "full" if args.full else os.environ.get(
        "RGFLOW_STUDIES_MODE", "full")
    root = os.environ.get("RGFLOW_STUDIES_OUT") or str(STUDIES_DIR / "results")
    folder = Path(args.results) if args.results else Path(root) / mode
    res = Results(folder)
    try:
        label = str(folder.resolve().relative_to(STUDIES_DIR.parent))
    except ValueError:
        label = f"<{mode} results>"
    text = render(res, build_rows(res), label)
    if args.output:
        out = Path(args.output)
    elif mode == "full" and folder.resolve() == (STUDIES_DIR / "results" / "full").resolve():
        out = STUDIES_DIR / "CLAIMS.md"
    else:
        out = folder / "CLAIMS.md"
    out.write_text(text)
    print(f"wrote {out} ({len(CLAIMS)} rows)")
    return out


if __name__ == "__main__":
    main()
