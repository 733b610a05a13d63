"""The index of the row classes' ``take`` (rfpid_common.row_index)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rfpid_common.row_index import check_index


def test_keeps_the_order_and_counts_negatives_from_the_end():
    got = check_index([3, -1, 0], 5)
    assert got.dtype == np.intp and got.tolist() == [3, 4, 0]
    assert check_index(np.array([[1], [2]]), 3).tolist() == [1, 2]
    assert check_index([], 0).size == 0 and check_index(np.array([], dtype=int), 4).size == 0


@pytest.mark.parametrize("index", [[5], [-6], [0, 7]])
def test_out_of_range_raises_index_error(index):
    with pytest.raises(IndexError, match="out of range for 5 vehicles"):
        check_index(index, 5)


@pytest.mark.parametrize("index", [[1, 1], [0, -5], [2, 0, 2]])
def test_a_row_kept_twice_raises_value_error(index):
    with pytest.raises(ValueError, match="once"):
        check_index(index, 5)


@settings(max_examples=200, deadline=None)
@given(n=st.integers(1, 30), data=st.data())
def test_any_permutation_of_a_subset_is_kept_as_given(n, data):
    rows = data.draw(st.lists(st.integers(0, n - 1), unique=True, max_size=n))
    signs = data.draw(st.lists(st.booleans(), min_size=len(rows), max_size=len(rows)))
    given_index = [r - n if neg else r for r, neg in zip(rows, signs)]
    assert check_index(given_index, n).tolist() == rows
