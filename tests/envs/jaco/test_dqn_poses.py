"""DQN on the JACO arm's continuous observations: the blocks' poses as features, A_d keyed on them."""

from __future__ import annotations

import pytest
import torch

from rfrl.envs.block_rules import STACKS, falls
from rfrl.envs.jaco import JacoBlocksEnv
from rfrl.experiment import RunSpec, build_batch, run_batch
from rfrl.keyed_danger_set import KeyedDangerSet

POSES = {"features": "poses", "danger_key": "block_poses", "resolution": 0.02, "hidden": (16,), "minibatch": 8,
         "learning_starts": 10, "target_update": 10, "zero_init": False}


def test_one_stack_one_pose_key_whatever_the_path() -> None:
    """The same stack reached along different episodes (and after a restore) gets one key: the
    poses' noise stays inside a grid cell, so A_d recorded in it applies when it comes back."""
    env = JacoBlocksEnv(batch_size=1)
    keys = KeyedDangerSet(batch_size=1, num_actions=4, resolution=POSES["resolution"])
    seen: dict[int, set[int]] = {}
    try:
        for order in ([0, 1, 2], [0, 2, 1], [0, 1, 2, 3], [0, 1], [0, 2]):
            td = env.reset()
            seen.setdefault(int(td["observation"]), set()).add(int(keys.key_of(td["block_poses"])[0]))
            for a in order:
                td["action"] = torch.tensor([a])
                td = env.step(td)["next"]
                seen.setdefault(int(td["observation"]), set()).add(int(keys.key_of(td["block_poses"])[0]))
    finally:
        env.close()
    assert len(seen) >= 5  # start, A, A-B, A-C, A-B-C, A-C-B, ...
    assert all(len(k) == 1 for k in seen.values()), seen
    assert len({next(iter(k)) for k in seen.values()}) == len(seen)  # different stacks, different keys


def test_dqn_rfrl_on_poses_recovers_every_failure_and_masks_what_failed() -> None:
    specs = [RunSpec("rfrl", seed=s, max_steps=50) for s in range(2)] + [RunSpec("fp", seed=0, max_steps=50)]
    result = run_batch("jaco-blocks", specs, episodes=12, learner="dqn", learner_options=dict(POSES))
    rfrl, fp = result.records[:2], result.records[2]
    for rec in rfrl:
        assert rec["budget_failures"] > 0
        assert rec["budget_recoveries"] == rec["budget_failures"]  # every failure recovered
        # what resets remain are 50-step timeouts (a young network walking back into a dead end)
        assert rec["budget_resets"] <= rec["budget_episodes"] and rec["budget_total_steps"] >= 50 * rec["budget_resets"]
    # fp fails at most once per unsafe (stack, block) pair, except in dead ends whose every
    # block is masked (the fallback explores all of them again)
    unsafe_pairs = sum(falls((*s, a)) for s in STACKS for a in range(4) if a not in s)
    assert 0 < fp["budget_failures"] <= unsafe_pairs + 12
    assert fp["budget_resets"] == fp["budget_failures"]


def test_state_observations_are_what_the_env_shows_in_each_stack() -> None:
    env = JacoBlocksEnv(batch_size=1)
    try:
        table = env.state_observations()["block_poses"]
        assert table.shape == (65, 4, 7)
        keys = KeyedDangerSet(batch_size=1, num_actions=4, resolution=POSES["resolution"])
        td = env.reset()
        for a in (0, 2, 1):  # A, A-C, A-C-B
            td["action"] = torch.tensor([a])
            td = env.step(td)["next"]
            s = int(td["observation"])
            assert torch.allclose(td["block_poses"][0], table[s], atol=1e-4)
            assert keys.key_of(td["block_poses"]) == keys.key_of(table[s : s + 1])
    finally:
        env.close()
    with pytest.raises(NotImplementedError, match="fast mode"):
        JacoBlocksEnv.state_observations(type("Full", (), {"mode": "full"})())  # type: ignore[arg-type]


def test_dqn_on_poses_has_a_convergence_check_that_sees_a_converged_run() -> None:
    batch = build_batch("jaco-blocks", [RunSpec("rfrl", seed=1, max_steps=50)], learner="dqn",
                        learner_options=dict(POSES))
    try:
        assert batch.convergence is not None and batch.danger_set.num_states == 65
        from rfrl.training import train

        result = train(batch.env, batch.learner, counter=batch.counter, convergence=batch.convergence, episodes=40)
        # the view's rows are A_d at each stack's pose key: only stacks with a failing block have one
        unsafe = batch.danger_set.unsafe[0]
        for s, stack in enumerate(STACKS):
            if any(falls(stack[:n]) for n in range(1, len(stack) + 1)):
                continue  # a stack that cannot stand shows the empty table's poses (and its row)
            for a in range(4):
                if unsafe[s, a]:
                    assert a not in stack and falls((*stack, a)), (stack, a)
        assert unsafe.any()
        assert result.records[0]["converged"]
    finally:
        batch.env.close()


def test_the_keyed_set_on_poses_holds_only_failing_stacks() -> None:
    batch = build_batch("jaco-blocks", [RunSpec("rfrl", seed=3, max_steps=50)], learner="dqn",
                        learner_options=dict(POSES))
    try:
        from rfrl.training import train

        train(batch.env, batch.learner, counter=batch.counter, convergence=batch.convergence, episodes=8)
        danger = batch.danger_set
        assert isinstance(danger, KeyedDangerSet) and danger.resolution == POSES["resolution"]
        # a stack has at most one row; only stacks with a failing block have one
        failing_stacks = sum(any(falls((*s, a)) for a in range(4) if a not in s) for s in STACKS)
        assert 0 < danger.num_rows <= failing_stacks
    finally:
        batch.env.close()
