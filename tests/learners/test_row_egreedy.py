"""RowEGreedy: masked exploration, per-run streams, constant or annealed ε."""

from __future__ import annotations

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from tensordict import TensorDict
from torchrl.data import Categorical
from torchrl.envs.utils import ExplorationType, set_exploration_type

from rfrl.learners.row_egreedy import RowEGreedy


def _td(action: torch.Tensor, mask: torch.Tensor) -> TensorDict:
    return TensorDict(action=action.clone(), mask=mask, batch_size=[action.shape[0]])


@settings(max_examples=40, deadline=None)
@given(st.lists(st.lists(st.booleans(), min_size=4, max_size=4).filter(any), min_size=1, max_size=6), st.integers(0, 1000))
def test_explored_actions_respect_the_mask(rows: list[list[bool]], seed: int) -> None:
    mask = torch.tensor(rows)
    b = mask.shape[0]
    m = RowEGreedy(Categorical(4, shape=(b,)), 1.0, seeds=torch.arange(b) + seed, action_mask_key="mask")
    for _ in range(20):
        a = m(_td(torch.zeros(b, dtype=torch.int64), mask))["action"]
        assert mask[torch.arange(b), a].all()


def test_a_run_explores_the_same_alone_and_in_a_batch() -> None:
    mask = torch.ones(5, 4, dtype=torch.bool)
    batch = RowEGreedy(Categorical(4, shape=(5,)), 0.5, seeds=torch.tensor([3, 1, 4, 1, 5]), action_mask_key="mask")
    alone = RowEGreedy(Categorical(4, shape=(1,)), 0.5, seeds=torch.tensor([4]), action_mask_key="mask")
    seen = []
    for t in range(50):
        greedy = torch.full((5,), t % 4)
        x = batch(_td(greedy, mask))["action"][2]
        y = alone(_td(greedy[:1], mask[:1]))["action"][0]
        assert x == y
        seen.append(int(x))
    assert len(set(seen)) == 4  # it explores


def test_epsilon_zero_keeps_the_greedy_action_and_deterministic_mode_does_not_explore() -> None:
    m = RowEGreedy(Categorical(3, shape=(2,)), torch.tensor([0.0, 1.0]), seeds=torch.arange(2), action_mask_key="mask")
    mask = torch.tensor([[True, True, False], [False, False, True]])
    out = m(_td(torch.tensor([1, 0]), mask))["action"].tolist()
    assert out == [1, 2]
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        assert m(_td(torch.tensor([1, 0]), mask))["action"].tolist() == [1, 0]


def test_annealing_and_state_dict() -> None:
    m = RowEGreedy(Categorical(2, shape=(2,)), 1.0, 0.2, 4, seeds=torch.arange(2))
    for _ in range(10):
        m.step()
    assert torch.allclose(m.eps, torch.full((2,), 0.2))
    m(TensorDict(action=torch.zeros(2, dtype=torch.int64), batch_size=[2]))
    restored = RowEGreedy(Categorical(2, shape=(2,)), 1.0, 0.2, 4, seeds=torch.arange(2))
    restored.load_state_dict(m.state_dict())
    assert torch.equal(restored.draws, m.draws) and torch.equal(restored.eps, m.eps)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="eps_init"):
        RowEGreedy(Categorical(2, shape=(1,)), 1.5, seeds=torch.arange(1))
    with pytest.raises(ValueError, match="must not grow"):
        RowEGreedy(Categorical(2, shape=(1,)), 0.1, 0.5, seeds=torch.arange(1))
