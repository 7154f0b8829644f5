"""Tests for rfrl.learners.TabularQ: the update rule, ε-greedy choice, streams, state_dict."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from rfrl.learners import TabularQ


def transition(
    s: list[int], a: list[int], r: list[float], s2: list[int], *,
    terminated: list[bool] | None = None, failure: list[bool] | None = None,
    next_mask: list[list[bool]] | None = None,
) -> TensorDict:
    b = len(s)
    nxt = {
        "observation": torch.tensor(s2),
        "reward": torch.tensor(r, dtype=torch.float32).unsqueeze(-1),
        "terminated": torch.tensor(terminated or [False] * b).unsqueeze(-1),
        "failure": torch.tensor(failure or [False] * b).unsqueeze(-1),
    }
    if next_mask is not None:
        nxt["action_mask"] = torch.tensor(next_mask)
    return TensorDict(
        observation=torch.tensor(s), action=torch.tensor(a), next=TensorDict(nxt, batch_size=[b]), batch_size=[b]
    )


def obs(states: list[int], mask: list[list[bool]] | None = None) -> TensorDict:
    td = TensorDict(observation=torch.tensor(states), batch_size=[len(states)])
    if mask is not None:
        td["action_mask"] = torch.tensor(mask)
    return td


def act(learner: TabularQ, states: list[int], mask: list[list[bool]] | None = None) -> list[int]:
    return learner(obs(states, mask))["action"].tolist()


# -- the update rule -----------------------------------------------------------------------
def test_update_non_terminal_by_hand() -> None:
    q = TabularQ(batch_size=1, num_states=3, num_actions=2, alpha=0.5, gamma=0.9)
    q.q[0, 0, 1] = 0.4
    q.q[0, 2] = torch.tensor([1.0, -2.0])
    delta = q.update(transition([0], [1], [-0.02], [2]))
    # target = -0.02 + 0.9 * max(1, -2) = 0.88; delta = 0.88 - 0.4 = 0.48
    assert delta.item() == pytest.approx(0.48, abs=1e-6)
    assert q.q[0, 0, 1].item() == pytest.approx(0.4 + 0.5 * 0.48, abs=1e-6)
    # nothing else moved
    assert q.q[0, 0, 0].item() == 0.0
    assert q.q[0, 2].tolist() == [1.0, -2.0]


def test_update_terminal_has_no_bootstrap() -> None:
    q = TabularQ(batch_size=1, num_states=3, num_actions=2, alpha=0.2, gamma=0.9)
    q.q[0, 0, 0] = 0.5
    q.q[0, 1] = torch.tensor([10.0, 10.0])
    delta = q.update(transition([0], [0], [1.0], [1], terminated=[True]))
    assert delta.item() == pytest.approx(0.5, abs=1e-6)
    assert q.q[0, 0, 0].item() == pytest.approx(0.5 + 0.2 * 0.5, abs=1e-6)


def test_failure_is_terminal_even_if_not_terminated() -> None:
    """Under recovery the episode goes on (terminated False) but the target is r(failure)."""
    q = TabularQ(batch_size=2, num_states=3, num_actions=2, alpha=0.5, gamma=0.9)
    q.q[:, 1] = torch.tensor([3.0, 3.0])
    q.update(transition([0, 0], [1, 1], [-5.0, -5.0], [1, 1], terminated=[False, False], failure=[True, False]))
    assert q.q[0, 0, 1].item() == pytest.approx(0.5 * -5.0)
    assert q.q[1, 0, 1].item() == pytest.approx(0.5 * (-5.0 + 0.9 * 3.0))


def test_bootstrap_uses_next_action_mask() -> None:
    q = TabularQ(batch_size=3, num_states=2, num_actions=3, alpha=1.0, gamma=0.5)
    q.q[:, 1] = torch.tensor([4.0, -1.0, 2.0])
    q.update(transition(
        [0, 0, 0], [0, 0, 0], [0.0, 0.0, 0.0], [1, 1, 1],
        next_mask=[[True, True, True], [False, True, True], [False, True, False]],
    ))
    assert q.q[:, 0, 0].tolist() == pytest.approx([2.0, 1.0, -0.5])


def test_bootstrap_without_mask_uses_all_actions() -> None:
    q = TabularQ(batch_size=1, num_states=2, num_actions=3, alpha=1.0, gamma=1.0)
    q.q[0, 1] = torch.tensor([-3.0, -1.0, -2.0])
    q.update(transition([0], [2], [0.5], [1]))
    assert q.q[0, 0, 2].item() == pytest.approx(-0.5)


def test_update_rows_independent_alpha_gamma() -> None:
    q = TabularQ(batch_size=2, num_states=2, num_actions=1, alpha=torch.tensor([1.0, 0.25]), gamma=torch.tensor([0.0, 1.0]))
    q.q[:, 1, 0] = 2.0
    q.update(transition([0, 0], [0, 0], [1.0, 1.0], [1, 1]))
    assert q.q[:, 0, 0].tolist() == pytest.approx([1.0, 0.25 * 3.0])


def test_repeated_updates_converge_to_target() -> None:
    q = TabularQ(batch_size=1, num_states=2, num_actions=1, alpha=0.5, gamma=0.9)
    for _ in range(60):
        q.update(transition([0], [0], [-5.0], [0], failure=[True]))
    assert q.q[0, 0, 0].item() == pytest.approx(-5.0, abs=1e-6)


# -- action choice ----------------------------------------------------------------------------
def test_greedy_picks_argmax_among_allowed() -> None:
    q = TabularQ(batch_size=3, num_states=2, num_actions=4, epsilon=0.0)
    q.q[:, 0] = torch.tensor([5.0, 1.0, 3.0, 0.0])
    masks = [[True] * 4, [False, True, True, True], [False, True, False, True]]
    for _ in range(20):
        assert act(q, [0, 0, 0], masks) == [0, 2, 1]
    # no mask in the tensordict: all actions allowed
    assert act(q, [0, 0, 0]) == [0, 0, 0]


def test_ties_are_broken_at_random_and_mask_respected() -> None:
    q = TabularQ(batch_size=1, num_states=1, num_actions=4, epsilon=0.0)
    q.q[0, 0] = torch.tensor([1.0, 1.0, 0.0, 1.0])
    mask = [[True, True, True, False]]  # 3 ties 0 and 1 but is masked
    seen = [act(q, [0], mask)[0] for _ in range(400)]
    counts = {a: seen.count(a) for a in range(4)}
    assert counts[2] == 0 and counts[3] == 0
    assert counts[0] > 120 and counts[1] > 120  # ~200 each


def test_ties_across_rows() -> None:
    b = 2000
    q = TabularQ(batch_size=b, num_states=1, num_actions=3, epsilon=0.0, seeds=torch.arange(b) * 7 + 1)
    actions = torch.tensor(act(q, [0] * b))
    counts = torch.bincount(actions, minlength=3)
    assert (counts - b / 3).abs().max() < 150  # all three tied, ~667 each


def test_epsilon_one_is_uniform_over_allowed() -> None:
    q = TabularQ(batch_size=1, num_states=1, num_actions=4, epsilon=1.0)
    q.q[0, 0] = torch.tensor([100.0, 0.0, -1.0, 5.0])
    mask = [[True, False, True, True]]
    n = 6000
    counts = torch.bincount(torch.tensor([act(q, [0], mask)[0] for _ in range(n)]), minlength=4)
    assert counts[1] == 0
    expected = n / 3
    chi2 = (((counts[[0, 2, 3]].double() - expected) ** 2) / expected).sum().item()
    assert chi2 < 20.0  # 2 dof: P(chi2 > 20) ~ 5e-5


def test_epsilon_zero_is_always_greedy() -> None:
    b = 500
    q = TabularQ(batch_size=b, num_states=3, num_actions=4, epsilon=0.0)
    q.q[:, 1] = torch.tensor([0.0, 0.1, -0.1, 0.05])
    for _ in range(10):
        assert set(act(q, [1] * b)) == {1}


def test_epsilon_exploration_rate() -> None:
    """ε = 0.3 with a unique greedy action among 4: P(greedy) = 0.7 + 0.3 / 4."""
    b = 4000
    q = TabularQ(batch_size=b, num_states=1, num_actions=4, epsilon=0.3)
    q.q[:, 0, 2] = 1.0
    actions = torch.tensor(act(q, [0] * b) + act(q, [0] * b))
    assert (actions == 2).double().mean().item() == pytest.approx(0.775, abs=0.02)


def test_per_row_epsilon() -> None:
    q = TabularQ(batch_size=2, num_states=1, num_actions=4, epsilon=torch.tensor([0.0, 1.0]))
    q.q[:, 0, 3] = 1.0
    rows = [act(q, [0, 0]) for _ in range(300)]
    assert {r[0] for r in rows} == {3}
    assert {r[1] for r in rows} == {0, 1, 2, 3}


def test_all_masked_row_still_acts() -> None:
    q = TabularQ(batch_size=1, num_states=1, num_actions=4, epsilon=0.1)
    for _ in range(50):
        assert 0 <= act(q, [0], [[False] * 4])[0] < 4


# -- per-row streams ------------------------------------------------------------------------
def test_row_matches_single_run_learner() -> None:
    seeds = torch.tensor([3, 99, 12345, 0])
    b, s, a = 4, 5, 4
    batch = TabularQ(batch_size=b, num_states=s, num_actions=a, epsilon=0.3, seeds=seeds)
    alone = [TabularQ(batch_size=1, num_states=s, num_actions=a, epsilon=0.3, seeds=seeds[k : k + 1]) for k in range(b)]
    g = torch.Generator().manual_seed(0)
    for _ in range(300):
        states = torch.randint(0, s, (b,), generator=g)
        mask = torch.rand(b, a, generator=g) < 0.7
        together = batch(TensorDict(observation=states, action_mask=mask, batch_size=[b]))["action"]
        rewards = torch.randn(b, generator=g)
        nxt = torch.randint(0, s, (b,), generator=g)
        done = torch.rand(b, generator=g) < 0.1
        batch.update(transition(states.tolist(), together.tolist(), rewards.tolist(), nxt.tolist(), terminated=done.tolist()))
        for k in range(b):
            single = alone[k](TensorDict(observation=states[k : k + 1], action_mask=mask[k : k + 1], batch_size=[1]))["action"]
            assert single.item() == together[k].item()
            alone[k].update(transition([states[k].item()], [single.item()], [rewards[k].item()], [nxt[k].item()], terminated=[bool(done[k])]))
    for k in range(b):
        assert torch.equal(alone[k].q[0], batch.q[k])


def test_different_seeds_different_choices() -> None:
    a = TabularQ(batch_size=1, num_states=1, num_actions=4, epsilon=1.0, seeds=torch.tensor([1]))
    b = TabularQ(batch_size=1, num_states=1, num_actions=4, epsilon=1.0, seeds=torch.tensor([2]))
    assert [act(a, [0])[0] for _ in range(50)] != [act(b, [0])[0] for _ in range(50)]


# -- validation ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"epsilon": -0.1}, "epsilon"),
        ({"epsilon": 1.5}, "epsilon"),
        ({"epsilon": float("nan")}, "epsilon"),
        ({"epsilon": torch.tensor([0.1, 2.0])}, "epsilon"),
        ({"alpha": 0.0}, "alpha"),
        ({"alpha": -0.5}, "alpha"),
        ({"alpha": 1.5}, "alpha"),
        ({"alpha": torch.tensor([0.5, 0.0])}, "alpha"),
        ({"gamma": -0.1}, "gamma"),
        ({"gamma": 1.01}, "gamma"),
        ({"epsilon": torch.tensor([0.1, 0.1, 0.1])}, "epsilon"),  # wrong length
    ],
)
def test_bad_hyper_parameters(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        TabularQ(batch_size=2, num_states=3, num_actions=4, **kwargs)


def test_bad_seeds_shape() -> None:
    with pytest.raises(ValueError, match="seeds"):
        TabularQ(batch_size=2, num_states=3, num_actions=4, seeds=torch.tensor([1, 2, 3]))


def test_boundary_values_accepted() -> None:
    TabularQ(batch_size=1, num_states=1, num_actions=1, epsilon=0.0, alpha=1.0, gamma=0.0)
    TabularQ(batch_size=1, num_states=1, num_actions=1, epsilon=1.0, alpha=1e-6, gamma=1.0)


# -- state_dict -------------------------------------------------------------------------------
def _drive(learner: TabularQ, steps: int, seed: int) -> list[int]:
    g = torch.Generator().manual_seed(seed)
    out = []
    for _ in range(steps):
        s = torch.randint(0, learner.num_states, (learner.batch_size,), generator=g)
        a = learner(TensorDict(observation=s, batch_size=[learner.batch_size]))["action"]
        out += a.tolist()
        nxt = torch.randint(0, learner.num_states, (learner.batch_size,), generator=g)
        r = torch.randn(learner.batch_size, generator=g)
        learner.update(transition(s.tolist(), a.tolist(), r.tolist(), nxt.tolist()))
    return out


def test_state_dict_round_trip_continues_identically() -> None:
    kw = {"batch_size": 3, "num_states": 4, "num_actions": 4, "epsilon": 0.2, "alpha": 0.3, "gamma": 0.8}
    a = TabularQ(seeds=torch.tensor([4, 5, 6]), **kw)
    _drive(a, 50, 0)
    state = a.state_dict()
    assert {"q", "seeds", "draws", "epsilon", "alpha", "gamma"} <= set(state)
    b = TabularQ(**kw)
    b.load_state_dict(state)
    assert torch.equal(b.q, a.q) and torch.equal(b.draws, a.draws) and torch.equal(b.seeds, a.seeds)
    assert _drive(a, 50, 1) == _drive(b, 50, 1)
    assert torch.equal(a.q, b.q)


# Regression: TabularQ used to cache epsilon as a numpy copy in __init__, so load_state_dict
# (or an in-place change of the epsilon buffer) did not change how it acted.
def test_state_dict_restores_epsilon() -> None:
    a = TabularQ(batch_size=2, num_states=2, num_actions=4, epsilon=1.0, seeds=torch.tensor([1, 2]))
    b = TabularQ(batch_size=2, num_states=2, num_actions=4, epsilon=0.0, seeds=torch.tensor([1, 2]))
    a.q[:, :, 3] = 1.0
    b.load_state_dict(a.state_dict())
    assert b.epsilon.tolist() == [1.0, 1.0]
    assert _drive(a, 40, 2) == _drive(b, 40, 2)
