"""Entry-point factories for rfrl's own envs (registered in ``pyproject.toml``)."""

from __future__ import annotations

from typing import Any

from rfrl.envs.blocks import BlocksEnv
from rfrl.envs.maze import MazeEnv

__all__ = ["blocks", "maze_4x4", "maze_11x11"]


def blocks(**kwargs: Any) -> BlocksEnv:
    """The paper's block stacking (Tables 6-7), symbolic: the rules without the arm."""
    if "slip" in kwargs:
        raise ValueError("the block-stacking env is deterministic: it has no slip probability")
    return BlocksEnv(**kwargs)


def maze_4x4(**kwargs: Any) -> MazeEnv:
    """FrozenLake's 4x4 map with holes as obstacles (the paper's Table 1 maze)."""
    return MazeEnv("maze-4x4", **kwargs)


def maze_11x11(**kwargs: Any) -> MazeEnv:
    """The paper's 11x11 maze: 43 obstacles, one 32-move shortest path, dead ends."""
    return MazeEnv("maze-11x11", **kwargs)


maze_4x4.default_max_steps = 200  # type: ignore[attr-defined]  # Table 1's limit
maze_11x11.default_max_steps = 1000  # type: ignore[attr-defined]  # Figure 7's largest
blocks.default_max_steps = 50  # type: ignore[attr-defined]  # Tables 6-7
blocks.default_alpha = 0.2  # type: ignore[attr-defined]  # the paper's block-stacking α
# the DQN settings rfrl train uses on these envs unless --learner-options says otherwise
maze_4x4.default_learner_options = {"dqn": {"preset": "maze"}}  # type: ignore[attr-defined]
maze_11x11.default_learner_options = {"dqn": {"preset": "maze"}}  # type: ignore[attr-defined]
blocks.default_learner_options = {"dqn": {"preset": "blocks"}}  # type: ignore[attr-defined]
