"""probe_model: Gymnasium dynamics as the tables the convergence check reads."""

from __future__ import annotations

import gymnasium as gym
import minigrid  # noqa: F401
import numpy as np
import pytest

from rfrl.envs.gym_model import probe_model
from rfrl.envs.gym_state import state_protocol_for
from rfrl.envs.gym_tabular import FailureRule, TabularFailureWrapper
from rfrl.envs.maze import MazeEnv

# FrozenLake's actions (left, down, right, up) as the maze's (N, S, E, W)
_TO_MAZE = {0: 3, 1: 1, 2: 2, 3: 0}


def _wrap(env, rule=None, protocol="auto"):
    rule = rule or FailureRule(on_terminate=True)
    return TabularFailureWrapper(env, rule, protocol=state_protocol_for(env) if protocol == "auto" else protocol)


def test_frozenlake_model_is_maze_4x4():
    model = probe_model(_wrap(gym.make("FrozenLake-v1", is_slippery=False)))
    maze = MazeEnv("maze-4x4").nominal_model()
    assert (model.start, model.goal, model.shortest_path, model.slip) == (0, 16, maze.shortest_path, 0.0)
    holes = {5, 7, 11, 12}
    for s in set(range(15)) - holes:
        for a, m in _TO_MAZE.items():
            assert bool(model.failure[s, a]) == bool(maze.failure[s, m]), (s, a)
            if not maze.failure[s, m]:
                expected = int(maze.next_state[s, m])
                assert int(model.next_state[s, a]) == (16 if expected == 15 else expected), (s, a)


def test_slippery_frozenlake_is_an_intended_move_and_two_slips():
    model = probe_model(_wrap(gym.make("FrozenLake-v1", is_slippery=True)))
    assert model.slip == pytest.approx(2 / 3)
    # from (0, 1) going down: intended (1, 1) is a hole; the slips go left to 0 and right to 2
    assert bool(model.slip_failure[1, 1, 0])
    assert sorted(model.slip_next_state[1, 1, 1:].tolist()) == [0, 2]
    # the intended outcome of every action is the deterministic model's move
    plain = probe_model(_wrap(gym.make("FrozenLake-v1", is_slippery=False)))
    live = ~plain.failure[:15]
    assert bool((model.next_state[:15][live] == plain.next_state[:15][live]).all())


def test_minigrid_model_by_exploration_walks_to_the_goal():
    wrapper = _wrap(gym.make("MiniGrid-LavaGapS5-v0"))
    wrapper.reset_seed = 0
    model = probe_model(wrapper)
    assert model.shortest_path > 0
    # replay the model's shortest path in a fresh env: it reaches the goal, no failure
    env = _wrap(gym.make("MiniGrid-LavaGapS5-v0"))
    env.reset_seed = 0
    obs, _ = env.reset()
    s, steps = int(obs["observation"]), 0
    depth = {model.goal: 0}
    # a backward BFS gives each state's distance to the goal
    frontier = [model.goal]
    while frontier:
        nxt = []
        for t in frontier:
            for u in range(model.next_state.shape[0]):
                for a in range(model.next_state.shape[1]):
                    if model.valid[u, a] and not model.failure[u, a] and int(model.next_state[u, a]) == t and u not in depth:
                        depth[u] = depth[t] + 1
                        nxt.append(u)
        frontier = nxt
    assert depth[s] == model.shortest_path
    while s != model.goal:
        a = next(a for a in range(3) if not model.failure[s, a] and depth.get(int(model.next_state[s, a]), 1e9) == depth[s] - 1)
        obs, reward, terminated, *_ = env.step(a)
        assert not obs["failure"][0]
        s, steps = int(obs["observation"]), steps + 1
    assert steps == model.shortest_path and terminated and reward > 0


class _Corridor(gym.Env):
    """Five cells in a row, a pit at the left end, the goal at the right; no state protocol.
    With ``noisy`` a move goes the wrong way half the time."""

    def __init__(self, noisy: bool = False) -> None:
        self.observation_space = gym.spaces.Discrete(5)
        self.action_space = gym.spaces.Discrete(2)
        self.noisy = noisy

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = 2
        return self.pos, {}

    def step(self, action):
        move = 1 if action == 1 else -1
        if self.noisy and self.np_random.random() < 0.5:
            move = -move
        self.pos += move
        return self.pos, (-1.0 if self.pos == 0 else (1.0 if self.pos == 4 else 0.0)), self.pos in (0, 4), False, {}


def test_protocol_less_envs_are_explored_by_replaying_actions():
    model = probe_model(_wrap(_Corridor(), protocol=None))
    assert (model.start, model.goal, model.shortest_path) == (2, 5, 2)
    assert bool(model.failure[1, 0]) and not model.failure[1, 1]


def test_a_stochastic_env_without_a_table_is_a_clear_error():
    with pytest.raises(ValueError, match="stochastic"):
        probe_model(_wrap(_Corridor(noisy=True), protocol=None))


def test_unsupported_slip_structure_is_a_clear_error():
    env = gym.make("FrozenLake-v1", is_slippery=False)
    table = env.unwrapped.P
    _, s2, r, t = table[0][2][0]
    table[0][2] = [(0.5, s2, r, t), (0.5, 0, 0.0, False)]
    with pytest.raises(ValueError, match="outcome probabilities"):
        probe_model(_wrap(env))
    np.testing.assert_equal(len(table[0][2]), 2)
