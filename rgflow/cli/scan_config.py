"""``rgflow scan`` options: presets, the TOML configuration file and the default folder."""

from __future__ import annotations

import argparse
import hashlib
import tomllib
from dataclasses import asdict
from pathlib import Path
from typing import Any

from rgflow.errors import UsageError
from rgflow.scan import ScanSpec, checked_spec

PRESETS: dict[str, ScanSpec] = {
    "default": ScanSpec(),
    "quick": ScanSpec(eps=(0.01,), n=(4096,), replicas=2),  # auto generations, small N
}
CONFIG_TYPES: dict[str, tuple[type, ...]] = {
    "dims": (int,),
    "ensembles": (str,),
    "eps": (int, float),
    "offset": (int, float),
    "n": (int,),
    "generations": (int, str),
    "schedules": (str,),
    "modes": (str,),
    "replicas": (int,),
    "seed": (int,),
    "sample_size": (int,),
}
SCALAR_KEYS = ("generations", "replicas", "seed", "sample_size")
EXTRA_CONFIG = {"out": (str,), "workers": (int,), "preset": (str,)}


def generations_arg(text: str) -> int | str:
    """``auto`` or an integer (the range is checked with the rest of the scan's parameters)."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 'auto' or an integer, got {text!r}") from None


def read_config(path: str) -> dict[str, Any]:
    file = Path(path)
    try:
        raw = tomllib.loads(file.read_text())
    except FileNotFoundError:
        raise UsageError(f"--config: file {file} does not exist") from None
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise UsageError(f"--config: {file} is not valid TOML ({exc})") from None
    allowed = {**CONFIG_TYPES, **EXTRA_CONFIG}
    out: dict[str, Any] = {}
    for key, value in raw.items():
        if key not in allowed:
            raise UsageError(
                f"--config: unknown key {key!r} in {file}; allowed: {', '.join(sorted(allowed))}"
            )
        types = allowed[key]
        values = value if isinstance(value, list) else [value]
        scalar_only = key in SCALAR_KEYS or key in EXTRA_CONFIG
        if scalar_only and isinstance(value, list):
            raise UsageError(f"--config: key {key!r} takes a single value, got a list")
        for v in values:
            if isinstance(v, bool) or not isinstance(v, types):
                names = " or ".join(t.__name__ for t in types)
                raise UsageError(f"--config: key {key!r} expects {names}, got {v!r}")
        out[key] = value
    return out


def scan_spec(args: argparse.Namespace) -> tuple[ScanSpec, dict[str, Any]]:
    config = read_config(args.config) if args.config else {}
    preset = args.preset or config.pop("preset", "default")
    if preset not in PRESETS:
        raise UsageError(f"--preset: unknown {preset!r}; allowed: {', '.join(PRESETS)}")
    fields = asdict(PRESETS[preset])
    extras = {k: config.pop(k) for k in list(config) if k in EXTRA_CONFIG}
    fields.update(config)
    for name in CONFIG_TYPES:
        value = getattr(args, name)
        if value is not None:
            fields[name] = value
    return checked_spec(**fields), extras


def default_out(spec: ScanSpec) -> Path:
    digest = hashlib.sha256(spec.to_json().encode()).hexdigest()[:8]
    return Path("rgflow-out") / f"scan-{digest}"
