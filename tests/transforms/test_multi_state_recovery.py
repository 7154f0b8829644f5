"""Tests for rfrl.transforms.MultiStateRecovery: S_r* of Eq. 4, restore, and history truncation.

Hand-worked examples on maze-4x4 (cells row-major, ``#`` obstacles)::

    S . . .      0  1  2  3
    . # . #      4  5  6  7
    . . . #      8  9 10 11
    # . . G     12 13 14 15

θ(s) = |valid(s) \\ A_d(s)|; every action is valid in MazeEnv, so θ = 4 - |A_d(s)|.
"""

from __future__ import annotations

import copy

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import Compose, RewardSum, StepCounter, TransformedEnv
from torchrl.envs.utils import check_env_specs

from rfrl import DangerSet
from rfrl.envs import MazeEnv
from rfrl.learners import TabularQ
from rfrl.transforms import FailurePrevention, MultiStateRecovery, ResetCounter
from tests.transforms._common import (
    E,
    N,
    NoRestoreMaze,
    S,
    TransformContract,
    W,
    WalledMaze,
    assert_td_equal,
    danger_set_for,
    drive,
    place,
    step,
)


def _msr_env(layout="maze-4x4", *, batch_size=1, history_length=3, env_cls=MazeEnv):
    base = env_cls(layout, batch_size=batch_size)
    ds = danger_set_for(base)
    msr = MultiStateRecovery(ds, history_length=history_length)
    return TransformedEnv(base, msr), ds, msr


def _history_keys(msr, row=0):
    """Row ``row``'s history keys, newest first (only the filled entries)."""
    n = int(msr.history.length[row])
    return msr.history.newest_first()["_key"][row, :n].tolist()


