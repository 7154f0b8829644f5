"""The state protocol's built-ins restore Gymnasium envs exactly."""

from __future__ import annotations

import gymnasium as gym
import minigrid  # noqa: F401  (registers the MiniGrid ids)
import numpy as np
import pytest

import rfrl.envs  # noqa: F401  (registers rfrl/Maze4x4-v0)
from rfrl.envs.gym_state import (
    MethodState,
    MiniGridState,
    ToyTextState,
    state_protocol_for,
)


def test_builtins_are_found_by_env_family():
    assert isinstance(state_protocol_for(gym.make("FrozenLake-v1")), ToyTextState)
    assert isinstance(state_protocol_for(gym.make("CliffWalking-v1")), ToyTextState)
    assert isinstance(state_protocol_for(gym.make("MiniGrid-LavaGapS5-v0")), MiniGridState)
    assert isinstance(state_protocol_for(gym.make("rfrl/Maze4x4-v0")), MethodState)
    assert state_protocol_for(gym.make("CartPole-v1")) is None
    assert state_protocol_for(gym.make("Blackjack-v1")) is None  # toy-text, but a Tuple observation


@pytest.mark.parametrize("env_id", ["FrozenLake-v1", "CliffWalking-v1", "Taxi-v4"])
def test_toy_text_restores_the_state_and_its_future(env_id):
    env = gym.make(env_id)
    protocol = state_protocol_for(env)
    env.reset(seed=1)
    for a in (1, 2, 2):
        env.step(a)
    saved = protocol.get_state(env.unwrapped)
    after = [env.step(a)[:2] for a in (1, 1)]
    env.step(0)
    assert protocol.set_state(env.unwrapped, saved) == saved[0]
    np.testing.assert_array_equal(protocol.get_state(env.unwrapped), saved)
    if env_id != "FrozenLake-v1":  # deterministic moves: the same future again
        assert [env.step(a)[:2] for a in (1, 1)] == after


def _run(env, actions):
    return [env.step(a)[1:3] for a in actions]


def test_minigrid_round_trip_restores_pose_step_count_and_carried_object():
    from minigrid.core.world_object import Key

    env = gym.make("MiniGrid-Empty-6x6-v0")
    protocol = state_protocol_for(env)
    raw = env.unwrapped
    env.reset(seed=3)
    raw.grid.set(*raw.front_pos, Key("yellow"))
    assert protocol.valid_actions(raw, 7)[3]  # pickup: a key in front, empty hands
    env.step(3)
    env.step(1)
    assert raw.carrying is not None and raw.carrying.type == "key"
    saved = protocol.get_state(raw)
    pose = (tuple(raw.agent_pos), raw.agent_dir, raw.step_count)
    future = _run(env, [4, 1, 2, 2, 0, 2])  # drop the key, turn, walk
    assert raw.carrying is None
    protocol.set_state(raw, saved)
    assert (tuple(raw.agent_pos), raw.agent_dir, raw.step_count) == pose
    assert raw.carrying is not None and raw.carrying.type == "key" and raw.carrying.color == "yellow"
    np.testing.assert_array_equal(protocol.get_state(raw), saved)
    assert _run(env, [4, 1, 2, 2, 0, 2]) == future


def test_minigrid_key_and_valid_actions():
    env = gym.make("MiniGrid-LavaGapS5-v0")
    protocol = state_protocol_for(env)
    env.reset(seed=0)
    raw = env.unwrapped
    x, y = raw.agent_pos
    assert protocol.key(raw, None) == (y * raw.width + x) * 4 + raw.agent_dir
    assert protocol.num_keys(raw) == raw.width * raw.height * 4
    # no objects in LavaGap: only left, right and forward do something
    assert protocol.valid_actions(raw, 7).tolist() == [True, True, True, False, False, False, False]
