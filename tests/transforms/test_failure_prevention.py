"""Tests for rfrl.transforms.FailurePrevention: action_mask = valid(s) & ~A_d(s) & ~predicted(s)."""

from __future__ import annotations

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


def _fp_env(layout="maze-4x4", *, batch_size=1, env_cls=MazeEnv, **fp_kwargs):
    base = env_cls(layout, batch_size=batch_size)
    ds = danger_set_for(base)
    fp = FailurePrevention(ds, **fp_kwargs)
    return TransformedEnv(base, fp), ds, fp


def _transition(obs, action, next_obs, failure, *, valid=None, next_valid=None, num_actions=4):
    b = len(obs)
    ones = torch.ones(b, num_actions, dtype=torch.bool)
    return TensorDict(
        observation=torch.tensor(obs),
        action=torch.tensor(action),
        action_mask=ones.clone() if valid is None else valid,
        next=TensorDict(
            observation=torch.tensor(next_obs),
            action_mask=ones.clone() if next_valid is None else next_valid,
            failure=torch.tensor(failure).reshape(b, 1),
            batch_size=[b],
        ),
        batch_size=[b],
    )


class TestFailurePrevention(TransformContract):
    # -- the contract -------------------------------------------------------------------
    def test_no_env(self):
        ds = DangerSet(batch_size=2, num_states=16, num_actions=4)
        fp = FailurePrevention(ds)
        # run 0 fails moving south from cell 1; run 1 moves west from 6 without failing
        td = _transition([1, 6], [S, W], [1, 6], [True, False])
        out = fp(td)
        assert ds.lookup(torch.tensor([1, 6])).tolist() == [
            [False, True, False, False],
            [False, False, False, False],
        ]
        # both the current and the next state's masks are narrowed (both are cell 1 for run 0)
        assert out["action_mask"].tolist() == [[True, False, True, True], [True] * 4]
        assert out["next", "action_mask"].tolist() == [[True, False, True, True], [True] * 4]
        assert out["dead_end"].shape == (2, 1) and not out["dead_end"].any()
        assert out["next", "dead_end"].shape == (2, 1)
        # recording is idempotent: the same transition again adds nothing
        fp(_transition([1, 6], [S, W], [1, 6], [True, False]))
        assert ds.count().tolist() == [1, 0]
        # a tensordict without "next" is only masked, nothing recorded
        plain = TensorDict(
            observation=torch.tensor([1, 1]), action_mask=torch.ones(2, 4, dtype=torch.bool), batch_size=[2]
        )
        assert fp(plain)["action_mask"].tolist() == [[True, False, True, True], [True] * 4]
        assert ds.count().tolist() == [1, 0]

    @pytest.mark.parametrize("layout", ["maze-4x4", "maze-11x11"])
    @pytest.mark.parametrize("batch_size", [1, 5])
    @pytest.mark.parametrize("update_action_spec", [True, False])
    def test_check_env_specs(self, layout, batch_size, update_action_spec):
        env, ds, _ = _fp_env(layout, batch_size=batch_size, update_action_spec=update_action_spec)
        # some recorded dangers at the start, so the mask is not trivially all True
        ds.record(torch.zeros(batch_size, dtype=torch.int64), torch.full((batch_size,), E), torch.ones(batch_size, dtype=torch.bool))
        check_env_specs(env, seed=0)
        assert "dead_end" in env.observation_spec.keys()
        assert env.reset()["action_mask"][:, E].logical_not().all()

    def test_batched_env(self):
        b = 8
        flags = torch.tensor([r % 4 < 2 for r in range(b)])  # masking on rows 0, 1, 4, 5
        env, ds, _ = _fp_env("maze-4x4", batch_size=b, mask=flags)
        # even rows fail south from cell 1 (into 5), odd rows fail east from cell 4 (into 5)
        first = [E if r % 2 == 0 else S for r in range(b)]
        second = [S if r % 2 == 0 else E for r in range(b)]
        td = env.reset()
        tr1, td = step(env, td, first)
        assert tr1["next", "action_mask"].all()  # nothing recorded yet
        tr2, td = step(env, td, second)
        assert tr2["next", "failure"].all() and tr2["next", "done"].all()
        assert ds.count().tolist() == [1] * b
        cells = torch.tensor([1 if r % 2 == 0 else 4 for r in range(b)])
        expected = torch.zeros(b, 4, dtype=torch.bool)
        expected[torch.arange(b), torch.tensor(second)] = True
        assert torch.equal(ds.lookup(cells), expected)
        # back at the start (reset by step_and_maybe_reset), walk into the same cells again
        tr3, td = step(env, td, first)
        assert torch.equal(tr3["next", "observation"], cells)
        mask = tr3["next", "action_mask"]
        for r in range(b):
            want = ~expected[r] if flags[r] else torch.ones(4, dtype=torch.bool)
            assert torch.equal(mask[r], want), r

    def test_compose(self):
        b, steps = 4, 120
        base = MazeEnv("maze-11x11", batch_size=b)
        ds = danger_set_for(base)
        flags = torch.tensor([True, False, True, False])
        env = TransformedEnv(
            base,
            Compose(
                MultiStateRecovery(ds, history_length=torch.tensor([3, 3, 0, 0])),
                FailurePrevention(ds, mask=flags),
                ResetCounter(max_steps=40, batch_size=b),
                StepCounter(step_count_key="actions"),
                RewardSum(),
            ),
        )
        learner = TabularQ(batch_size=b, num_states=base.num_states, num_actions=4, epsilon=0.5)
        roll = env.rollout(steps, policy=learner, break_when_any_done=False)
        assert roll.batch_size == (b, steps)
        assert ds.count().min() > 0  # every run met obstacles
        obs, act, mask = roll["observation"], roll["action"], roll["action_mask"]
        # the learner only ever picks allowed actions
        assert mask.gather(-1, act.unsqueeze(-1)).all()
        # every masked action of a masking run is in the (only growing) final A_d;
        # non-masking runs see the env's own mask
        final = ds.lookup(obs)  # [B, T, A]
        assert not (~mask & ~final)[flags].any()
        assert mask[~flags].all()
        # RewardSum accumulates over each episode
        rewards = roll["next", "reward"][..., 0]
        done = roll["next", "done"][..., 0]
        ep = roll["next", "episode_reward"][..., 0]
        for r in range(b):
            acc = 0.0
            for t in range(steps):
                acc += float(rewards[r, t])
                assert ep[r, t].item() == pytest.approx(acc, abs=1e-4)
                if done[r, t]:
                    acc = 0.0

    def test_state_dict(self):
        env, ds, fp = _fp_env("maze-4x4", batch_size=3, mask=torch.tensor([True, False, True]))
        td = env.reset()
        _, td = drive(env, td, [[E, S, E], [S, E, S], [E, S, E]])
        assert ds.count().sum() > 0
        sd = fp.state_dict()
        assert set(sd) == {"danger_set.unsafe", "mask"}

        env2, ds2, fp2 = _fp_env("maze-4x4", batch_size=3, mask=torch.tensor([True, False, True]))
        env2.reset()
        fp2.load_state_dict(sd)
        assert torch.equal(ds2.unsafe, ds.unsafe)
        assert torch.equal(fp2.mask, fp.mask)
        # both envs continue identically from the same positions
        place(env2, td["observation"])
        td2 = td.clone()
        for actions in ([S, S, S], [E, E, S], [N, W, E], [S, S, S], [E, E, E]):
            tr, td = step(env, td, actions)
            tr2, td2 = step(env2, td2, actions)
            assert_td_equal(tr, tr2)
        assert torch.equal(ds2.unsafe, ds.unsafe)
        # the restored set is live: records after the load reach the new buffer
        assert ds2.count().sum() > 0

    def test_state_dict_restores_mask_flags(self):
        ds = DangerSet(batch_size=1, num_states=16, num_actions=4)
        ds.record(torch.tensor([0]), torch.tensor([E]), torch.tensor([True]))
        masking = FailurePrevention(ds, mask=True)
        fresh = FailurePrevention(DangerSet(batch_size=1, num_states=16, num_actions=4), mask=False)
        fresh.load_state_dict(masking.state_dict())
        assert fresh.mask.all()
        td = TensorDict(observation=torch.tensor([0]), action_mask=torch.ones(1, 4, dtype=torch.bool), batch_size=[1])
        assert fresh(td)["action_mask"].tolist() == [[True, True, False, True]]

    # -- specifics ----------------------------------------------------------------------
    @pytest.mark.parametrize("env_cls", [MazeEnv, WalledMaze])
    def test_mask_is_exactly_valid_and_not_danger(self, env_cls):
        gen = torch.Generator().manual_seed(0)
        b = 16
        env, ds, _ = _fp_env("maze-11x11", batch_size=b, env_cls=env_cls)
        env.reset()
        free = (~env.base_env.layout.obstacle_mask()).nonzero().flatten()
        for _ in range(10):
            ds.unsafe.copy_(torch.rand(ds.unsafe.shape, generator=gen) < 0.4)
            cells = free[torch.randint(len(free), (b,), generator=gen)]
            td = env.base_env.reset(TensorDict(position=cells, _reset=torch.ones(b, 1, dtype=torch.bool), batch_size=[b]), set_state=True)
            valid = td["action_mask"].clone()
            out = env.transform(td)  # FailurePrevention.forward on the env's own output
            want = valid & ~ds.lookup(cells)
            dead = ~want.any(-1)
            want[dead] = valid[dead]
            assert torch.equal(out["action_mask"], want)
            assert torch.equal(out["dead_end"][:, 0], dead)

    def test_never_widens_the_env_mask(self):
        env, ds, _ = _fp_env("maze-4x4", batch_size=2, env_cls=WalledMaze, mask=torch.tensor([True, False]))
        td = env.reset()
        # at the start (upper-left corner) only S and E stay on the grid
        assert td["action_mask"].tolist() == [[False, True, True, False]] * 2
        ds.record(torch.tensor([0, 0]), torch.tensor([E, E]), torch.tensor([True, True]))
        td = env.reset()
        assert td["action_mask"].tolist() == [[False, True, False, False], [False, True, True, False]]
        td = TensorDict(
            observation=torch.tensor([0, 0]), action_mask=torch.tensor([[False, True, True, False]] * 2), batch_size=[2]
        )
        out = env.transform(td.clone())
        assert not (out["action_mask"] & ~td["action_mask"]).any()

    @pytest.mark.parametrize("env_cls", [MazeEnv, WalledMaze])
    def test_all_masked_state_falls_back_to_valid(self, env_cls):
        env, ds, _ = _fp_env("maze-4x4", batch_size=2, env_cls=env_cls, update_action_spec=True)
        valid = env.reset()["action_mask"][0].clone()
        # run 0: every valid action at the start is dangerous; run 1: only one of them
        for a in valid.nonzero().flatten().tolist():
            ds.record(torch.tensor([0, 0]), torch.tensor([a, a]), torch.tensor([True, a == E]))
        td = env.reset()
        assert td["dead_end"][:, 0].tolist() == [True, False]
        assert torch.equal(td["action_mask"][0], valid)
        assert torch.equal(td["action_mask"][1], valid & (torch.arange(4) != E))
        # masked sampling does not crash on the fallback row and stays within valid
        for _ in range(50):
            a = env.rand_action(td.clone())["action"]
            assert td["action_mask"][torch.arange(2), a].all()

    def test_mask_false_records_but_does_not_mask(self):
        env, ds, _ = _fp_env("maze-4x4", batch_size=1, mask=False)
        td = env.reset()
        trs, td = drive(env, td, [[E], [S], [E]])
        assert trs[1]["next", "failure"].item()
        assert ds.lookup(torch.tensor([1])).tolist() == [[False, True, False, False]]
        assert trs[2]["next", "observation"].item() == 1
        assert trs[2]["next", "action_mask"].all()
        assert not trs[2]["next", "dead_end"].any()

    def test_predictor_output_is_added_to_danger_set_and_masked(self):
        calls = []

        def predictor(states, tensordict):
            calls.append(states.clone())
            # predicts: east is unsafe at the start, north is unsafe everywhere (N is not valid
            # at the start of the walled maze)
            out = torch.zeros(states.shape[0], 4, dtype=torch.bool)
            out[:, N] = True
            out[:, E] = states == 0
            return out

        env, ds, _ = _fp_env("maze-4x4", batch_size=2, env_cls=WalledMaze, predictor=predictor, mask=torch.tensor([True, False]))
        td = env.reset()
        assert calls and calls[-1].tolist() == [0, 0]
        # predicted & valid go into A_d (run 1 records too, it only does not mask)
        assert ds.lookup(torch.tensor([0, 0])).tolist() == [[False, False, True, False]] * 2
        assert td["action_mask"].tolist() == [[False, True, False, False], [False, True, True, False]]
        tr, td = step(env, td, [S, S])
        assert calls[-1].tolist() == [4, 4]
        assert ds.lookup(torch.tensor([4, 4]))[:, N].all()
        assert tr["next", "action_mask"].tolist() == [[False, True, True, False], [True, True, True, False]]

    def test_bad_arguments_raise_type_error(self):
        ds = DangerSet(batch_size=1, num_states=4, num_actions=4)
        with pytest.raises(TypeError, match="DangerSet"):
            FailurePrevention(torch.zeros(1, 4, 4, dtype=torch.bool))
        with pytest.raises(TypeError, match="DangerSet"):
            FailurePrevention(None)
        with pytest.raises(TypeError, match="callable"):
            FailurePrevention(ds, predictor=3)
        with pytest.raises(TypeError, match="callable"):
            FailurePrevention(ds, predictor=torch.zeros(1, 4, dtype=torch.bool))

    @pytest.mark.parametrize("state", [16, -1])
    def test_observation_outside_the_danger_set_raises(self, state):
        fp = FailurePrevention(DangerSet(batch_size=1, num_states=16, num_actions=4))
        td = TensorDict(observation=torch.tensor([state]), action_mask=torch.ones(1, 4, dtype=torch.bool), batch_size=[1])
        with pytest.raises(ValueError, match="outside"):
            fp(td)

    def test_missing_observation_keys_raise(self):
        base = MazeEnv("maze-4x4")
        fp = FailurePrevention(danger_set_for(base), mask_key="no_such_mask")
        with pytest.raises(KeyError, match="no_such_mask"):
            TransformedEnv(base, fp).observation_spec

    def test_rand_action_respects_mask(self):
        env, ds, _ = _fp_env("maze-4x4", batch_size=3, update_action_spec=True)
        ds.record(torch.tensor([0, 0, 0]), torch.tensor([E, S, N]), torch.tensor([True, True, False]))
        ds.record(torch.tensor([0, 0, 0]), torch.tensor([S, W, N]), torch.tensor([True, False, False]))
        td = env.reset()
        allowed = td["action_mask"]
        assert allowed.tolist() == [[True, False, False, True], [True, False, True, True], [True] * 4]
        seen = torch.zeros(3, 4, dtype=torch.bool)
        for _ in range(300):
            a = env.rand_action(td.clone())["action"]
            assert allowed[torch.arange(3), a].all()
            seen[torch.arange(3), a] = True
        assert torch.equal(seen, allowed)

    def test_rand_action_ignores_mask_without_update_action_spec(self):
        env, ds, _ = _fp_env("maze-4x4", batch_size=1, update_action_spec=False)
        ds.record(torch.tensor([0]), torch.tensor([E]), torch.tensor([True]))
        td = env.reset()
        assert not td["action_mask"][0, E]
        sampled = {env.rand_action(td.clone())["action"].item() for _ in range(200)}
        assert E in sampled

    def test_slip_records_the_chosen_action(self):
        # slip = 1: the move is always perpendicular. From cell 4, choosing N slips W (off
        # the grid: stay) or E (into the obstacle at 5); A_d records the chosen N (Eq. 2).
        b = 32
        base = MazeEnv("maze-4x4", batch_size=b, slip=1.0, seed=3)
        ds = danger_set_for(base)
        env = TransformedEnv(base, FailurePrevention(ds))
        td = env.reset()
        place(env, torch.full((b,), 4))
        td["observation"] = torch.full((b,), 4)
        tr, _ = step(env, td, [N] * b)
        failed = tr["next", "failure"][:, 0]
        assert failed.any() and (~failed).any()
        unsafe = ds.lookup(torch.full((b,), 4))
        assert torch.equal(unsafe[:, N], failed)
        assert not unsafe[:, [S, E, W]].any()

    def test_repr(self):
        fp = FailurePrevention(DangerSet(batch_size=4, num_states=2, num_actions=2), mask=torch.tensor([1, 0, 1, 1]).bool())
        assert "3/4" in repr(fp)
