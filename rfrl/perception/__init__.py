"""Failure prediction from prior knowledge (paper section 3.2, Eq. 6-7): a few-shot relation network.

- :mod:`~rfrl.perception.shapes`, :mod:`~rfrl.perception.render`, :mod:`~rfrl.perception.dataset`:
  procedurally built object categories rendered with PyBullet from four sides, cached splits,
  episodes; :mod:`~rfrl.perception.image_folder`: a local miniImageNet-style folder.
- :class:`RelationNetwork` and :func:`relation_loss`; checkpoints (:func:`load_checkpoint`).
- :class:`RelationPredictor`: four directional images of a state -> predicted unsafe actions,
  usable as :class:`~rfrl.transforms.FailurePrevention`'s ``predictor``.
- :mod:`~rfrl.perception.known_maze`: the known mazes of Table 4 and :func:`predictor_for`;
  :mod:`~rfrl.perception.table4`: the Table 4 runs.

PyBullet is imported only when something is rendered.
"""

from __future__ import annotations

from rfrl.perception.checkpoint import (
    DEFAULT_CHECKPOINT,
    load_checkpoint,
    save_checkpoint,
)
from rfrl.perception.dataset import FewShotSplit, generate, load_split, sample_episode
from rfrl.perception.image_folder import load_image_folder
from rfrl.perception.known_maze import KnownMaze, KnownMazePredictor, predictor_for
from rfrl.perception.predictor import RelationPredictor
from rfrl.perception.relation_net import RelationNetwork, relation_loss

__all__ = [
    "DEFAULT_CHECKPOINT",
    "FewShotSplit",
    "KnownMaze",
    "KnownMazePredictor",
    "RelationNetwork",
    "RelationPredictor",
    "generate",
    "load_checkpoint",
    "load_image_folder",
    "load_split",
    "predictor_for",
    "relation_loss",
    "sample_episode",
    "save_checkpoint",
]
