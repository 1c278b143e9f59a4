"""README.md against the package: its Python code runs, its commands match the command line.

* Every ```python block of the README runs as written in a fresh interpreter (slow: the first
  run may compile the numba kernels).
* Every option of an ``rgflow`` command written in the README (in inline code or in a shell
  block) exists in that command's parser (``rgflow.cli.build_parser()``); every option of a
  command is documented in that command's section (``### `rgflow scan` `` ...); concrete
  command lines parse, with allowed values; the TOML example is a valid ``--config`` file.
* Every ``make`` target and every local link of the README exists.
"""

from __future__ import annotations

import argparse
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import pytest

from rgflow import cli
from rgflow.cli import scan_config
from rgflow.errors import UsageError
from rgflow.plot.figures import KINDS
from rgflow.scan import spec as scan_spec

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
TEXT = README.read_text(encoding="utf-8")
COMMANDS = ("scan", "stability", "show", "plot", "demo", "homogenize", "response")
FENCE = re.compile(r"^```([\w-]*)[^\n]*\n(.*?)^```[ \t]*$", re.S | re.M)
SHELL_LANGS = ("", "sh", "bash", "shell", "console")
OPTION = re.compile(r"(?<![\w-])(--[A-Za-z][\w-]*)")
#: Tokens that stand for a value the reader fills in (FILE, DIR, COMMAND, ...).
PLACEHOLDER = re.compile(r"^[A-Z][A-Z0-9_]*$|\.\.\.|[<>{}|\[\]]")


def _line_of(offset: int) -> int:
    return TEXT.count("\n", 0, offset) + 1


def _blocks(langs: tuple[str, ...]) -> list[tuple[int, str]]:
    """(line, body) of the fenced blocks whose language is in ``langs``."""
    return [(_line_of(m.start()), m.group(2)) for m in FENCE.finditer(TEXT) if m.group(1) in langs]


def _prose(text: str) -> str:
    """The text without its fenced blocks."""
    return FENCE.sub("", text)


def _code_spans(text: str) -> list[str]:
    """Inline code spans of the prose (a span may wrap onto the next line)."""
    return [" ".join(s.split()) for s in re.findall(r"`([^`]+)`", _prose(text))]


def _snippets() -> list[tuple[str, bool]]:
    """(text, is_shell_line): inline code spans and the lines of the shell blocks."""
    out = [(span, False) for span in _code_spans(TEXT)]
    for _, body in _blocks(SHELL_LANGS):
        out += [(line.strip().removeprefix("$ "), True) for line in body.splitlines()]
    return out


@dataclass(frozen=True)
class Invocation:
    source: str
    global_args: tuple[str, ...]
    command: str | None
    args: tuple[str, ...]

    def options(self) -> list[tuple[str | None, str]]:
        """(command or None for the main parser, option) for every ``--option`` written."""
        found = [(None, t.split("=")[0]) for t in self.global_args if t.startswith("--")]
        return found + [(self.command, t.split("=")[0]) for t in self.args if t.startswith("--")]

    def concrete(self) -> bool:
        """A command line one can run as written (no placeholder, not asking for help)."""
        tokens = (*self.global_args, *self.args)
        return (
            self.command is not None
            and not any(PLACEHOLDER.search(t) for t in tokens)
            and not any(t in ("-h", "--help") for t in tokens)
        )


def _invocations() -> list[Invocation]:
    found = []
    for text, shell in _snippets():
        try:
            tokens = shlex.split(text, comments=shell)
        except ValueError:
            tokens = text.split()
        for i, token in enumerate(tokens):
            if token != "rgflow" and not token.endswith("/rgflow"):
                continue
            rest = tokens[i + 1 :]
            j = 0
            while j < len(rest) and rest[j].startswith("-"):
                j += 1
            if j < len(rest) and rest[j] in COMMANDS:
                found.append(Invocation(text, tuple(rest[:j]), rest[j], tuple(rest[j + 1 :])))
            else:
                found.append(Invocation(text, tuple(rest[:j]), None, ()))
    return found


def _parsers() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return parser, dict(sub.choices)


