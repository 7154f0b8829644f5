"""The ``jaco-blocks`` env plugin (registered in ``pyproject.toml`` under ``rfrl.envs``).

Importing this module needs PyBullet (the ``sim`` extra): without it the import fails with an
``ImportError`` that says ``pip install rfrl[sim]``.
"""

from __future__ import annotations

from typing import Any

from rfrl.envs.jaco.env import JacoBlocksEnv

__all__ = ["jaco_blocks"]


def jaco_blocks(**kwargs: Any) -> JacoBlocksEnv:
    """The paper's block stacking on a simulated JACO2 arm (fast mode unless ``mode="full"``)."""
    return JacoBlocksEnv(**kwargs)


jaco_blocks.default_max_steps = 50  # type: ignore[attr-defined]  # Table 6's episode limit
jaco_blocks.default_alpha = 0.2  # type: ignore[attr-defined]  # the paper's α for block stacking
jaco_blocks.default_learner_options = {"dqn": {"preset": "jaco"}}  # type: ignore[attr-defined]  # poses in
