"""``rgflow response`` (rgflow.cli.response), driven through its own argparse parser."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from rgflow import representation as rep
from rgflow.cli import response as response_cli
from rgflow.errors import InputError


def parse(argv):
    parser = argparse.ArgumentParser()
    response_cli.add_parser(parser.add_subparsers())
    return parser.parse_args(["response", *argv])


def test_fpa_field_file_prints_exact_rays_and_writes_results(tmp_path, capsys):
    q = np.array([[[1.0, 0.0], [0.0, -1.0]]])
    path = tmp_path / "fpa.npy"
    np.save(path, np.broadcast_to(rep.q_to_p(q), (32, 8, 2, 2, 2, 2)))
    args = parse(["--field", str(path), "--report-depths", "0", "8", "--out", str(tmp_path)])
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "method march" in text
    row = [line for line in text.splitlines() if line.strip().startswith("8 ")][0].split()
    assert float(row[1]) == pytest.approx(1.0)  # sum s_zz
    assert float(row[5]) == pytest.approx(64.0)  # M2 = z^2 (two rays at +-z)
    with np.load(tmp_path / "response.npz") as saved:
        assert saved["stress"].shape == (9, 32, 2, 2)
    meta = json.loads((tmp_path / "response.json").read_text())
    assert meta["method"] == "march" and "rgflow_version" in meta and "git_commit" in meta
    assert meta["source"] == {"field": str(path.resolve())} and meta["limiter"] == "vanleer"
    assert not [p for p in tmp_path.iterdir() if p.suffix == ".tmp"]  # atomic: no temporaries
    assert (tmp_path / "figures" / "profiles.png").exists()


def test_elliptic_ensemble_and_refusals(capsys):
    args = parse(["--ensemble", "near_pressureless", "--eps", "0.1", "--width", "32",
                  "--depth", "16"])  # fmt: skip
    assert args.func(args) == 0
    assert "method elliptic" in capsys.readouterr().out
    with pytest.raises(InputError, match="exactly one"):
        args = parse([])
        args.func(args)
    with pytest.raises(InputError, match="--ensemble"):
        args = parse(["--ensemble", "staggered"])
        args.func(args)
    with pytest.raises(InputError, match="report-depths"):
        args = parse(["--ensemble", "near_fpa", "--width", "16", "--depth", "4",
                      "--report-depths", "9"])  # fmt: skip
        args.func(args)


def test_d3_field_file_is_refused_in_one_line(tmp_path):
    path = tmp_path / "d3.npy"
    np.save(path, np.zeros((2, 2, 2, 3, 3, 3, 3)))
    args = parse(["--field", str(path)])
    with pytest.raises(InputError, match="d = 2 fields"):
        args.func(args)
