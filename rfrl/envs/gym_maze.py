"""The maze as a Gymnasium env (one run), registered as ``rfrl/Maze4x4-v0`` and ``rfrl/Maze11x11-v0``."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rfrl.envs.maze_layout import ACTION_NAMES, MazeLayout

__all__ = ["GYM_IDS", "MazeGymEnv", "register_gym_envs"]

#: Gymnasium ids of rfrl's mazes and their step limits.
GYM_IDS: dict[str, tuple[str, int]] = {
    "rfrl/Maze4x4-v0": ("maze-4x4", 200),
    "rfrl/Maze11x11-v0": ("maze-11x11", 1000),
}


class MazeGymEnv(gym.Env):
    """The grid maze of :class:`~rfrl.envs.MazeEnv` for one run, with Gymnasium's API.

    ## Action Space
    ``Discrete(4)``: 0 north, 1 south, 2 east, 3 west.

    ## Observation Space
    ``Discrete(S)``: the cell ``row * width + col``.

    ## Rewards
    +1 at the goal, -5 for moving into an obstacle (a failure: the robot stays where it was),
    -0.02 for any other move, a bump into the outer wall included.

    ## Episode End
    Terminated at the goal or at a failure; truncation comes from the registered
    ``max_episode_steps`` (200 for ``rfrl/Maze4x4-v0``, 1000 for ``rfrl/Maze11x11-v0``).

    ## Info
    ``failure`` (the step hit an obstacle) and ``action_mask`` (every action is valid).

    ## Failure and Recovery
    :meth:`get_state` / :meth:`set_state` read and put back the robot's cell, so a
    reset-free wrapper can move the robot back after a failure.

    Args:
        layout: a built-in maze name, a layout file or a :class:`~rfrl.envs.MazeLayout`.
        slip: probability that a move slips to one of its two perpendicular moves.
        render_mode: ``"ansi"`` for a text view, or ``None``.

    Example:
        >>> import gymnasium as gym
        >>> import rfrl.envs  # registers the ids
        >>> env = gym.make("rfrl/Maze4x4-v0")
        >>> env.reset(seed=0)[0]
        0
        >>> obs, reward, terminated, truncated, info = env.step(1)  # south
        >>> obs, round(reward, 2), info["failure"]
        (4, -0.02, False)
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(self, layout: str | MazeLayout = "maze-4x4", *, slip: float = 0.0, render_mode: str | None = None) -> None:
        if not 0.0 <= float(slip) <= 1.0:
            raise ValueError(f"slip must be a probability in [0, 1], got {slip}")
        if render_mode not in (None, "ansi"):
            raise ValueError(f"render_mode must be None or 'ansi', got {render_mode!r}")
        self.layout = layout if isinstance(layout, MazeLayout) else MazeLayout.from_name(layout)
        self.slip = float(slip)
        self.render_mode = render_mode
        target, blocked = self.layout.transition_tables()
        self._target = target.tolist()
        self._blocked = blocked.tolist()
        self.observation_space = spaces.Discrete(self.layout.num_cells)
        self.action_space = spaces.Discrete(len(ACTION_NAMES))
        self._perpendicular = ((3, 2), (2, 3), (0, 1), (1, 0))
        self._position = self.layout.start

    def _info(self, failure: bool) -> dict[str, Any]:
        return {"failure": failure, "action_mask": np.ones(len(ACTION_NAMES), dtype=np.int8)}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[int, dict[str, Any]]:
        super().reset(seed=seed)
        self._position = self.layout.start
        return self._position, self._info(False)

    def step(self, action: int) -> tuple[int, float, bool, bool, dict[str, Any]]:
        if not self.action_space.contains(action):
            raise ValueError(f"action must be 0..3 (N, S, E, W), got {action!r}")
        a = int(action)
        if self.slip > 0:
            u = self.np_random.random()
            if u >= 1.0 - self.slip:
                a = self._perpendicular[a][1 if u >= 1.0 - 0.5 * self.slip else 0]
        failure = self._blocked[self._position][a]
        if not failure:
            self._position = self._target[self._position][a]
        goal = self._position == self.layout.goal
        reward = -5.0 if failure else (1.0 if goal else -0.02)
        return self._position, reward, bool(failure or goal), False, self._info(bool(failure))

    def get_state(self) -> int:
        """The robot's cell (all the env's state)."""
        return self._position

    def set_state(self, state: int) -> None:
        """Puts the robot in ``state`` (a free cell)."""
        state = int(state)
        if not 0 <= state < self.layout.num_cells or self.layout.is_obstacle(state):
            raise ValueError(f"cannot put the robot in cell {state}: not a free cell of {self.layout.name}")
        self._position = state

    def render(self) -> str | None:
        if self.render_mode != "ansi":
            return None
        rows = [list(line) for line in self.layout.rows]
        r, c = divmod(self._position, self.layout.width)
        rows[r][c] = "@"
        return "\n".join("".join(line) for line in rows)


def register_gym_envs() -> None:
    """Registers :data:`GYM_IDS` with Gymnasium (idempotent)."""
    for env_id, (layout, steps) in GYM_IDS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id, entry_point="rfrl.envs.gym_maze:MazeGymEnv", kwargs={"layout": layout},
                max_episode_steps=steps,
            )
