"""Tests for rfrl.recovery_target: θ(s) = |valid(s) \\ A_d(s)| and S_r* of Eq. 4."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rfrl.recovery_target import recover_in_place, select_recovery


def _unsafe(b, s, a, pairs=()):
    """``[B, S, A]`` with ``(run, state, action)`` pairs set."""
    out = torch.zeros(b, s, a, dtype=torch.bool)
    for r, st, ac in pairs:
        out[r, st, ac] = True
    return out


def test_docstring_example():
    states = torch.tensor([[2, 1, 0]])
    valid = torch.ones(1, 3, 4, dtype=torch.bool)
    d, theta = select_recovery(states, valid, _unsafe(1, 3, 4, [(0, 2, 1)]))
    assert d.tolist() == [1] and theta.tolist() == [4]


def test_all_equal_theta_stays():
    states = torch.tensor([[3, 2, 1, 0]])
    d, theta = select_recovery(states, torch.ones(1, 4, 4, dtype=torch.bool), _unsafe(1, 4, 4))
    assert d.tolist() == [0] and theta.tolist() == [4]


def test_strictly_increasing_theta_goes_to_the_oldest():
    # θ = 1, 2, 3, 4 from newest to oldest
    states = torch.tensor([[0, 1, 2, 3]])
    pairs = [(0, 0, 0), (0, 0, 1), (0, 0, 2), (0, 1, 0), (0, 1, 1), (0, 2, 0)]
    d, theta = select_recovery(states, torch.ones(1, 4, 4, dtype=torch.bool), _unsafe(1, 4, 4, pairs))
    assert d.tolist() == [3] and theta.tolist() == [4]


def test_tie_goes_to_the_nearest_of_the_best():
    # θ = 2, 3, 2, 3: the maximum 3 at d = 1 and d = 3 -> d = 1
    states = torch.tensor([[0, 1, 2, 3]])
    pairs = [(0, 0, 0), (0, 0, 1), (0, 1, 0), (0, 2, 0), (0, 2, 1), (0, 3, 3)]
    d, theta = select_recovery(states, torch.ones(1, 4, 4, dtype=torch.bool), _unsafe(1, 4, 4, pairs))
    assert d.tolist() == [1] and theta.tolist() == [3]


def test_valid_mask_counts():
    # same A_d everywhere (none), but the older state has fewer valid actions
    states = torch.tensor([[0, 1]])
    valid = torch.tensor([[[True, True, False, False], [True, False, False, False]]])
    d, theta = select_recovery(states, valid, _unsafe(1, 2, 4))
    assert d.tolist() == [0] and theta.tolist() == [2]
    # a dangerous action that is not valid does not lower θ
    d, theta = select_recovery(states, valid, _unsafe(1, 2, 4, [(0, 0, 3), (0, 0, 2)]))
    assert d.tolist() == [0] and theta.tolist() == [2]


def test_repeated_states_share_theta():
    # the same state twice in the history: the nearest copy is chosen
    states = torch.tensor([[1, 0, 1]])
    d, theta = select_recovery(states, torch.ones(1, 3, 2, dtype=torch.bool), _unsafe(1, 2, 2, [(0, 0, 0)]))
    assert d.tolist() == [0] and theta.tolist() == [2]


def test_rows_are_independent():
    states = torch.tensor([[0, 1, 2], [0, 1, 2], [2, 2, 2]])
    pairs = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (1, 1, 1), (2, 2, 0)]
    d, theta = select_recovery(states, torch.ones(3, 3, 3, dtype=torch.bool), _unsafe(3, 3, 3, pairs))
    assert d.tolist() == [1, 2, 0]
    assert theta.tolist() == [3, 3, 2]


def test_single_entry_history():
    d, theta = select_recovery(torch.tensor([[4]]), torch.ones(1, 1, 3, dtype=torch.bool), _unsafe(1, 5, 3, [(0, 4, 0)]))
    assert d.tolist() == [0] and theta.tolist() == [2]


def test_inputs_are_not_modified():
    states = torch.tensor([[0, 1, 2]])
    valid = torch.ones(1, 3, 4, dtype=torch.bool)
    unsafe = _unsafe(1, 3, 4, [(0, 0, 0)])
    copies = states.clone(), valid.clone(), unsafe.clone()
    select_recovery(states, valid, unsafe)
    assert all(torch.equal(x, y) for x, y in zip((states, valid, unsafe), copies))


def _ring(keys_newest_first, capacity):
    """Arrays of one run's ring of ``capacity`` slots holding ``keys`` (newest first)."""
    n = len(keys_newest_first)
    cursor = n % capacity
    keys = np.zeros((capacity, 1), np.int64)
    for d, k in enumerate(keys_newest_first):
        keys[(cursor - 1 - d) % capacity, 0] = k
    return np.array([cursor]), np.array([n]), np.array([capacity]), keys


def _call(unsafe, failure, enabled, cursor, length, ring, keys, valid):
    b = failure.shape[0]
    rec, slot, k = np.empty(b, np.bool_), np.empty(b, np.int64), np.empty(b, np.int64)
    recover_in_place(unsafe, failure, enabled, cursor, length, ring, keys, valid, rec, slot, k)
    return rec, slot, k


def test_recover_in_place_truncates_the_history():
    # history newest first: 2, 1, 0 in a ring of 4; A_d(2) = {0}, A_d(1) = {0}: θ = 1, 1, 2
    cursor, length, ring, keys = _ring([2, 1, 0], 4)
    valid = np.ones((4, 1, 2), np.bool_)
    unsafe = np.zeros((1, 3, 2), np.bool_)
    unsafe[0, 2, 0] = unsafe[0, 1, 0] = True
    rec, slot, k = _call(unsafe, np.array([True]), np.array([True]), cursor, length, ring, keys, valid)
    assert rec.tolist() == [True] and k.tolist() == [2]
    assert keys[slot[0], 0] == 0
    assert length.tolist() == [1] and keys[(cursor[0] - 1) % 4, 0] == 0


@pytest.mark.parametrize("failure,enabled", [(False, True), (True, False), (False, False)])
def test_recover_in_place_leaves_other_rows_alone(failure, enabled):
    cursor, length, ring, keys = _ring([2, 1, 0], 3)
    before = cursor.copy(), length.copy()
    unsafe = np.zeros((1, 3, 2), np.bool_)
    unsafe[0, 2, :] = True
    rec, _slot, k = _call(
        unsafe, np.array([failure]), np.array([enabled]), cursor, length, ring, keys, np.ones((3, 1, 2), np.bool_)
    )
    assert rec.tolist() == [False] and k.tolist() == [0]
    assert cursor.tolist() == before[0].tolist() and length.tolist() == before[1].tolist()


def test_recover_in_place_empty_history_does_not_recover():
    cursor, length, ring = np.array([0]), np.array([0]), np.array([3])
    rec, _, k = _call(
        np.zeros((1, 2, 2), np.bool_), np.array([True]), np.array([True]), cursor, length, ring,
        np.zeros((3, 1), np.int64), np.ones((3, 1, 2), np.bool_),
    )
    assert rec.tolist() == [False] and k.tolist() == [0] and length.tolist() == [0]
