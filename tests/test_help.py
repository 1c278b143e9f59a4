"""Help texts and messages speak to physicists: every command and option says what it means,
defaults read as one types them, no module paths or internal names, no pickle advice."""

from __future__ import annotations

import argparse
import io
import re
import zipfile

import numpy as np
import pytest

from rgflow import cli
from rgflow.errors import InputError
from rgflow.files.arrays import load_failure
from rgflow.scan import spec as scan_spec
from rgflow.scan import store
from rgflow.scan.tasks import tasks_of


def _commands() -> dict[str, argparse.ArgumentParser]:
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _help(parser: argparse.ArgumentParser) -> str:
    return " ".join(parser.format_help().split())  # one line: wrapping never hides a match


COMMANDS = _commands()


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_command_has_a_description_and_no_developer_words(name):
    parser = COMMANDS[name]
    assert parser.description and len(parser.description.split()) >= 12, name
    text = _help(parser)
    assert not re.search(r"\brgflow\.[a-z_]+\.", text), f"module path in rgflow {name} --help"
    assert "preset's)" not in text
    # defaults as one types them, not Python tuples or lists
    assert not re.search(r"\((?:'|\d+(?:\.\d+)?,)|\['", text), text


def test_scan_options_say_what_they_mean():
    text = _help(COMMANDS["scan"])
    for mode in ("pool", "lattice"):  # --modes: each mode explained
        assert re.search(rf"--modes .*\b{mode} \(", text), mode
    for name in scan_spec.SCAN_ENSEMBLES:  # every ensemble with a description
        assert re.search(rf"\b{name} \(", text), name
    assert "default 2 3" in text and "default 32768" in text


def test_homogenize_method_explains_each_choice():
    action = next(a for a in COMMANDS["homogenize"]._actions if "--method" in a.option_strings)
    assert "linear algebra (default" not in action.help
    for choice in action.choices:
        assert re.search(rf"\b{choice} \(", action.help), choice


def _numpy_error(data: bytes, key: str | None = "chi") -> BaseException:
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as archive:
            archive[key]
    except Exception as exc:  # what numpy raises for this file
        return exc
    raise AssertionError("numpy read the file")


def test_load_failures_never_repeat_numpy_pickle_advice():
    buffer = io.BytesIO()
    np.savez(buffer, chi=np.array([{}], dtype=object))
    objects = buffer.getvalue()
    cases = {
        "garbage": b"not an archive at all " * 8,
        "objects": objects,
        "truncated": objects[: len(objects) // 2],
    }
    for name, data in cases.items():
        exc = _numpy_error(data)
        phrase = load_failure(exc)
        assert "pickle" not in phrase.lower() and "unsafe" not in phrase.lower(), (name, phrase)
        assert "pickle" in str(exc).lower() or name != "garbage"  # numpy's own advice, avoided
    assert "truncated" in load_failure(zipfile.BadZipFile("File is not a zip file"))
    assert "checksum" in load_failure(zipfile.BadZipFile("Bad CRC-32 for file 'chi.npy'"))


def test_a_damaged_task_file_is_named_without_pickle_advice(tmp_path):
    spec = scan_spec.validate_spec(scan_spec.ScanSpec(dims=(2,), ensembles=("near_fpa",),
                                                      eps=(0.01,), offset=(0.0,), n=(64,),
                                                      generations=2, replicas=2))
    store.prepare_folder(tmp_path, spec)
    task = tasks_of(spec)[0]
    path = store.task_path(tmp_path, task)
    path.write_bytes(b"this is not a task file " * 8)
    with pytest.raises(InputError) as err:
        store.load_task(tmp_path, task)
    message = str(err.value)
    assert str(path) in message and "delete it" in message
    assert "pickle" not in message.lower() and "allow_pickle" not in message


def test_a_first_compile_announces_itself_once_on_stderr(monkeypatch, capsys):
    from rgflow import warmup
    from rgflow.cli._args import announce_compile

    monkeypatch.setattr(warmup, "cached", lambda names: False)
    assert announce_compile("demo")
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "compiling the numba kernels" in err
    monkeypatch.setattr(warmup, "cached", lambda names: True)
    assert not announce_compile("demo")
    assert capsys.readouterr().err == ""


def test_compile_markers_are_kernels_that_exist():
    import importlib
    import pkgutil

    import rgflow.kernels
    from rgflow import warmup

    names = set()
    for info in pkgutil.iter_modules(rgflow.kernels.__path__):
        names |= set(vars(importlib.import_module(f"rgflow.kernels.{info.name}")))
    markers = {m for ms in warmup.COMMAND_MARKERS.values() for m in ms}
    markers |= {m for ms in warmup.MARKERS.values() for m in ms}
    assert markers <= names, markers - names
    assert set(warmup.COMMAND_MARKERS) == {"demo", "stability", "homogenize", "response"}


def _compile_in_rgflow_module():
    """Compile a tiny kernel whose module is inside rgflow (a fresh one each call: a real
    numba compile, as the first call of an rgflow kernel does)."""
    import types

    import numba

    module = types.ModuleType("rgflow._compile_probe")

    def probe(x):
        return x + 1.0

    probe.__module__ = module.__name__
    return numba.njit(cache=False)(probe)(1.0)


def test_the_first_compile_from_the_api_says_so_once_as_a_warning(monkeypatch):
    """rgflow.notices: a CompileNotice through warnings (the numerics print nothing), on the
    first compile of an rgflow kernel only, attributed to the caller's line."""
    import warnings

    import numba

    from rgflow import notices

    notices.install()
    monkeypatch.setitem(notices._state, "said", False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        numba.njit(cache=False)(lambda x: x * 2.0)(1.0)  # not rgflow's: no notice
        assert not [w for w in caught if issubclass(w.category, notices.CompileNotice)]
        _compile_in_rgflow_module()
        _compile_in_rgflow_module()  # a second compile: no second notice
    import rgflow

    assert rgflow.CompileNotice is notices.CompileNotice
    said = [w for w in caught if issubclass(w.category, rgflow.CompileNotice)]
    assert len(said) == 1, [str(w.message) for w in caught]
    assert "compiling the numba kernels" in str(said[0].message)
    assert said[0].filename == __file__  # the caller's line, not numba's


def test_the_command_line_silences_the_api_notice(monkeypatch, tmp_path, capsys):
    """The rgflow command announces compiles in its own words (announce_compile): no
    second message from the API's notice."""
    import warnings

    from rgflow import notices

    notices.install()
    monkeypatch.setitem(notices._state, "said", False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert cli.main(["show", str(tmp_path / "missing.nc")]) == 2
        _compile_in_rgflow_module()
    assert not [w for w in caught if issubclass(w.category, notices.CompileNotice)]
