"""Learners that drive the RFRL pipeline."""

from rfrl.learners.dqn import DQN
from rfrl.learners.tabular_q import TabularQ

__all__ = ["DQN", "TabularQ"]
