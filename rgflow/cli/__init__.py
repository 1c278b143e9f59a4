"""rgflow: the renormalisation group of stress constraints in granular matter.

Commands: ``rgflow scan`` (stability scan of the pressureless and FPA fixed points; with no
command or arguments, the default scan with its figures), ``rgflow show FILE`` (the verdict
table of a results file), ``rgflow plot FILE`` (figures), ``rgflow stability`` (growth rates
of every perturbation: the stability table), ``rgflow homogenize`` (direct solve against the
2x1 rule), ``rgflow response`` (point-load response of a slab), ``rgflow demo``.
Bad input gives a one-line message and exit status 2 (``--debug`` shows the traceback).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from rgflow import notices
from rgflow.cli import demo, homogenize, plot, response, scan, show, stability
from rgflow.cli._args import Parser
from rgflow.errors import InputError

#: What ``rgflow --help`` says first (plain text: it is printed, not rendered).
DESCRIPTION = (
    "rgflow: the renormalisation group of stress constraints in granular matter (Ball & "
    "Blumenfeld 2003). With no command it runs the default stability scan with its figures. "
    "Bad input gives a one-line message and exit status 2 (--debug shows the traceback)."
)
#: The commands, in the order of ``rgflow --help``; each module has add_parser and run.
COMMANDS = (scan, stability, show, plot, homogenize, response, demo)


def build_parser() -> Parser:
    """The ``rgflow`` argument parser with every command."""
    parser = Parser(prog="rgflow", description=DESCRIPTION)
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``rgflow`` console script."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv == [] or argv == ["--debug"]:
        argv = argv + ["scan"]  # no command: the main job
    debug = "--debug" in argv
    if debug:  # accepted anywhere on the line, not only before the command
        argv = ["--debug"] + [a for a in argv if a != "--debug"]
    notices.silence()  # the command announces its compiles itself (announce_compile)
    try:
        args = parser.parse_args(argv)
        return int(args.func(args))
    except InputError as exc:  # bad input (UsageError included): one line, exit 2
        if debug:
            raise
        print(f"rgflow: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rgflow: interrupted; run the same command again to resume", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug, not bad input: say so, and how to see the traceback
        if debug:
            raise
        print(
            f"rgflow: internal error: {type(exc).__name__}: {exc} (rerun with --debug for the "
            "traceback, and please report it)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
