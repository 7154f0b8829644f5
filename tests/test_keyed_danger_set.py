"""KeyedDangerSet: exact integer keys, a grid rule for continuous observations, sparse storage,
and the same transforms' behaviour as the dense DangerSet."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs import Compose, TransformedEnv

from rfrl.danger_set import DangerSet
from rfrl.envs import MazeEnv
from rfrl.keyed_danger_set import KeyedDangerSet
from rfrl.transforms import FailurePrevention, MultiStateRecovery, ResetCounter


def test_records_and_looks_up_exact_integer_keys() -> None:
    ds = KeyedDangerSet(batch_size=3, num_actions=4)
    keys = torch.tensor([5, 5, 2**40])
    ds.record(keys, torch.tensor([1, 2, 3]), torch.tensor([True, True, False]))
    ds.record(keys, torch.tensor([3, 2, 0]), torch.tensor([True, True, True]))  # idempotent for run 1
    got = ds.lookup(keys)
    assert got.int().tolist() == [[0, 1, 0, 1], [0, 0, 1, 0], [1, 0, 0, 0]]
    assert ds.count().tolist() == [2, 1, 1]
    assert not ds.lookup(torch.tensor([6, 4, 2**40 + 1])).any()  # neighbours share nothing
    hist = ds.lookup(torch.tensor([[5, 6], [5, 5], [0, 2**40]]))
    assert hist.shape == (3, 2, 4) and hist[0, 0, 1] and not hist[0, 1].any() and hist[2, 1, 0]


def test_memory_grows_with_failures_not_states() -> None:
    ds = KeyedDangerSet(batch_size=2, num_actions=4)
    for step in range(1000):  # a thousand distinct states visited, three failures
        keys = torch.tensor([step, 10**9 + step])
        fail = torch.tensor([step in (3, 500), step == 7])
        ds.record(keys, torch.tensor([0, 1]), fail)
        ds.lookup(keys)
    assert ds.num_rows == 3


def test_continuous_observations_share_a_key_within_a_grid_cell() -> None:
    ds = KeyedDangerSet(batch_size=2, num_actions=2, resolution=0.1)
    a = ds.key_of(torch.tensor([[[0.51, 0.22]], [[0.04, -0.04]]]))
    b = ds.key_of(torch.tensor([[[0.54, 0.18]], [[0.06, 0.04]]]))
    assert a[0] == b[0] and a[1] != b[1]  # cells are centred on multiples of 0.1: 0.04 and 0.06 differ
    noisy_zero = ds.key_of(torch.tensor([[[0.3, 1e-6]], [[0.3, -1e-6]]]))  # a quaternion's nominal 0
    assert noisy_zero[0] == noisy_zero[1]
    with pytest.raises(ValueError, match="resolution"):
        KeyedDangerSet(batch_size=1, num_actions=2).key_of(torch.zeros(1, 3))


def test_dense_view_and_state_dict_round_trip() -> None:
    ds = KeyedDangerSet(batch_size=2, num_actions=3, num_states=4)
    ds.record(torch.tensor([1, 3]), torch.tensor([2, 0]), torch.tensor([True, True]))
    dense = ds.unsafe
    assert dense.shape == (2, 4, 3) and int(dense.sum()) == 2 and dense[0, 1, 2] and dense[1, 3, 0]
    other = KeyedDangerSet(batch_size=2, num_actions=3, num_states=4)
    other.load_state_dict(ds.state_dict())
    assert torch.equal(other.unsafe, dense)
    other.clear()
    assert other.num_rows == 0 and not other.unsafe.any()


def _env(danger) -> TransformedEnv:
    b = danger.batch_size
    return TransformedEnv(
        MazeEnv("maze-11x11", batch_size=b),
        Compose(
            MultiStateRecovery(danger, history_length=torch.tensor([3, 2, 0, 3])),
            FailurePrevention(danger, mask=torch.tensor([True, False, True, True]), update_action_spec=False),
            ResetCounter(max_steps=60, batch_size=b),
        ),
    )


def test_transforms_behave_the_same_with_the_keyed_set() -> None:
    dense_env = _env(DangerSet(batch_size=4, num_states=121, num_actions=4))
    keyed = KeyedDangerSet(batch_size=4, num_actions=4)
    keyed_env = _env(keyed)
    gen = torch.Generator().manual_seed(0)
    td_a, td_b = dense_env.reset(), keyed_env.reset()
    failures = 0
    for _ in range(600):
        u = torch.rand(4, generator=gen)
        mask = td_a["action_mask"]
        assert torch.equal(mask, td_b["action_mask"])
        # a random allowed action, drawn the same way for both
        choice = (u * mask.sum(-1)).long()
        action = torch.stack([mask[b].nonzero().flatten()[choice[b]] for b in range(4)])
        td_a["action"], td_b["action"] = action, action.clone()
        tr_a, td_a = dense_env.step_and_maybe_reset(td_a)
        tr_b, td_b = keyed_env.step_and_maybe_reset(td_b)
        for key in ("observation", "failure", "recovered", "recovery_steps", "done", "dead_end"):
            assert torch.equal(tr_a["next", key], tr_b["next", key]), key
        failures += int(tr_a["next", "failure"].sum())
    assert failures > 5
    assert torch.equal(dense_env.transform[0].danger_set.count(), keyed.count())
    assert keyed.num_rows < 4 * 121  # sparse


def test_bind_states_gives_continuous_keys_a_dense_view() -> None:
    ds = KeyedDangerSet(batch_size=2, num_actions=3, resolution=0.1)
    states = torch.tensor([[0.0, 0.0], [0.3, 0.1], [0.7, 0.2]])  # what states 0, 1, 2 show
    ds.bind_states(states)
    assert ds.num_states == 3 and not ds.unsafe.any()
    seen = torch.tensor([[0.31, 0.09], [0.69, 0.21]])  # run 0 in state 1, run 1 in state 2 (noisy)
    ds.record(ds.key_of(seen), torch.tensor([2, 0]), torch.tensor([True, True]))
    view = ds.unsafe
    assert view.shape == (2, 3, 3)
    assert view[0].nonzero().tolist() == [[1, 2]] and view[1].nonzero().tolist() == [[2, 0]]
    with pytest.raises(ValueError, match="bind_states"):
        ds.bind_states(torch.zeros(0, 2))