def _option_strings(parser: argparse.ArgumentParser) -> set[str]:
    return {s for action in parser._actions for s in action.option_strings}


def _command_sections() -> dict[str, str]:
    """Text of each ``### `rgflow COMMAND ...` `` section, up to the next heading."""
    fences = [m.span() for m in FENCE.finditer(TEXT)]
    headings = [  # headings of levels 1-3, not comment lines of a fenced block
        m
        for m in re.finditer(r"^#{1,3} .*$", TEXT, re.M)
        if not any(a <= m.start() < b for a, b in fences)
    ]
    sections = {}
    for k, m in enumerate(headings):
        command = re.fullmatch(r"### `rgflow (\w+)[^`]*`[ \t]*", m.group(0))
        if command:
            end = headings[k + 1].start() if k + 1 < len(headings) else len(TEXT)
            sections[command.group(1)] = TEXT[m.end() : end]
    return sections


INVOCATIONS = _invocations()
PYTHON_BLOCKS = _blocks(("python",))


def test_readme_has_commands_and_code():
    assert {inv.command for inv in INVOCATIONS} >= {"scan", "plot"}
    assert PYTHON_BLOCKS
    assert set(_command_sections()) == set(COMMANDS)


@pytest.mark.parametrize("inv", INVOCATIONS, ids=lambda inv: inv.source[:60])
def test_readme_command_options_exist(inv):
    main, subs = _parsers()
    for command, option in inv.options():
        parser = main if command is None else subs[command]
        name = "rgflow" if command is None else f"rgflow {command}"
        assert option in _option_strings(parser), (
            f"README writes {option!r} for {name!r} ({inv.source!r}); its options are "
            f"{sorted(_option_strings(parser))}"
        )


@pytest.mark.parametrize("command", COMMANDS)
def test_readme_command_sections_name_only_real_options(command):
    """The section of each command names only that command's options (the full list is the
    generated reference's, test_every_option_is_documented_in_the_reference)."""
    section = _command_sections()[command]
    spans = _code_spans(section)
    for _, body in _blocks(SHELL_LANGS):
        if body in section:
            spans += [line.split("#")[0] for line in body.splitlines()]
    written = {opt for span in spans for opt in OPTION.findall(span)}
    options = _option_strings(_parsers()[1][command]) - {"-h", "--help"}
    assert written - {"--help"} <= options, f"rgflow {command}: unknown {written - options}"


@pytest.mark.parametrize("command", COMMANDS)
def test_every_option_is_documented_in_the_reference(command):
    """The reference renders each command's parser (sphinx-argparse on build_parser), so an
    option is documented there exactly when it has a help text: every option must have one."""
    reference = (REPO / "docs" / "reference" / "cli.rst").read_text()
    assert ":module: rgflow.cli" in reference and ":func: build_parser" in reference
    parser = _parsers()[1][command]
    assert parser.description or parser.format_usage()
    undocumented = [
        action.option_strings or [action.dest]
        for action in parser._actions
        if action.help in (None, "", argparse.SUPPRESS) and action.dest != "help"
    ]
    assert undocumented == [], f"rgflow {command}: options without help {undocumented}"


def test_readme_bare_options_exist():
    """An option written alone (`--x ...`) anywhere in the prose is an option of rgflow."""
    main, subs = _parsers()
    known = _option_strings(main).union(*(_option_strings(p) for p in subs.values()))
    bare = {OPTION.match(span).group(1) for span in _code_spans(TEXT) if OPTION.match(span)}
    assert bare, "README names no option on its own"
    assert bare <= known, f"README names options no rgflow command has: {sorted(bare - known)}"


def _values(args: tuple[str, ...], option: str) -> list[str]:
    values, taking = [], False
    for token in args:
        if token.startswith("--"):
            taking = token == option
        elif taking:
            values.append(token)
    return values


CONCRETE = [inv for inv in INVOCATIONS if inv.concrete()]


