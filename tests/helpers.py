"""Shared constructors for tests: random constraints built independently of rgflow's kernels."""

from __future__ import annotations

import re

import numpy as np

import rgflow as rg
from rgflow import representation as rep


def random_q(rng: np.random.Generator, n: int, dim: int) -> np.ndarray:
    """Gaussian symmetric rows ``q`` of shape (n, c, d, d)."""
    c = rep.n_constraints(dim)
    q = rng.normal(size=(n, c, dim, dim))
    return q + np.swapaxes(q, -1, -2)


def random_p(rng: np.random.Generator, n: int, dim: int) -> np.ndarray:
    """Gaussian constraints as full tensors ``p`` of shape (n, d, d, d, d)."""
    return rg.q_to_p(random_q(rng, n, dim))


def traceless(q: np.ndarray) -> np.ndarray:
    """Remove the trace of each row (project onto the FPA set)."""
    dim = q.shape[-1]
    tr = np.trace(q, axis1=-2, axis2=-1)
    return q - tr[..., None, None] * np.eye(dim) / dim


def with_identity_row(q: np.ndarray) -> np.ndarray:
    """Replace the first row with the identity (a pressureless constraint)."""
    out = q.copy()
    out[..., 0, :, :] = np.eye(q.shape[-1])
    return out


def random_rotation(rng: np.random.Generator, dim: int) -> np.ndarray:
    """Haar-random proper rotation."""
    a = rng.normal(size=(dim, dim))
    qm, r = np.linalg.qr(a)
    qm = qm * np.sign(np.diag(r))
    if np.linalg.det(qm) < 0:
        qm[:, 0] *= -1
    return qm


def random_unit(rng: np.random.Generator, dim: int) -> np.ndarray:
    v = rng.normal(size=dim)
    return v / np.linalg.norm(v)


# ------------------------------------------------------------- the printed verdict table
def table_blocks(table: str) -> list[list[str]]:
    """The verdict table's blocks: a line ``  k  LABEL  AXES  VERDICT`` and its indented
    lines (decided by, reason, numbers), one block per grid point."""
    out: list[list[str]] = []
    for line in table.splitlines():
        if re.match(r"^\s*\d+  \S", line):
            out.append([line])
        elif out and line.startswith("       ") and line.strip():
            out[-1].append(line)
    return out


def table_field(block: list[str], name: str) -> str:
    lines = [line.split(":", 1)[1].strip() for line in block[1:]
             if line.strip().startswith(name + ":")]
    assert len(lines) == 1, (name, block)
    return lines[0]
