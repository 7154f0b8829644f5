"""Tests for rfrl.transforms.ResetCounter: step budget, recovery cost, and the reset count.

maze-4x4 (cells row-major)::

    S . . .      0  1  2  3
    . # . #      4  5  6  7
    . . . #      8  9 10 11
    # . . G     12 13 14 15

Moving west at the start bumps into the wall: the robot stays, no failure. E, E, S, S, S, E
reaches the goal in 6 moves. E then S fails (into 5); with N >= 2 recovery goes back to the
start, d = 1.
"""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Categorical, Composite
from torchrl.envs import Compose, RewardSum, StepCounter, TransformedEnv
from torchrl.envs.utils import check_env_specs

from rfrl.envs import MazeEnv
from rfrl.learners import TabularQ
from rfrl.transforms import COUNTER_NAMES, FailurePrevention, MultiStateRecovery, ResetCounter
from tests.transforms._common import (
    E,
    S,
    TransformContract,
    W,
    assert_td_equal,
    danger_set_for,
    drive,
    place,
    step,
)

GOAL_ROUTE = [E, E, S, S, S, E]


def _pipeline(*, batch_size=1, max_steps=20, history_length=3, layout="maze-4x4"):
    base = MazeEnv(layout, batch_size=batch_size)
    ds = danger_set_for(base)
    counter = ResetCounter(max_steps=max_steps, batch_size=batch_size)
    env = TransformedEnv(
        base, Compose(MultiStateRecovery(ds, history_length=history_length), FailurePrevention(ds), counter)
    )
    return env, counter


def _counter_env(*, batch_size=1, max_steps=20):
    counter = ResetCounter(max_steps=max_steps, batch_size=batch_size)
    return TransformedEnv(MazeEnv("maze-4x4", batch_size=batch_size), counter), counter


class NoTruncatedMaze(MazeEnv):
    """A maze whose done spec has no ``truncated`` entry."""

    def _make_tabular_spec(self, num_states, num_actions, **extra):
        super()._make_tabular_spec(num_states, num_actions, **extra)
        (b,) = self.batch_size
        self.done_spec = Composite(
            done=Categorical(2, shape=(b, 1), dtype=torch.bool),
            terminated=Categorical(2, shape=(b, 1), dtype=torch.bool),
            shape=(b,),
        )

    def _tabular_output(self, *args, **kwargs):
        out = super()._tabular_output(*args, **kwargs)
        del out["truncated"]
        return out


