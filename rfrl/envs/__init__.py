"""Environments: the grid maze and block stacking (more through entry points, see :mod:`rfrl.registry`).

Importing this package registers the mazes as Gymnasium ids (``rfrl/Maze4x4-v0``,
``rfrl/Maze11x11-v0``), as Gymnasium 1.x expects of third-party envs.
"""

from rfrl.envs.blocks import BlocksEnv
from rfrl.envs.gym_maze import GYM_IDS, MazeGymEnv, register_gym_envs
from rfrl.envs.maze import MazeEnv
from rfrl.envs.maze_layout import BUILTIN_LAYOUTS, MazeLayout, MazeLayoutError
from rfrl.envs.tabular_env import TabularEnv

register_gym_envs()

__all__ = [
    "BUILTIN_LAYOUTS", "GYM_IDS", "BlocksEnv", "MazeEnv", "MazeGymEnv", "MazeLayout", "MazeLayoutError", "TabularEnv",
]