class TestMultiStateRecovery(TransformContract):
    # -- the contract -------------------------------------------------------------------
    def test_no_env(self):
        ds = DangerSet(batch_size=1, num_states=16, num_actions=4)
        msr = MultiStateRecovery(ds)
        td = TensorDict(
            observation=torch.tensor([1]),
            action=torch.tensor([S]),
            action_mask=torch.ones(1, 4, dtype=torch.bool),
            next=TensorDict(observation=torch.tensor([1]), failure=torch.tensor([[True]]), batch_size=[1]),
            batch_size=[1],
        )
        with pytest.raises(RuntimeError, match="TransformedEnv"):
            msr(td)
        with pytest.raises(RuntimeError, match="TransformedEnv"):
            msr.state_keys
        assert ds.count().item() == 0

    @pytest.mark.parametrize("layout", ["maze-4x4", "maze-11x11"])
    @pytest.mark.parametrize("history_length", [0, 1, 3, "per-run"])
    def test_check_env_specs(self, layout, history_length):
        b = 4
        n = torch.tensor([0, 1, 2, 5]) if history_length == "per-run" else history_length
        env, _, _ = _msr_env(layout, batch_size=b, history_length=n)
        check_env_specs(env, seed=0)
        spec = env.observation_spec
        assert spec["recovered"].dtype == torch.bool and spec["recovered"].shape == (b, 1)
        assert spec["recovery_steps"].dtype == torch.int64

    def test_batched_env(self):
        # one action sequence, N per run; worked by hand:
        #   S: 0 -> 4.  E: fails at 4 (into 5).  S: -> 4 or 8.  S: -> 8 ...  S: fails at 8 (into 12)
        n = torch.tensor([0, 1, 2, 3, 5])
        env, _ds, msr = _msr_env("maze-4x4", batch_size=5, history_length=n)
        td = env.reset()
        trs, td = drive(env, td, [[S] * 5, [E] * 5, [S] * 5, [S] * 5, [S] * 5])
        obs = torch.stack([t["next", "observation"] for t in trs], 1)
        recovered = torch.stack([t["next", "recovered"][:, 0] for t in trs], 1)
        d = torch.stack([t["next", "recovery_steps"][:, 0] for t in trs], 1)
        done = torch.stack([t["next", "done"][:, 0] for t in trs], 1)
        failure = torch.stack([t["next", "failure"][:, 0] for t in trs], 1)
        # N = 0: both failures end the episode (then a manual reset to the start)
        assert obs[0].tolist() == [4, 4, 4, 8, 8]
        assert done[0].tolist() == [False, True, False, False, True]
        assert not recovered[0].any()
        # N = 1: only s_t is in the history, so every recovery is d = 0 (stay)
        assert obs[1].tolist() == [4, 4, 8, 8, 8]
        assert failure[1].tolist() == [False, True, False, True, True]
        assert recovered[1].tolist() == [False, True, False, True, True]
        assert d[1].tolist() == [0] * 5
        # N = 2: back to the start after the first failure (θ 4 > 3); at the second, θ(8) =
        # θ(4) = 3, a tie, so the nearest: d = 0
        assert obs[2].tolist() == [4, 0, 4, 8, 8]
        assert d[2].tolist() == [0, 1, 0, 0, 0]
        # N = 3 and N = 5: the start is still in the history at the second failure: d = 2
        for r in (3, 4):
            assert obs[r].tolist() == [4, 0, 4, 8, 0]
            assert d[r].tolist() == [0, 1, 0, 0, 2]
        assert not done[1:].any()
        # what is left: nothing (N = 0), [8], [8, 4], [0], [0]
        assert msr.history.length.tolist() == [0, 1, 2, 1, 1]
        assert [_history_keys(msr, r) for r in range(5)] == [[], [8], [8, 4], [0], [0]]

        # batch invariance: each run alone gives exactly the same step outputs (the root
        # observations are not compared: see test_transition_root_observation_is_s_t)
        for r in range(5):
            alone, _, _ = _msr_env("maze-4x4", batch_size=1, history_length=int(n[r]))
            td1 = alone.reset()
            trs1, _ = drive(alone, td1, [[S], [E], [S], [S], [S]])
            for t, t1 in zip(trs, trs1):
                assert_td_equal(t["next"][r : r + 1], t1["next"])

    def test_compose(self):
        b, steps = 4, 300
        base = MazeEnv("maze-11x11", batch_size=b)
        ds = danger_set_for(base)
        counter = ResetCounter(max_steps=60, batch_size=b)
        env = TransformedEnv(
            base,
            Compose(
                MultiStateRecovery(ds, history_length=torch.tensor([1, 3, 5, 3])),
                FailurePrevention(ds, mask=torch.tensor([True, True, False, False])),
                counter,
                StepCounter(step_count_key="actions"),
                RewardSum(),
            ),
        )
        learner = TabularQ(batch_size=b, num_states=base.num_states, num_actions=4, epsilon=0.5)
        roll = env.rollout(steps, policy=learner, break_when_any_done=False)
        assert roll.batch_size == (b, steps)
        nxt = roll["next"]
        failure, recovered = nxt["failure"][..., 0], nxt["recovered"][..., 0]
        assert recovered.any()
        # every run has N >= 1: every failure is recovered, and a recovery never ends the
        # episode by itself (only the step budget may)
        assert torch.equal(failure, recovered)
        assert not nxt["terminated"][recovered].any()
        # ResetCounter's episode steps = actions taken + recovery steps charged this episode
        extra = nxt["recovery_steps"][..., 0]
        for r in range(b):
            charged = 0
            for t in range(steps):
                charged += int(extra[r, t])
                assert nxt["episode_steps"][r, t, 0] == nxt["actions"][r, t, 0] + charged
                if nxt["done"][r, t, 0]:
                    charged = 0
        assert counter.recoveries.tolist() == recovered.sum(1).tolist()
        assert counter.recovery_steps.tolist() == extra.sum(1).tolist()
        assert "episode_reward" in nxt.keys()

    def test_state_dict(self):
        n = torch.tensor([1, 2, 3])
        env, ds, msr = _msr_env("maze-4x4", batch_size=3, history_length=n)
        td = env.reset()
        _, td = drive(env, td, [[S] * 3, [E] * 3, [S] * 3, [S] * 3, [E] * 3])
        sd = msr.state_dict()
        assert {"danger_set.unsafe", "history.capacity", "history.length", "history.cursor"} <= set(sd)

        env2, ds2, msr2 = _msr_env("maze-4x4", batch_size=3, history_length=n)
        env2.reset()
        msr2.load_state_dict(sd)
        assert torch.equal(ds2.unsafe, ds.unsafe)
        assert torch.equal(msr2.history.length, msr.history.length)
        assert torch.equal(msr2.history.cursor, msr.history.cursor)
        for r in range(3):
            assert _history_keys(msr2, r) == _history_keys(msr, r)
        # the restored history is a copy, not shared with the original
        assert msr2.history.entries()["_key"].data_ptr() != msr.history.entries()["_key"].data_ptr()

        place(env2, td["observation"])
        td2 = td.clone()
        for actions in ([S] * 3, [S] * 3, [E] * 3, [W] * 3, [S] * 3, [E] * 3, [S] * 3, [N] * 3):
            tr, td = step(env, td, actions)
            tr2, td2 = step(env2, td2, actions)
            assert_td_equal(tr, tr2)
        for r in range(3):
            assert _history_keys(msr2, r) == _history_keys(msr, r)

    @pytest.mark.parametrize("assign", [False, True])
    def test_state_dict_into_a_used_pipeline(self, assign):
        # the transforms cache numpy views of their buffers and of the history storage; a
        # load into an instance that already ran (caches built) must still take effect
        def pipeline():
            base = MazeEnv("maze-4x4", batch_size=3)
            ds = danger_set_for(base)
            msr = MultiStateRecovery(ds, history_length=torch.tensor([1, 2, 3]))
            env = TransformedEnv(base, Compose(msr, FailurePrevention(ds), ResetCounter(max_steps=50, batch_size=3)))
            return env, ds, msr

        env, ds, msr = pipeline()
        td = env.reset()
        _, td = drive(env, td, [[S] * 3, [E] * 3, [S] * 3, [S] * 3, [E] * 3])
        env2, ds2, msr2 = pipeline()
        td2 = env2.reset()
        drive(env2, td2, [[E] * 3, [S] * 3, [E] * 3, [E] * 3])
        env2.transform.load_state_dict(copy.deepcopy(env.transform.state_dict()), assign=assign)
        assert torch.equal(ds2.unsafe, ds.unsafe)
        place(env2, td["observation"])
        td2 = td.clone()
        for actions in ([S] * 3, [S] * 3, [E] * 3, [W] * 3, [S] * 3, [E] * 3, [S] * 3, [N] * 3, [E] * 3, [S] * 3):
            tr, td = step(env, td, actions)
            tr2, td2 = step(env2, td2, actions)
            assert_td_equal(tr["next"], tr2["next"])
        assert torch.equal(ds2.unsafe, ds.unsafe)
        assert [_history_keys(msr2, r) for r in range(3)] == [_history_keys(msr, r) for r in range(3)]

    # -- specifics ----------------------------------------------------------------------
    def test_failure_continues_the_episode(self):
        env, ds, _msr = _msr_env("maze-4x4", history_length=3)
        td = env.reset()
        trs, td = drive(env, td, [[E], [S]])
        nxt = trs[1]["next"]
        assert nxt["failure"].item() and nxt["reward"].item() == -5.0
        assert not nxt["done"].item() and not nxt["terminated"].item() and not nxt["truncated"].item()
        assert nxt["recovered"].item()
        # Eq. 4: θ(1) = 3 after recording (1, S), θ(start) = 4: back one step, d = 1
        assert nxt["observation"].item() == 0 and nxt["position"].item() == 0
        assert nxt["recovery_steps"].item() == 1
        assert ds.lookup(torch.tensor([1])).tolist() == [[False, True, False, False]]
        # the robot really is back at the start: moving east leads to cell 1 again
        tr, _ = step(env, td, [E])
        assert tr["next", "observation"].item() == 1
        assert not tr["next", "recovered"].item()

    def test_d0_when_every_older_state_has_lower_theta(self):
        env, ds, msr = _msr_env("maze-4x4", history_length=3)
        # prior knowledge: two dangerous actions at the start, so θ(0) = 2
        ds.record(torch.tensor([0]), torch.tensor([N]), torch.tensor([True]))
        ds.record(torch.tensor([0]), torch.tensor([W]), torch.tensor([True]))
        td = env.reset()
        trs, _ = drive(env, td, [[E], [S]])
        nxt = trs[1]["next"]
        # θ(1) = 3 > θ(0) = 2: stay at s_t and try another action
        assert nxt["recovered"].item() and nxt["recovery_steps"].item() == 0
        assert nxt["observation"].item() == 1
        assert _history_keys(msr) == [1, 0]

    def test_d0_on_a_tie_takes_the_nearest(self):
        env, _ds, msr = _msr_env("maze-4x4", history_length=2)
        td = env.reset()
        # S, S, E: 0 -> 4 -> 8 -> 9; N fails at 9 (into 5): θ(9) = 3 < θ(8) = 4, back to 8
        trs, td = drive(env, td, [[S], [S], [E], [N]])
        assert trs[-1]["next", "observation"].item() == 8 and trs[-1]["next", "recovery_steps"].item() == 1
        # E, W: 8 -> 9 -> 8; S fails at 8 (into 12): θ(8) = θ(9) = 3, a tie: the nearest, d = 0
        trs, td = drive(env, td, [[E], [W], [S]])
        nxt = trs[-1]["next"]
        assert nxt["recovered"].item() and nxt["recovery_steps"].item() == 0
        assert nxt["observation"].item() == 8
        assert _history_keys(msr) == [8, 9]

    def test_history_is_truncated_after_recovery(self):
        env, _ds, msr = _msr_env("maze-4x4", history_length=3)
        td = env.reset()
        # S: 0 -> 4; E fails at 4: back to 0 (d = 1), the history loses cell 4
        trs, td = drive(env, td, [[S]])
        assert _history_keys(msr) == [4, 0]
        trs, td = drive(env, td, [[E]])
        assert trs[0]["next", "recovery_steps"].item() == 1
        assert _history_keys(msr) == [0] and msr.history.length.item() == 1
        # S, S: 0 -> 4 -> 8 (history full: [8, 4, 0]); S fails at 8:
        # θ(8) = 3, θ(4) = 3, θ(0) = 4 -> d = 2, and both newer states leave the history
        trs, td = drive(env, td, [[S], [S]])
        assert _history_keys(msr) == [8, 4, 0] and msr.history.length.item() == 3
        trs, td = drive(env, td, [[S]])
        nxt = trs[0]["next"]
        assert nxt["observation"].item() == 0 and nxt["recovery_steps"].item() == 2
        assert _history_keys(msr) == [0] and msr.history.length.item() == 1
        # the history then grows again from the restored state
        trs, td = drive(env, td, [[E], [E]])
        assert _history_keys(msr) == [2, 1, 0]
        positions = msr.history.newest_first()["position"][0, :3].tolist()
        assert positions == [2, 1, 0]

    def test_theta_counts_only_valid_actions(self):
        # in the walled maze the start has 2 valid actions (S, E) and cell 1 has 3 (S, E, W):
        # after (1, S) fails, θ(1) = 2 = θ(0): a tie, so d = 0 (plain MazeEnv: d = 1)
        env, _ds, msr = _msr_env("maze-4x4", history_length=3, env_cls=WalledMaze)
        td = env.reset()
        trs, _ = drive(env, td, [[E], [S]])
        nxt = trs[-1]["next"]
        assert nxt["recovered"].item()
        assert nxt["recovery_steps"].item() == 0 and nxt["observation"].item() == 1
        stored = msr.history.newest_first()["_valid"][0, :2]
        assert stored.tolist() == [[False, True, True, True], [False, True, True, False]]

    def test_mask_after_recovery_is_the_restored_states(self):
        base = MazeEnv("maze-4x4", batch_size=2)
        ds = danger_set_for(base)
        # run 1 knows N is dangerous at the start: θ(0) = 3 = θ(1) after the failure, d = 0
        ds.record(torch.tensor([0, 0]), torch.tensor([N, N]), torch.tensor([False, True]))
        env = TransformedEnv(base, Compose(MultiStateRecovery(ds, history_length=3), FailurePrevention(ds)))
        td = env.reset()
        trs, _ = drive(env, td, [[E, E], [S, S]])
        nxt = trs[-1]["next"]
        assert nxt["observation"].tolist() == [0, 1]
        assert nxt["recovery_steps"][:, 0].tolist() == [1, 0]
        assert nxt["action_mask"].tolist() == [[True] * 4, [True, False, True, True]]

    def test_n0_failure_ends_the_episode(self):
        env, ds, msr = _msr_env("maze-4x4", history_length=0)
        td = env.reset()
        trs, td = drive(env, td, [[E], [S]])
        nxt = trs[-1]["next"]
        assert nxt["failure"].item() and nxt["done"].item() and nxt["terminated"].item()
        assert not nxt["recovered"].item() and nxt["recovery_steps"].item() == 0
        assert nxt["observation"].item() == 1  # the robot stays where it failed ...
        assert td["observation"].item() == 0  # ... and the manual reset puts it at the start
        assert msr.history.length.item() == 0
        assert ds.lookup(torch.tensor([1])).tolist() == [[False, True, False, False]]

    @pytest.mark.parametrize("bad", [-1, torch.tensor([2, -1])])
    def test_negative_history_length_raises(self, bad):
        ds = DangerSet(batch_size=2, num_states=16, num_actions=4)
        with pytest.raises(ValueError, match="N"):
            MultiStateRecovery(ds, history_length=bad)

    @pytest.mark.parametrize("bad", [1.5, 2.0, True, torch.tensor([1.0, 2.0])])
    def test_non_integer_history_length_raises(self, bad):
        ds = DangerSet(batch_size=2, num_states=16, num_actions=4)
        with pytest.raises(TypeError, match="integer"):
            MultiStateRecovery(ds, history_length=bad)

    def test_history_length_of_wrong_size_raises(self):
        ds = DangerSet(batch_size=2, num_states=16, num_actions=4)
        with pytest.raises(ValueError, match="batch_size"):
            MultiStateRecovery(ds, history_length=torch.tensor([1, 2, 3]))

    def test_non_danger_set_raises(self):
        with pytest.raises(TypeError, match="DangerSet"):
            MultiStateRecovery(torch.zeros(1, 16, 4, dtype=torch.bool))

    @pytest.mark.parametrize("history_length", [2, torch.tensor([0, 1])])
    def test_env_without_set_state_raises(self, history_length):
        base = NoRestoreMaze("maze-4x4", batch_size=2)
        env = TransformedEnv(base, MultiStateRecovery(danger_set_for(base), history_length=history_length))
        with pytest.raises(RuntimeError, match="_supports_set_state"):
            td = env.reset()
            drive(env, td, [[E, E], [S, S]])

    def test_env_without_set_state_works_with_n0(self):
        base = NoRestoreMaze("maze-4x4")
        env = TransformedEnv(base, MultiStateRecovery(danger_set_for(base), history_length=0))
        td = env.reset()
        trs, td = drive(env, td, [[E], [S]])
        assert trs[-1]["next", "done"].item() and not trs[-1]["next", "recovered"].item()
        assert td["observation"].item() == 0

    def test_env_without_state_spec_raises(self):
        class NoStateSpecMaze(MazeEnv):
            def _make_tabular_spec(self, *args, **kwargs):
                super()._make_tabular_spec(*args, **kwargs)
                self.state_spec = self.state_spec.empty()

        base = NoStateSpecMaze("maze-4x4")
        env = TransformedEnv(base, MultiStateRecovery(danger_set_for(base), history_length=2))
        with pytest.raises(RuntimeError, match="state_spec"):
            env.reset()

    def test_goal_starts_a_fresh_history(self):
        env, _, msr = _msr_env("maze-4x4", history_length=3)
        td = env.reset()
        trs, td = drive(env, td, [[E], [E], [S], [S], [S], [E]])
        assert trs[-1]["next", "terminated"].item() and not trs[-1]["next", "failure"].item()
        assert td["observation"].item() == 0
        assert _history_keys(msr) == [0]

    def test_partial_reset_clears_only_the_reset_rows(self):
        env, _, msr = _msr_env("maze-4x4", batch_size=2, history_length=3)
        td = env.reset()
        # run 0 walks to the goal, run 1 bumps into the west wall
        trs, td = drive(env, td, [[E, W], [E, W], [S, W], [S, W], [S, W], [E, S]])
        assert trs[-1]["next", "done"][:, 0].tolist() == [True, False]
        assert _history_keys(msr, 0) == [0]
        assert _history_keys(msr, 1) == [4, 0, 0]

    def test_repr(self):
        msr = MultiStateRecovery(DangerSet(batch_size=3, num_states=2, num_actions=2), history_length=torch.tensor([0, 3, 3]))
        assert "[0, 3]" in repr(msr)


