"""Spec pieces every rfrl env shares."""

from __future__ import annotations

import torch
from torchrl.data import Categorical, Composite, Unbounded

__all__ = ["done_spec", "reward_spec"]


def reward_spec(batch: int) -> Unbounded:
    """A float reward ``[B, 1]``."""
    return Unbounded(shape=(batch, 1), dtype=torch.float32)


def done_spec(batch: int) -> Composite:
    """``done``, ``terminated`` and ``truncated`` booleans ``[B, 1]``."""
    flag = Categorical(2, shape=(batch, 1), dtype=torch.bool)
    return Composite(done=flag, terminated=flag.clone(), truncated=flag.clone(), shape=(batch,))
