"""TickStore: one message per row, decoded at arrival, blocks left behind moved to disk and read back
exactly; repeats, different messages and stale rows told apart."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rfpid_bringup.tick_store import NEW, OTHER, SAME, STALE, TickStore

pytestmark = pytest.mark.core


def pack(*values: float) -> bytes:
    return struct.pack(f"<{len(values)}d", *values)


def read_pair(raw: bytes):
    return struct.unpack("<2d", raw) if len(raw) == 16 else None


def test_a_repeat_is_same_a_different_message_is_other_and_the_first_stays():
    store = TickStore(2, read_pair, horizon=10, block=8)
    assert store.put(3, pack(1.0, 2.0)) == NEW
    assert store.put(3, pack(1.0, 2.0)) == SAME
    assert store.put(3, pack(9.0, 9.0)) == OTHER
    assert store.row(3).tolist() == [1.0, 2.0]
    assert store.count == 1


def test_an_unreadable_message_holds_its_row_but_gives_no_values():
    store = TickStore(2, read_pair, horizon=10, block=8)
    assert store.put(0, b"short") == NEW
    assert store.has(0) and store.row(0) is None
    assert store.absent(0) == (0, -1)
    indices, values = store.rows(0)
    assert indices.tolist() == [] and values.shape == (0, 2)


def test_a_decoder_that_raises_makes_the_message_unreadable():
    def broken(raw):
        raise ValueError("layout")
    store = TickStore(2, broken, horizon=0, block=4)
    assert store.put(1, pack(1.0, 2.0)) == NEW
    assert store.row(1) is None and store.has(1)


def test_absent_counts_gaps_and_rows_never_reached():
    store = TickStore(2, read_pair, horizon=10, block=8)
    for i in (0, 1, 3):
        store.put(i, pack(i, i))
    assert store.absent(3) == (1, 2)
    assert store.absent(5) == (3, 2)      # 2, 4, 5
    assert TickStore(2, read_pair, 1).absent(2) == (3, 0)


def test_blocks_behind_the_horizon_go_to_disk_and_read_back_bit_for_bit():
    rng = np.random.default_rng(7)
    data = rng.standard_normal((50, 2)) * 1e3
    store = TickStore(2, read_pair, horizon=5, block=8)
    for i, (a, b) in enumerate(data):
        if i != 20:                       # one row never arrives
            store.put(i, pack(a, b))
        store.spill(front=i)
    assert store.spilled_below == 40      # blocks 0..4 end at 40 ≤ 49 - 5
    assert len(store._values) <= 2        # what stays in memory: the blocks inside the horizon
    indices, values = store.rows(49)
    assert indices.tolist() == [i for i in range(50) if i != 20]
    assert np.array_equal(values, data[indices])
    assert store.absent(49) == (1, 20)
    store.close()


def test_a_message_for_a_row_on_disk_is_stale_and_changes_nothing():
    store = TickStore(2, read_pair, horizon=0, block=4)
    for i in range(8):
        store.put(i, pack(i, -i))
    store.spill(front=8)
    assert store.spilled_below == 8
    assert store.put(2, pack(99.0, 99.0)) == STALE
    assert store.put(5, pack(5.0, -5.0)) == STALE
    assert store.rows(7)[1][2].tolist() == [2.0, -2.0]
    assert store.row(2) is None           # on disk: not offered for settling any more


def test_replace_settles_a_row_in_memory():
    store = TickStore(2, read_pair, horizon=10, block=8)
    store.put(1, pack(float("nan"), 0.0))
    store.replace(1, np.array([3.0, 4.0]))
    assert store.row(1).tolist() == [3.0, 4.0]
    store.replace(1, None)
    assert store.row(1) is None and store.has(1)


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match="columns 0"):
        TickStore(0, read_pair, 1)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 300), st.floats(allow_nan=False, allow_infinity=False)), max_size=200),
       st.integers(1, 16), st.integers(0, 40))
def test_any_arrival_order_keeps_the_first_message_of_each_row(arrivals, block, horizon):
    """An independent model (a dict of first arrivals; the blocks that got a message, written out
    once they end ``horizon`` rows before the newest row) against the store."""
    store = TickStore(2, read_pair, horizon=horizon, block=block)
    first: dict[int, float] = {}
    front, spilled_below = -1, 0
    for i, x in arrivals:
        answer = store.put(i, pack(x, 0.0))
        if i < spilled_below:
            assert answer == STALE
            continue
        if i in first:
            assert answer == (SAME if pack(first[i], 0.0) == pack(x, 0.0) else OTHER)
        else:
            assert answer == NEW
            first[i] = x
        front = max(front, i)
        store.spill(front)
        ends = [(r // block + 1) * block for r in first]
        spilled_below = max([e for e in ends if e + horizon <= front], default=spilled_below)
        assert store.spilled_below == spilled_below
    indices, values = store.rows(300)
    assert indices.tolist() == sorted(first)
    assert values[:, 0].tolist() == [first[i] for i in sorted(first)]