@pytest.mark.parametrize("pipeline", [False, True])
def test_transition_root_observation_is_s_t(pipeline):
    base = MazeEnv("maze-4x4")
    env = base
    if pipeline:
        ds = danger_set_for(base)
        env = TransformedEnv(
            base,
            Compose(MultiStateRecovery(ds, history_length=0), FailurePrevention(ds), ResetCounter(max_steps=9, batch_size=1)),
        )
    td = env.reset()
    # E (0 -> 1), S (fails at 1, manual reset), E (0 -> 1 again)
    trs, _ = drive(env, td, [[E], [S], [E]])
    assert [t["observation"].item() for t in trs] == [0, 1, 0]
    assert [t["next", "observation"].item() for t in trs] == [1, 1, 1]


def test_first_q_update_of_an_episode_is_at_the_start_state():
    base = MazeEnv("maze-4x4")
    ds = danger_set_for(base)
    env = TransformedEnv(base, Compose(MultiStateRecovery(ds, history_length=3), FailurePrevention(ds)))
    learner = TabularQ(batch_size=1, num_states=16, num_actions=4, epsilon=0.0)
    td = env.reset()
    tr, _ = step(env, td, [E])
    learner.update(tr)
    assert learner.q[0].nonzero().tolist() == [[0, E]]
