"""TabularFailureWrapper: failure rules, the goal key, and the keys rfrl reads."""

from __future__ import annotations

import gymnasium as gym
import minigrid  # noqa: F401
import numpy as np
import pytest

from rfrl.envs.gym_state import state_protocol_for
from rfrl.envs.gym_tabular import FailureRule, TabularFailureWrapper


def _wrap(env_id, rule, **kwargs):
    env = gym.make(env_id, **kwargs)
    return TabularFailureWrapper(env, rule, protocol=state_protocol_for(env))


@pytest.mark.parametrize("kwargs", [{}, {"reward": -1.0, "on_terminate": True}, {"reward": float("nan")}])
def test_a_failure_rule_needs_exactly_one_definition(kwargs):
    with pytest.raises(ValueError, match="failure"):
        FailureRule(**kwargs)


def test_frozenlake_hole_is_a_failure_and_the_goal_has_its_own_key():
    env = _wrap("FrozenLake-v1", FailureRule(on_terminate=True), is_slippery=False)
    obs, _ = env.reset(seed=0)
    assert obs["observation"] == 0 and env.num_states == 17 and env.goal == 16
    obs, reward, terminated, _, _ = env.step(2)  # right
    assert (obs["observation"], obs["failure"][0], terminated) == (1, 0, False)
    obs, reward, terminated, _, _ = env.step(1)  # down, into the hole at (1, 1)
    assert obs["failure"][0] == 1 and terminated and reward == 0.0
    env.reset(seed=0)
    for a in (1, 1, 2, 2, 1, 2):  # down, down, right, right, down, right: the goal
        obs, reward, terminated, _, _ = env.step(a)
    assert obs["observation"] == env.goal and obs["failure"][0] == 0 and terminated and reward == 1.0


def test_a_reward_defined_failure_ends_the_episode_even_where_the_env_goes_on():
    env = _wrap("CliffWalking-v1", FailureRule(reward=-100.0))
    obs, _ = env.reset(seed=0)
    assert obs["observation"] == 36
    obs, reward, terminated, _, _ = env.step(1)  # right, off the start into the cliff
    assert reward == -100.0 and obs["failure"][0] == 1 and terminated
    # the env itself sent the agent back to the start and carries on
    assert obs["observation"] == 36 and env.unwrapped.s == 36


def test_state_vector_restores_through_the_wrapper():
    env = _wrap("MiniGrid-LavaGapS5-v0", FailureRule(on_terminate=True))
    first, _ = env.reset(seed=0)
    env.step(1)
    moved, *_ = env.step(2)
    env.step(0)
    back = env.set_state(moved["gym_state"])
    assert back["observation"] == moved["observation"]
    np.testing.assert_array_equal(back["gym_state"], moved["gym_state"])
    assert first["observation"] != moved["observation"]


def test_bad_spaces_are_clear_errors():
    with pytest.raises(ValueError, match="discrete action space"):
        _wrap("MountainCarContinuous-v0", FailureRule(on_terminate=True))
    with pytest.raises(ValueError, match="discrete state"):
        _wrap("CartPole-v1", FailureRule(on_terminate=True))
