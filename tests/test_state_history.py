"""Tests for rfrl.StateHistory: the per-run ring buffers S_N on TorchRL storage."""

from __future__ import annotations

import io

import pytest
import torch
from tensordict import TensorDict

from rfrl import StateHistory


def _entry(keys, extra=None):
    keys = torch.as_tensor(keys)
    b = keys.shape[0]
    data = {"_key": keys, "_valid": torch.stack([keys % 2 == 0, keys % 3 == 0], -1)}
    if extra is not None:
        data.update(extra)
    return TensorDict(data, batch_size=[b])


def _keys(h, row):
    """Row ``row``'s entries, newest first."""
    n = int(h.length[row])
    return h.newest_first()["_key"][row, :n].tolist()


def _all(b):
    return torch.ones(b, dtype=torch.bool)


# -- construction ----------------------------------------------------------------------
def test_int_length_needs_batch_size():
    with pytest.raises(ValueError, match="batch_size"):
        StateHistory(3)


def test_length_tensor_must_match_batch_size():
    with pytest.raises(ValueError, match="batch_size"):
        StateHistory(torch.tensor([1, 2]), batch_size=3)


@pytest.mark.parametrize("n", [-1, torch.tensor([2, -3])])
def test_negative_length_raises(n):
    with pytest.raises(ValueError, match=">= 0"):
        StateHistory(n, batch_size=2)


def test_sizes():
    h = StateHistory(torch.tensor([0, 2, 5]))
    assert h.batch_size == 3 and h.max_length == 5
    assert h.capacity.tolist() == [0, 2, 5] and h.length.tolist() == [0, 0, 0]
    assert h.enabled.tolist() == [False, True, True]
    assert StateHistory(0, batch_size=2).max_length == 1
    assert h.storage is None


# -- push / evict ----------------------------------------------------------------------
def test_push_evicts_the_oldest_at_capacity():
    h = StateHistory(3, batch_size=1)
    for s in range(5):
        h.push(_entry([s]), _all(1))
        assert h.length.item() == min(s + 1, 3)
        assert _keys(h, 0) == list(range(s, max(s - 3, -1), -1))
    assert _keys(h, 0) == [4, 3, 2]
    # every field of the entry travels with it
    nf = h.newest_first()
    assert nf.batch_size == (1, 3)
    assert nf["_valid"][0].tolist() == [[True, False], [False, True], [True, False]]


def test_push_only_where_set():
    h = StateHistory(3, batch_size=2)
    h.push(_entry([1, 10]), torch.tensor([True, False]))
    h.push(_entry([2, 20]), torch.tensor([True, True]))
    h.push(_entry([3, 30]), torch.tensor([False, True]))
    assert _keys(h, 0) == [2, 1] and _keys(h, 1) == [30, 20]
    assert h.length.tolist() == [2, 2]


def test_per_run_length_including_zero():
    h = StateHistory(torch.tensor([0, 1, 3, 4]))
    for s in range(6):
        h.push(_entry([s, s + 10, s + 20, s + 30]), _all(4))
    assert h.length.tolist() == [0, 1, 3, 4]
    assert _keys(h, 0) == []
    assert _keys(h, 1) == [15]
    assert _keys(h, 2) == [25, 24, 23]
    assert _keys(h, 3) == [35, 34, 33, 32]
    # a run with N = 0 never gets a slot
    assert h.advance(_all(4))[0].item() == -1


def test_advance_and_write():
    h = StateHistory(2, batch_size=2)
    slots = h.advance(torch.tensor([True, False]))
    assert slots.tolist() == [0, -1] and h.length.tolist() == [1, 0]
    h.write(_entry([7, 8]), slots)
    assert _keys(h, 0) == [7] and _keys(h, 1) == []
    slots = h.advance(_all(2))
    assert slots.tolist() == [1, 0]
    h.write(_entry([9, 10]), slots)
    assert _keys(h, 0) == [9, 7] and _keys(h, 1) == [10]
    assert h.advance(_all(2)).tolist() == [0, 1]  # wraps around


# -- truncate / clear ------------------------------------------------------------------
def test_truncate_drops_the_newest():
    h = StateHistory(4, batch_size=3)
    for s in range(6):
        h.push(_entry([s, s, s]), _all(3))
    h.truncate(torch.tensor([0, 1, 3]))
    assert _keys(h, 0) == [5, 4, 3, 2]
    assert _keys(h, 1) == [4, 3, 2]
    assert _keys(h, 2) == [2]
    # the next push goes after the new newest entry (overwriting the dropped slot)
    h.push(_entry([9, 9, 9]), _all(3))
    assert _keys(h, 0) == [9, 5, 4, 3]
    assert _keys(h, 1) == [9, 4, 3, 2]
    assert _keys(h, 2) == [9, 2]


def test_truncate_where_and_clamp():
    h = StateHistory(3, batch_size=2)
    for s in range(2):
        h.push(_entry([s, s]), _all(2))
    h.truncate(torch.tensor([1, 1]), where=torch.tensor([False, True]))
    assert h.length.tolist() == [2, 1]
    h.truncate(torch.tensor([10, 10]))  # more than the length: everything goes, no wrap
    assert h.length.tolist() == [0, 0]
    h.push(_entry([5, 6]), _all(2))
    assert _keys(h, 0) == [5] and _keys(h, 1) == [6]


