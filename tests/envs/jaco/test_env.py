"""JacoBlocksEnv: the symbolic block env's tensordict contract, on the simulated arm."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from rfrl.danger_set import DangerSet
from rfrl.envs.block_rules import GOAL, NUM_STATES, STACKS, falls, state_index
from rfrl.envs.jaco import JacoBlocksEnv
from rfrl.envs.jaco.timing import PICK_AND_PLACE_SECONDS
from rfrl.experiment import RunSpec, run_batch
from rfrl.transforms import MultiStateRecovery


@pytest.fixture(scope="module")
def env():
    e = JacoBlocksEnv(batch_size=3)
    yield e
    e.close()


def _step(env: JacoBlocksEnv, td, actions):
    td["action"] = torch.tensor(actions)
    return env.step(td)["next"]


def test_check_env_specs(env):
    for _ in range(3):
        check_env_specs(env)


def test_contract_keys_shapes_and_state_spec(env):
    td = env.reset()
    assert td["observation"].dtype == torch.int64 and td["observation"].shape == (3,)
    assert td["action_mask"].shape == (3, 4) and td["action_mask"].all()
    assert td["failure"].shape == (3, 1) and not td["failure"].any()
    assert td["block_poses"].shape == (3, 4, 7) and td["block_poses"].dtype == torch.float32
    assert list(env.state_spec.keys()) == ["stack"]
    assert env._supports_set_state and (env.num_states, env.num_actions) == (NUM_STATES, 4)


def test_rewards_failures_and_the_goal(env):
    td = env.reset()
    out = _step(env, td, [0, 3, 0])  # A; D on the empty target falls; A
    assert out["observation"].tolist() == [state_index("A"), 0, state_index("A")]
    assert out["failure"].flatten().tolist() == [False, True, False]
    assert out["reward"].flatten().tolist() == [0.0, -1.0, 0.0]
    assert out["terminated"].flatten().tolist() == [False, True, False]
    assert out["action_mask"][0].tolist() == [False, True, True, True]
    td = env.reset()
    for a in (0, 1, 2):
        td = _step(env, td, [a, a, a])
    out = _step(env, td, [3, 3, 3])
    assert out["observation"].tolist() == [state_index(GOAL)] * 3
    assert out["reward"].flatten().tolist() == [1.0] * 3 and out["terminated"].all()
    assert not out["action_mask"].any()


def test_failure_keeps_the_stack_before_the_action(env):
    td = env.reset()
    td = _step(env, td, [0, 0, 0])
    td = _step(env, td, [2, 2, 2])
    out = _step(env, td, [3, 1, 3])  # A-C-D falls; A-C-B stands
    assert out["observation"].tolist() == [state_index("AC"), state_index("ACB"), state_index("AC")]
    assert out["failure"].flatten().tolist() == [True, False, True]
    # the poses show it: the next step starts from a standing A-C
    heights = out["block_poses"][0, :, 2]
    assert heights[3] < 0.03 and heights[2] > 0.07


def test_set_state_restores_the_rows_asked_for(env):
    td = env.reset()
    td = _step(env, td, [0, 0, 0])
    target = td.clone()
    target["stack"] = torch.tensor([state_index("AB"), 5, state_index("ACB")])
    target["_reset"] = torch.tensor([[True], [False], [True]])
    out = env.reset(target, set_state=True)
    assert out["observation"].tolist() == [state_index("AB"), state_index("A"), state_index("ACB")]
    assert [r.world.read().stack for r in env.robots] == [STACKS[s] for s in out["observation"].tolist()]
    # the env's own hook, as MultiStateRecovery calls it, returns every row's real state
    target["_reset"] = torch.tensor([[False], [False], [True]])  # reset() consumed it
    target["stack"] = torch.tensor([0, 0, state_index("AC")])
    inner = env._reset(target, set_state=True)
    assert inner["stack"].tolist() == [state_index("AB"), state_index("A"), state_index("AC")]


def test_impossible_and_bad_requests_are_clear_errors(env):
    td = env.reset()
    for stack, message in ((state_index("ACD"), "falls over"), (NUM_STATES, "not in 0..64")):
        bad = TensorDict({"stack": torch.tensor([stack, 0, 0]), "_reset": torch.ones(3, 1, dtype=torch.bool)},
                         batch_size=[3])
        with pytest.raises(ValueError, match=message):
            env.reset(bad, set_state=True)
    td = _step(env, env.reset(), [0, 0, 0])
    with pytest.raises(ValueError, match="already placed"):
        _step(env, td, [0, 1, 1])
    with pytest.raises(ValueError, match="not a block"):
        _step(env, td, [9, 1, 1])
    with pytest.raises(ValueError, match="mode must be"):
        JacoBlocksEnv(mode="slow")
    with pytest.raises(ValueError, match="batch_size"):
        JacoBlocksEnv(batch_size=0)


def test_nominal_model_is_the_rules():
    model = JacoBlocksEnv.nominal_model(None)  # needs no physics
    for s, stack in enumerate(STACKS):
        for a in range(4):
            assert bool(model.valid[s, a]) == (a not in stack)
            if a in stack:
                continue
            new = (*stack, a)
            assert bool(model.failure[s, a]) == falls(new)
            assert int(model.next_state[s, a]) == (s if falls(new) else state_index(new))
    assert (model.start, model.goal, model.shortest_path) == (0, state_index(GOAL), 4)


def test_same_actions_same_numbers_alone_or_in_a_batch():
    """Run 1 of a batch and the same run alone see the same poses, bit for bit."""
    batch, alone = JacoBlocksEnv(batch_size=2, seed=7), JacoBlocksEnv(batch_size=1, seed=8)
    try:
        tb, ta = batch.reset(), alone.reset()
        for a0, a1 in ((1, 0), (0, 2), (3, 3), (2, 1)):
            tb = _step(batch, tb, [a0, a1]) if tb["action_mask"][0, a0] else _step(batch, tb, [tb["action_mask"][0].int().argmax().item(), a1])
            ta = _step(alone, ta, [a1])
            assert torch.equal(tb["block_poses"][1], ta["block_poses"][0])
            assert tb["observation"][1] == ta["observation"][0]
    finally:
        batch.close()
        alone.close()


def test_recovery_restores_through_the_env():
    env = JacoBlocksEnv(batch_size=1)
    try:
        danger = DangerSet(batch_size=1, num_states=NUM_STATES, num_actions=4)
        tenv = TransformedEnv(env, MultiStateRecovery(danger, history_length=3))
        td = tenv.reset()
        for a in (0, 2):
            td["action"] = torch.tensor([a])
            td = tenv.step(td)["next"]
        td["action"] = torch.tensor([3])  # A-C-D falls: recover (to A-C, d = 0, or earlier)
        td = tenv.step(td)["next"]
        assert td["failure"].item() and td["recovered"].item() and not td["done"].item()
        assert env.robots[0].world.read().stack == STACKS[td["observation"].item()]
    finally:
        env.close()


def test_lost_physics_connection_is_a_clear_error():
    from rfrl.envs.jaco._pybullet import pybullet as p

    env = JacoBlocksEnv(batch_size=1)
    td = env.reset()
    p.disconnect(env.robots[0].world.client)
    td["action"] = torch.tensor([0])
    with pytest.raises(ConnectionError, match="disconnected"):
        env.step(td)
    env.close()


def test_run_batch_all_four_methods_fast_mode():
    specs = [RunSpec(m, seed=s, max_steps=50, alpha=0.2) for m in ("standard", "fp", "msr", "rfrl") for s in (0, 1)]
    result = run_batch("jaco-blocks", specs, episodes=8)
    assert len(result.records) == 8
    for spec, record in zip(specs, result.records):
        assert record["budget_episodes"] == 8
        if spec.method in ("msr", "rfrl"):
            assert record["budget_resets"] <= record["budget_failures"]
    assert result.q_values.shape == (8, NUM_STATES, 4)


def test_full_mode_moves_the_arm_for_a_step():
    env = JacoBlocksEnv(batch_size=1, mode="full")
    try:
        td = env.reset()
        world = env.robots[0].world
        steps = world.steps
        out = _step(env, td, [0])
        assert out["observation"].item() == state_index("A") and not out["failure"].any()
        assert (world.steps - steps) * world.time_step == pytest.approx(PICK_AND_PLACE_SECONDS)
    finally:
        env.close()


def test_nominal_model_is_the_symbolic_envs():
    from rfrl.envs.blocks import BlocksEnv

    ours, theirs = JacoBlocksEnv.nominal_model(None), BlocksEnv(batch_size=1).nominal_model()
    for field in ("next_state", "failure", "valid"):
        assert torch.equal(getattr(ours, field), getattr(theirs, field)), field
    for field in ("start", "goal", "shortest_path", "strict_ties"):
        assert getattr(ours, field) == getattr(theirs, field), field