@pytest.mark.parametrize("inv", CONCRETE, ids=lambda inv: inv.source[:60])
def test_readme_command_lines_parse(inv, tmp_path):
    """Concrete command lines are accepted, with allowed values."""
    argv = [*inv.global_args, inv.command, *inv.args]
    config = _values(inv.args, "--config")
    if config:  # the TOML example of the README stands for the file it names
        toml = _blocks(("toml",))
        assert toml, f"{inv.source!r} names a config file but README has no TOML example"
        path = tmp_path / Path(config[0]).name
        path.write_text(toml[0][1])
        argv[argv.index(config[0])] = str(path)
    try:
        args = cli.build_parser().parse_args(argv)
    except (UsageError, SystemExit) as exc:
        pytest.fail(f"README command {inv.source!r} is rejected: {exc}")
    if inv.command == "plot":
        for kind in args.kind or []:
            assert kind in KINDS, f"{inv.source!r}: kind {kind!r} not in {KINDS}"
    if inv.command == "scan":
        assert (args.preset or "default") in scan_config.PRESETS, inv.source
        fields = {
            name: tuple(v) if isinstance(v, list) else v
            for name in scan_config.CONFIG_TYPES
            if (v := getattr(args, name)) is not None
            and not (name == "generations" and not isinstance(v, int))  # e.g. "auto"
        }
        scan_spec.validate_spec(replace(scan_spec.ScanSpec(), **fields))


def _line_id(value) -> str | None:
    return f"line{value}" if isinstance(value, int) else None


@pytest.mark.parametrize("line,body", _blocks(("toml",)), ids=_line_id)
def test_readme_toml_is_a_valid_config(line, body, tmp_path):
    path = tmp_path / "config.toml"
    path.write_text(body)
    args = cli.build_parser().parse_args(["scan", "--config", str(path)])
    scan_config.scan_spec(args)  # raises UsageError / ValueError on an unknown key or a bad value


def test_readme_make_targets_exist():
    makefile = (REPO / "Makefile").read_text()
    targets = set(re.findall(r"^([A-Za-z][\w-]*)\s*:(?!=)", makefile, re.M))
    written = set()
    for text, shell in _snippets():
        tokens = text.split("#")[0].split() if shell else text.split()
        written |= {tokens[i + 1] for i, t in enumerate(tokens[:-1]) if t == "make"}
    assert written, "README names no make target"
    assert written <= targets, f"README names make targets the Makefile lacks: {written - targets}"


def test_readme_local_links_exist():
    links = re.findall(r"\]\(([^)\s#]+)(?:#[^)]*)?\)", _prose(TEXT))
    local = [link for link in links if "://" not in link and not link.startswith("mailto:")]
    assert local
    missing = [link for link in local if not (REPO / link).exists()]
    assert not missing, f"README links to missing files: {missing}"


@pytest.mark.slow
@pytest.mark.parametrize("line,code", PYTHON_BLOCKS, ids=_line_id)
def test_readme_python_block_runs(line, code, tmp_path):
    """Each ```python block runs as written, alone, in a fresh interpreter in an empty folder."""
    script = tmp_path / f"readme_line{line}.py"
    script.write_text(code)
    proc = subprocess.run(
        [sys.executable, str(script)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=1800,  # the first run on a fresh machine compiles the kernels
    )
    assert proc.returncode == 0, (
        f"README.md python block at line {line} failed (exit {proc.returncode}):\n"
        f"{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    )
    # each example shows a result one can recognise, not bare numbers
    out = proc.stdout
    assert out.strip() and "nan" not in out.lower(), out
    if "run_scan(" in code:  # every verdict with what decided it and why
        verdicts = [ln for ln in out.splitlines() if re.match(r"^d=\d .*: \S+$", ln)]
        assert verdicts and out.count("  decided by ") == out.count("  because ") == len(verdicts)
        assert "+-" in out
    if "growth_rates(" in code:  # rates with their errors
        assert re.search(r"rate [-+]\d\.\d+ \+- \d\.\d+", out), out
    if "stability_table(" in code:  # every row's rate next to its standard error and verdict
        header = out.splitlines()[0].split()
        assert {"rate/gen", "se", "route", "verdict"} <= set(header), header
    for name in re.findall(r"savefig\(\"([^\"]+)\"\)", code):  # figures saved, and said so
        assert (tmp_path / name).is_file() and name in out, name
