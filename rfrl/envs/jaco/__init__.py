"""The block-stacking task on a simulated Kinova JACO2 arm (PyBullet; the ``sim`` extra).

- :mod:`~rfrl.envs.jaco.urdf`: the project's own URDF of the arm, from primitive shapes;
- :mod:`~rfrl.envs.jaco.arm`, :mod:`~rfrl.envs.jaco.planner`: the arm in a PyBullet client,
  its inverse kinematics and pick-and-place motions;
- :mod:`~rfrl.envs.jaco.world`, :mod:`~rfrl.envs.jaco.detect`: the table, blocks and target,
  and the stack read from the block poses;
- :mod:`~rfrl.envs.jaco.stacker`: one run's robot in fast or full mode;
- :mod:`~rfrl.envs.jaco.env`: :class:`JacoBlocksEnv`, the batched TorchRL env;
- :mod:`~rfrl.envs.jaco.timing`: simulated seconds of one pick-and-place;
- :mod:`~rfrl.envs.jaco.episode_render`: a stacking episode as a PNG strip or GIF.

Importing this package without PyBullet raises an ``ImportError`` that says
``pip install rfrl[sim]``.
"""

from rfrl.envs.jaco._pybullet import pybullet as _pybullet  # noqa: F401 - the clear ImportError first
from rfrl.envs.jaco.env import JacoBlocksEnv
from rfrl.envs.jaco.layout import BlockLayout
from rfrl.envs.jaco.stacker import BlockStacker
from rfrl.envs.jaco.world import JacoWorld

__all__ = ["BlockLayout", "BlockStacker", "JacoBlocksEnv", "JacoWorld"]
