"""Coarse fields of the response study (rgflow.response.coarse) against the project's rule."""

from __future__ import annotations

import numpy as np
import pytest

from rgflow import ensembles as ens
from rgflow import representation as rep
from rgflow.errors import InputError
from rgflow.homogenize import hierarchical_rule
from rgflow.response.coarse import block_naive, block_rule


def field(n_cols, n_rows, seed):
    rows = ens.draw_ensemble(2, "near_fpa", n_cols * n_rows, seed, eps=0.3)
    return rep.rows_to_p(rows).reshape(n_cols, n_rows, 2, 2, 2, 2)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_block_rule_is_hierarchical_rule_of_every_block(k):
    f = field(16, 24, seed=k)
    coarse = block_rule(f, k)
    b = 2**k
    for x in range(0, 16, b):
        for z in range(0, 24, b):
            expected = hierarchical_rule(f[x:x + b, z:z + b])
            block = coarse[x:x + b, z:z + b]
            assert rep.projector_distance(expected, block[0, 0]) < 1e-12
            assert np.all(block == block[0, 0])  # painted on every cell


def test_block_naive_is_the_sign_aligned_mean():
    f = field(8, 8, seed=4)
    f[1, 0] *= -1.0  # a gauge flip of one cell changes nothing
    q = rep.p_to_q(f)[..., 0, :, :]
    q = q / np.linalg.norm(q, axis=(-1, -2), keepdims=True)
    aligned = q * np.sign(np.einsum("...ij,ij->...", q, q[0, 0]))[..., None, None]
    mean = aligned[:4, :4].mean(axis=(0, 1))
    got = rep.p_to_q(block_naive(f, 2)[0, 0][None])[0, 0]
    assert rep.projector_distance(rep.q_to_p(mean[None, None])[0], rep.q_to_p(got[None, None])[0]) \
        < 1e-12
    with pytest.raises(InputError, match="multiple of 2"):
        block_naive(field(6, 8, seed=1), 2)


@pytest.mark.parametrize("oblique", [False, True])
def test_block_rule_d3_is_hierarchical_rule_of_every_block(oblique):
    rows = ens.draw_ensemble(3, "gaussian", 4 * 4 * 8, seed=9)
    f = rep.rows_to_p(rows).reshape(4, 4, 8, 3, 3, 3, 3)
    normals = None
    if oblique:
        rng = np.random.default_rng(2)
        normals = rng.standard_normal((6, 3))
        normals = list(normals / np.linalg.norm(normals, axis=1, keepdims=True))
    coarse = block_rule(f, 2, normals)
    for z in (0, 4):
        expected = hierarchical_rule(f[:, :, z:z + 4], normals)
        assert rep.projector_distance(expected, coarse[0, 0, z]) < 1e-10
        assert np.all(coarse[:, :, z:z + 4] == coarse[0, 0, z])