class TestResetCounter(TransformContract):
    # -- the contract -------------------------------------------------------------------
    def test_no_env(self):
        counter = ResetCounter(max_steps=3, batch_size=1)
        td = TensorDict(
            observation=torch.tensor([0]),
            action=torch.tensor([W]),
            next=TensorDict(failure=torch.tensor([[False]]), done=torch.tensor([[False]]), batch_size=[1]),
            batch_size=[1],
        )
        with pytest.raises(RuntimeError, match="TransformedEnv"):
            counter(td)
        assert counter.total_steps.tolist() == [0]

    @pytest.mark.parametrize("max_steps", [1, 3, 50, "per-run"])
    @pytest.mark.parametrize("with_recovery", [False, True])
    def test_check_env_specs(self, max_steps, with_recovery):
        b = 3
        limit = torch.tensor([1, 4, 9]) if max_steps == "per-run" else max_steps
        if with_recovery:
            env, _ = _pipeline(batch_size=b, max_steps=limit)
        else:
            env, _ = _counter_env(batch_size=b, max_steps=limit)
        check_env_specs(env, seed=0)
        assert env.observation_spec["episode_steps"].dtype == torch.int64

    def test_check_env_specs_adds_truncated(self):
        base = NoTruncatedMaze("maze-4x4", batch_size=2)
        assert "truncated" not in base.full_done_spec.keys()
        env = TransformedEnv(base, ResetCounter(max_steps=2, batch_size=2))
        assert "truncated" in env.full_done_spec.keys()
        check_env_specs(env, seed=0)
        td = env.reset()
        trs, _ = drive(env, td, [[W, W], [W, W]])
        assert trs[-1]["next", "truncated"].all() and trs[-1]["next", "done"].all()

    def test_batched_env(self):
        b = 8
        limits = torch.arange(1, b + 1)
        env, counter = _counter_env(batch_size=b, max_steps=limits)
        td = env.reset()
        trs, _ = drive(env, td, [[W] * b] * 8)  # bump into the west wall: never fails
        truncated = torch.stack([t["next", "truncated"][:, 0] for t in trs], 1)
        counts = torch.stack([t["next", "episode_steps"][:, 0] for t in trs], 1)
        for r in range(b):
            m = r + 1
            # truncated exactly at every m-th step, the step count restarts after each
            assert truncated[r].tolist() == [(t + 1) % m == 0 for t in range(8)], r
            assert counts[r].tolist() == [(t % m) + 1 for t in range(8)], r
        assert counter.resets.tolist() == [8 // m for m in range(1, b + 1)]
        assert counter.episodes.tolist() == [8 // m for m in range(1, b + 1)]
        assert counter.total_steps.tolist() == [8] * b
        assert counter.failures.tolist() == [0] * b

        # and a batch mixing a recovering run with a resetting one
        env, counter = _pipeline(batch_size=2, max_steps=torch.tensor([5, 5]), history_length=torch.tensor([3, 0]))
        td = env.reset()
        drive(env, td, [[E, E], [S, S]])
        assert counter.failures.tolist() == [1, 1]
        assert counter.recoveries.tolist() == [1, 0]
        assert counter.resets.tolist() == [0, 1]
        assert counter.recovery_steps.tolist() == [1, 0]
        assert counter.total_steps.tolist() == [3, 2]

    def test_compose(self):
        b, steps = 4, 400
        base = MazeEnv("maze-11x11", batch_size=b)
        ds = danger_set_for(base)
        counter = ResetCounter(max_steps=torch.tensor([30, 30, 80, 80]), batch_size=b)
        env = TransformedEnv(
            base,
            Compose(
                MultiStateRecovery(ds, history_length=torch.tensor([0, 3, 0, 3])),
                FailurePrevention(ds, mask=torch.tensor([False, True, True, False])),
                counter,
                RewardSum(),
                StepCounter(step_count_key="actions"),
            ),
        )
        learner = TabularQ(batch_size=b, num_states=base.num_states, num_actions=4, epsilon=0.3)
        roll = env.rollout(steps, policy=learner, break_when_any_done=False)
        nxt = roll["next"]
        failure = nxt["failure"][..., 0]
        recovered = nxt["recovered"][..., 0]
        terminated = nxt["terminated"][..., 0]
        truncated = nxt["truncated"][..., 0]
        done = nxt["done"][..., 0]
        timeouts = (truncated & ~terminated).sum(1)
        unrecovered = (failure & ~recovered).sum(1)
        c = counter.counters()
        assert c["resets"].tolist() == (unrecovered + timeouts).tolist()
        assert c["failures"].tolist() == failure.sum(1).tolist()
        assert c["recoveries"].tolist() == recovered.sum(1).tolist()
        assert c["episodes"].tolist() == done.sum(1).tolist()
        assert c["goals"].tolist() == (terminated & ~failure).sum(1).tolist()
        assert c["total_steps"].tolist() == (steps + nxt["recovery_steps"][..., 0].sum(1)).tolist()
        assert (c["resets"] > 0).all()
        # runs without recovery: every failure is a reset
        assert c["recoveries"][[0, 2]].tolist() == [0, 0]
        assert "episode_reward" in nxt.keys()

    def test_state_dict(self):
        env, counter = _pipeline(batch_size=2, max_steps=torch.tensor([7, 9]))
        td = env.reset()
        _, td = drive(env, td, [[E, W], [S, W], [E, W], [W, W]])
        sd = counter.state_dict()
        assert {"max_steps", "episode_steps", "_counters"} <= set(sd)

        env2, counter2 = _pipeline(batch_size=2, max_steps=torch.tensor([7, 9]))
        env2.reset()
        env2.transform.load_state_dict(env.transform.state_dict())
        for name in COUNTER_NAMES:
            assert torch.equal(getattr(counter2, name), getattr(counter, name)), name
        assert torch.equal(counter2.episode_steps, counter.episode_steps)
        place(env2, td["observation"])
        td2 = td.clone()
        for _ in range(12):
            tr, td = step(env, td, [W, W])
            tr2, td2 = step(env2, td2, [W, W])
            assert_td_equal(tr["next"], tr2["next"])
        assert counter2.counters().keys() == counter.counters().keys()
        for name, value in counter.counters().items():
            assert torch.equal(counter2.counters()[name], value), name

    def test_state_dict_restores_max_steps(self):
        a = ResetCounter(max_steps=torch.tensor([3, 4]), batch_size=2)
        b = ResetCounter(max_steps=100, batch_size=2)
        b.load_state_dict(a.state_dict())
        env = TransformedEnv(MazeEnv("maze-4x4", batch_size=2), b)
        td = env.reset()
        trs, _ = drive(env, td, [[W, W]] * 4)
        assert [t["next", "truncated"][:, 0].tolist() for t in trs] == [
            [False, False], [False, False], [True, False], [False, True]
        ]

    # -- specifics ----------------------------------------------------------------------
    def test_recovery_steps_are_charged_to_the_episode(self):
        # E, S (fails, recovered d = 1: costs 2), E, S (again 2): 1 + 2 + 1 + 2 = 6 >= 5
        env, counter = _pipeline(max_steps=5, history_length=3)
        td = env.reset()
        trs, _ = drive(env, td, [[E], [S], [E], [S]])
        assert [t["next", "episode_steps"].item() for t in trs] == [1, 3, 4, 6]
        assert [t["next", "truncated"].item() for t in trs] == [False, False, False, True]
        assert trs[-1]["next", "done"].item() and trs[-1]["next", "recovered"].item()
        c = counter.counters()
        assert c["recoveries"].item() == 2 and c["recovery_steps"].item() == 2
        assert c["total_steps"].item() == 6 and c["episodes"].item() == 1
        # the timeout is a reset, the two recovered failures are not
        assert c["resets"].item() == 1 and c["failures"].item() == 2

        # without recoveries (wall bumps) the same 4 actions stay within the budget
        env, counter = _pipeline(max_steps=5, history_length=3)
        td = env.reset()
        trs, _ = drive(env, td, [[W]] * 4)
        assert not any(t["next", "done"].item() for t in trs)
        assert counter.resets.item() == 0

    def test_goal_is_not_a_reset(self):
        env, counter = _pipeline(max_steps=6)
        td = env.reset()
        trs, td = drive(env, td, [[a] for a in GOAL_ROUTE])
        last = trs[-1]["next"]
        # reached exactly at the step limit: the goal wins, no timeout
        assert last["terminated"].item() and last["done"].item() and not last["truncated"].item()
        c = counter.counters()
        assert c["resets"].item() == 0 and c["goals"].item() == 1 and c["episodes"].item() == 1
        assert td["episode_steps"].item() == 0

    def test_unrecovered_failure_is_one_reset_even_at_the_limit(self):
        env, counter = _pipeline(max_steps=2, history_length=0)
        td = env.reset()
        trs, _ = drive(env, td, [[E], [S]])
        last = trs[-1]["next"]
        assert last["failure"].item() and last["terminated"].item() and not last["truncated"].item()
        assert counter.resets.item() == 1 and counter.failures.item() == 1 and counter.goals.item() == 0

    def test_recovered_failure_at_the_limit_is_a_timeout(self):
        env, counter = _pipeline(max_steps=3, history_length=3)
        td = env.reset()
        trs, _ = drive(env, td, [[E], [S]])  # 1 + (1 + 1) = 3 steps
        last = trs[-1]["next"]
        assert last["recovered"].item() and last["truncated"].item() and not last["terminated"].item()
        c = counter.counters()
        assert c["resets"].item() == 1 and c["recoveries"].item() == 1 and c["failures"].item() == 1

    def test_resets_are_unrecovered_failures_plus_timeouts(self):
        # run 0 resets after each failure (N = 0), run 1 recovers (N = 3); budget 4
        env, counter = _pipeline(batch_size=2, max_steps=4, history_length=torch.tensor([0, 3]))
        td = env.reset()
        trs, _ = drive(env, td, [[E, E], [S, S], [E, E], [S, S], [W, W], [W, W]])
        # run 0: E, S fails (reset), E, S fails (reset), two wall bumps.
        # run 1: E, S fails (recovered: d = 1, 2 steps), E: 1 + 2 + 1 = 4 -> timeout (reset);
        #        then from the start S (to 4) and two bumps
        c = counter.counters()
        assert c["failures"].tolist() == [2, 1]
        assert c["recoveries"].tolist() == [0, 1]
        assert c["resets"].tolist() == [2, 1]
        done = [t["next", "done"][:, 0].tolist() for t in trs]
        assert done == [[False, False], [True, False], [False, True], [True, False], [False, False], [False, False]]
        assert trs[2]["next", "truncated"][:, 0].tolist() == [False, True]

    def test_counters_survive_resets_and_are_copies(self):
        env, counter = _counter_env(max_steps=2)
        td = env.reset()
        drive(env, td, [[W], [W], [W]])
        before = counter.counters()
        td = env.reset()
        assert td["episode_steps"].item() == 0 and counter.episode_steps.item() == 0
        for name, value in counter.counters().items():
            assert torch.equal(value, before[name]), name
        before["resets"] += 100
        assert counter.resets.item() == 1
        assert list(counter.counters()) == list(COUNTER_NAMES)

    def test_partial_reset_restarts_only_those_rows(self):
        env, counter = _counter_env(batch_size=2, max_steps=torch.tensor([2, 10]))
        td = env.reset()
        trs, td = drive(env, td, [[W, W], [W, W], [W, W]])
        assert trs[1]["next", "done"][:, 0].tolist() == [True, False]
        assert trs[2]["next", "episode_steps"][:, 0].tolist() == [1, 3]
        assert counter.episode_steps.tolist() == [1, 3]

    @pytest.mark.parametrize("bad", [0, -3, torch.tensor([3, 0])])
    def test_max_steps_below_one_raises(self, bad):
        with pytest.raises(ValueError, match="max_steps"):
            ResetCounter(max_steps=bad, batch_size=2)

    @pytest.mark.parametrize("bad", [2.5, 3.0, True, torch.tensor([1.0, 2.0])])
    def test_non_integer_max_steps_raises(self, bad):
        with pytest.raises(TypeError, match="max_steps"):
            ResetCounter(max_steps=bad, batch_size=2)

    def test_repr(self):
        assert "[3, 5]" in repr(ResetCounter(max_steps=torch.tensor([5, 3, 5]), batch_size=3))