def test_clear():
    h = StateHistory(3, batch_size=2)
    for s in range(3):
        h.push(_entry([s, s]), _all(2))
    h.clear(torch.tensor([True, False]))
    assert h.length.tolist() == [0, 3] and h.cursor[0].item() == 0
    h.push(_entry([7, 7]), _all(2))
    assert _keys(h, 0) == [7] and _keys(h, 1) == [7, 2, 1]


# -- reading ---------------------------------------------------------------------------
def test_distances_uniform_length():
    h = StateHistory(3, batch_size=2)
    for s in range(4):
        h.push(_entry([s, s]), torch.tensor([True, s < 2]))
    d, filled = h.distances()
    assert d.shape == filled.shape == (3, 2)
    data = h.entries()
    for b in range(2):
        got = sorted((int(d[i, b]), int(data["_key"][i, b])) for i in range(3) if filled[i, b])
        assert [k for _, k in got] == _keys(h, b)
        assert [dd for dd, _ in got] == list(range(int(h.length[b])))


def test_distances_per_run_length():
    h = StateHistory(torch.tensor([2, 4]))
    for s in range(3):
        h.push(_entry([s, s]), _all(2))
    _d, filled = h.distances()
    assert filled.sum(0).tolist() == h.length.tolist() == [2, 3]


def test_gather():
    h = StateHistory(3, batch_size=2)
    for s in range(3):
        h.push(_entry([s, s + 10]), _all(2))
    got = h.gather(torch.tensor([0, 2]))
    assert got.batch_size == (2,)
    assert got["_key"].tolist() == [0, 12]
    assert got["_valid"].tolist() == [[True, True], [True, True]]  # 0 and 12: even, multiple of 3
    assert h.gather(torch.tensor([1, 1]))["_key"].tolist() == [1, 11]


def test_arrays_are_live_views():
    h = StateHistory(3, batch_size=1)
    for s in range(3):
        h.push(_entry([s]), _all(1))
    _cursor, length, ring, keys, valid = h.arrays()
    assert (length.tolist(), ring.tolist(), keys.shape, valid.shape) == ([3], [3], (3, 1), (3, 1, 2))
    length[0] = 1  # what the recovery kernel does in place
    assert h.length.item() == 1 and _keys(h, 0) == [2]


# -- state_dict ------------------------------------------------------------------------
def _filled_history():
    h = StateHistory(torch.tensor([1, 3, 0]))
    for s in range(5):
        h.push(_entry([s, s + 10, s + 20], {"position": torch.tensor([s, -s, 0])}), torch.tensor([True, s != 2, True]))
    h.truncate(torch.tensor([0, 1, 0]))
    return h


def test_state_dict_round_trip():
    h = _filled_history()
    sd = h.state_dict()
    assert {"capacity", "length", "cursor", "_extra_state"} <= set(sd)
    buf = io.BytesIO()
    torch.save(sd, buf)
    buf.seek(0)
    fresh = StateHistory(torch.tensor([1, 3, 0]))
    fresh.load_state_dict(torch.load(buf, weights_only=True))
    for b in range(3):
        assert _keys(fresh, b) == _keys(h, b)
    assert torch.equal(fresh.entries()["position"], h.entries()["position"])
    assert torch.equal(fresh.entries()["_valid"], h.entries()["_valid"])
    # the restored history behaves identically afterwards
    for s in range(5, 9):
        for hist in (h, fresh):
            hist.push(_entry([s, s + 10, s + 20], {"position": torch.tensor([s, -s, 0])}), _all(3))
        assert [_keys(fresh, b) for b in range(3)] == [_keys(h, b) for b in range(3)]
    # and owns its storage
    assert fresh.entries()["_key"].data_ptr() != h.entries()["_key"].data_ptr()


def test_state_dict_round_trip_in_memory():
    h = _filled_history()
    fresh = StateHistory(torch.tensor([1, 3, 0]))
    fresh.load_state_dict(h.state_dict())
    assert [_keys(fresh, b) for b in range(3)] == [_keys(h, b) for b in range(3)]


def test_state_dict_of_an_unused_history():
    h = StateHistory(2, batch_size=2)
    assert h.get_extra_state() is None
    fresh = StateHistory(2, batch_size=2)
    fresh.push(_entry([1, 2]), _all(2))
    fresh.load_state_dict(h.state_dict())
    assert fresh.storage is None and fresh.length.tolist() == [0, 0]


def test_set_extra_state_directly():
    h = _filled_history()
    fresh = StateHistory(torch.tensor([1, 3, 0]))
    fresh.set_extra_state(h.get_extra_state())
    assert torch.equal(fresh.entries()["_key"], h.entries()["_key"])
    assert fresh.entries().batch_size == (3, 3)


def test_state_dict_round_trip_with_nested_keys():
    h = StateHistory(2, batch_size=1)
    for s in range(2):
        h.push(_entry([s], {("agent", "pos"): torch.tensor([[s, s]])}), _all(1))
    fresh = StateHistory(2, batch_size=1)
    fresh.load_state_dict(h.state_dict())
    assert torch.equal(fresh.newest_first()["agent", "pos"], h.newest_first()["agent", "pos"])
    fresh.push(_entry([5], {("agent", "pos"): torch.tensor([[5, 5]])}), _all(1))
