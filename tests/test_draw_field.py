"""``ensembles.draw_field``: a lattice field is the lattice population laid out in C order."""

import numpy as np
import pytest

from rgflow import ensembles as ens
from rgflow import representation as rep
from rgflow.errors import InputError


@pytest.mark.parametrize("dim, shape", [(2, (6, 4)), (3, (2, 3, 2))])
def test_cells_are_the_members_in_c_order(dim, shape):
    field = ens.draw_field(dim, "near_fpa", shape, 11, eps=0.2)
    rows = ens.draw_ensemble(dim, "near_fpa", int(np.prod(shape)), 11, eps=0.2)
    members = rep.rows_to_p(rows)
    assert field.shape == shape + (dim,) * 4
    for index in [(0,) * len(shape), tuple(n - 1 for n in shape), tuple(n // 2 for n in shape)]:
        member = np.ravel_multi_index(index, shape)
        np.testing.assert_array_equal(field[index], members[member])


def test_staggered_field_is_drawn_on_its_own_grid():
    # staggered needs the grid (its neighbour anticorrelation is along the lattice axes);
    # the field is that lattice population, and a different grid gives a different field.
    field = ens.draw_field(2, "staggered", (4, 6), 3, eps=0.1)
    rows = ens.draw_ensemble(2, "staggered", 24, 3, grid_shape=(4, 6), eps=0.1)
    np.testing.assert_array_equal(field.reshape(24, 2, 2, 2, 2), rep.rows_to_p(rows))
    other = ens.draw_field(2, "staggered", (6, 4), 3, eps=0.1)
    assert not np.array_equal(other.reshape(24, -1), field.reshape(24, -1))


def test_bad_shape_names_the_argument():
    with pytest.raises(InputError, match="shape"):
        ens.draw_field(2, "gaussian", (4, 0), 0)
