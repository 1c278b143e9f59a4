"""Response figures: they draw the responses' own numbers and refuse bad input."""

from __future__ import annotations

import numpy as np
import pytest

from rgflow import representation as rep
from rgflow.errors import InputError
from rgflow.plot import response as rplot
from rgflow.response import point_load


@pytest.fixture(scope="module")
def fpa_response():
    q = np.array([[[1.0, 0.0], [0.0, -1.0]]])
    return point_load(np.broadcast_to(rep.q_to_p(q), (32, 8, 2, 2, 2, 2)), 16)


def test_profiles_draw_the_rays(fpa_response):
    fig, ax = rplot.profiles({"micro": fpa_response, "copy": fpa_response}, [4, 8])
    assert len(ax.lines) == 2 * 2 + 1  # two fields x two depths, plus the zero line
    x, y = ax.lines[0].get_data()
    assert y.max() == pytest.approx(0.5)
    assert set(x[y > 0.25]) == {-4.0, 4.0}  # rays at x0 +- z, z = 4
    with pytest.raises(InputError, match="depths"):
        rplot.profiles(fpa_response, [9])


def test_second_moment_and_map(fpa_response):
    _, ax = rplot.second_moment(fpa_response)
    z, m2 = ax.lines[0].get_data()
    np.testing.assert_allclose(m2, z**2)  # two rays at +-z of weight 1/2
    _, ax = rplot.stress_map(fpa_response)
    assert ax.rgflow_image.shape == (9, 32)
    with pytest.raises(InputError, match="component"):
        rplot.stress_map(fpa_response, component="yy")
