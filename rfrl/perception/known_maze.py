"""The "known maze" of Table 4: obstacle cells hold objects of the five test categories.

The query set of the paper's Fig. 8 is 10 objects, two of each test category (test-split
instances 0 and 1, never in the support set). maze-4x4 holds 4 of them, chosen at random;
a larger maze holds each of the 10 at least once and at most ``ceil(obstacles / 10)`` times
(maze-11x11: 43 obstacles, each object 1 to 5 times, i.e. fewer than five duplicates).
The maze is built as one PyBullet scene (a floor under every cell, the objects at the obstacle
cells, each turned at random). The view in direction ``a`` from cell ``s`` is the camera of
:mod:`rfrl.perception.render` looking at the neighbouring cell: its object if it is an
obstacle, empty floor otherwise, and nothing (the void past the maze's edge; no floor is in
range) when the move leaves the grid. The maze is static, so the four views of every cell
are rendered once and scored in one batched inference; the predictor is then a table lookup.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDictBase

from rfrl.envs.maze_layout import MazeLayout
from rfrl.perception.dataset import instance
from rfrl.perception.predictor import RelationPredictor
from rfrl.perception.render import Scene
from rfrl.perception.shapes import TEST_CATEGORIES

__all__ = ["MAZE_OBJECTS", "KnownMaze", "KnownMazePredictor", "maze_metrics", "predictor_for", "unsafe_metrics"]

#: the 10 objects of the query set: ``(category index, test-split instance)``
MAZE_OBJECTS: tuple[tuple[int, int], ...] = tuple((c, i) for c in range(len(TEST_CATEGORIES)) for i in (0, 1))


def _assign(num_obstacles: int, rng: np.random.Generator) -> np.ndarray:
    n = len(MAZE_OBJECTS)
    if num_obstacles <= n:
        return rng.choice(n, num_obstacles, replace=False)
    copies = -(-num_obstacles // n)  # at most `copies` of each (5 for 43 obstacles)
    extra = rng.choice(np.repeat(np.arange(n), copies - 1), num_obstacles - n, replace=False)
    return rng.permutation(np.concatenate([np.arange(n), extra]))


@dataclass
class KnownMaze:
    """A maze layout furnished with the query-set objects, and its rendered views.

    Attributes:
        layout: the :class:`~rfrl.envs.maze_layout.MazeLayout`.
        objects: ``[num_cells]`` index into :data:`MAZE_OBJECTS` (``-1`` on free cells).
        views: ``[num_cells, 4, H, W, 3]`` uint8, the views from every cell looking N, S, E, W
            (zeros from obstacle cells, where the robot never stands).
    """

    layout: MazeLayout
    objects: np.ndarray
    views: np.ndarray

    @classmethod
    def build(cls, layout: MazeLayout | str, *, image_size: int, seed: int = 0) -> KnownMaze:
        """Furnishes ``layout`` (seeded choice of objects and turns) and renders its views."""
        layout = MazeLayout.from_name(layout) if isinstance(layout, str) else layout
        rng = np.random.default_rng([seed, 4])
        obstacle_cells = [s for s in range(layout.num_cells) if layout.is_obstacle(s)]
        objects = np.full(layout.num_cells, -1, dtype=np.int64)
        objects[obstacle_cells] = _assign(len(obstacle_cells), rng)
        views = np.zeros((layout.num_cells, 4, image_size, image_size, 3), dtype=np.uint8)
        with Scene(image_size) as scene:
            scene.add_floor((-0.5, -(layout.height - 0.5)), (layout.width - 0.5, 0.5))
            for s in obstacle_cells:
                parts, _, yaw, _ = instance("test", *MAZE_OBJECTS[objects[s]])
                r, c = divmod(s, layout.width)
                scene.add_object(parts, (float(c), float(-r)), yaw + float(rng.uniform(0, 2 * np.pi)))
            for s in range(layout.num_cells):
                if layout.is_obstacle(s):
                    continue
                r, c = divmod(s, layout.width)
                for a, (dr, dc) in enumerate(((-1, 0), (1, 0), (0, 1), (0, -1))):
                    views[s, a] = scene.view((float(c + dc), float(-(r + dr))), a)
        return cls(layout, objects, views)

    def truth(self) -> torch.Tensor:
        """``[num_cells, 4]`` bool: the moves that hit an obstacle (the failures)."""
        return self.layout.transition_tables()[1]

    def unsafe_table(self, predictor: RelationPredictor) -> torch.Tensor:
        """``[num_cells, 4]`` bool: the predictor's unsafe actions (one batched inference; none
        from obstacle cells)."""
        free = torch.tensor([not self.layout.is_obstacle(s) for s in range(self.layout.num_cells)])
        table = torch.zeros(self.layout.num_cells, 4, dtype=torch.bool)
        table[free] = predictor.unsafe(self.views[free.numpy()])
        return table


def unsafe_metrics(predicted: torch.Tensor, truth: torch.Tensor, free: torch.Tensor) -> dict[str, float]:
    """Precision and recall of predicted unsafe actions over the free cells' ``(s, a)`` pairs."""
    p, t = predicted[free], truth[free]
    tp, fp, fn = int((p & t).sum()), int((p & ~t).sum()), int((~p & t).sum())
    return {"precision": tp / (tp + fp) if tp + fp else 1.0, "recall": tp / (tp + fn) if tp + fn else 1.0,
            "true_positives": tp, "false_positives": fp, "false_negatives": fn}


class KnownMazePredictor:
    """FailurePrevention's predictor for a known maze: a lookup in a precomputed ``[S, 4]`` table.

    Args:
        table: ``[num_cells, 4]`` bool, the predicted unsafe actions of every cell.

    Keyword Args:
        batch_size: the number of runs ``B`` the predictor serves (checked on every call;
            ``None`` accepts any).

    Example:
        >>> table = torch.tensor([[False, True, False, False], [True, False, False, False]])
        >>> predictor = KnownMazePredictor(table, batch_size=3)
        >>> predictor(torch.tensor([0, 1, 0]), None).tolist()
        [[False, True, False, False], [True, False, False, False], [False, True, False, False]]
    """

    def __init__(self, table: torch.Tensor, *, batch_size: int | None = None) -> None:
        if table.dtype != torch.bool or table.dim() != 2:
            raise ValueError(f"table must be [num_cells, A] bool, got {table.dtype} {tuple(table.shape)}")
        self.table = table
        self.batch_size = batch_size

    def __call__(self, states: torch.Tensor, tensordict: TensorDictBase | None) -> torch.Tensor:
        states = states.reshape(-1)
        if self.batch_size is not None and states.shape[0] != self.batch_size:
            raise ValueError(f"KnownMazePredictor serves {self.batch_size} runs, got {states.shape[0]} states")
        if len(states) and (int(states.min()) < 0 or int(states.max()) >= self.table.shape[0]):
            raise ValueError(f"states must lie in 0..{self.table.shape[0] - 1}")
        return self.table[states]

    def __repr__(self) -> str:
        return f"{type(self).__name__}(cells={self.table.shape[0]}, unsafe={int(self.table.sum())})"


@lru_cache(maxsize=8)
def _table(layout_name: str, checkpoint: str | None, seed: int) -> tuple[torch.Tensor, dict[str, float]]:
    predictor = RelationPredictor.from_checkpoint(checkpoint)
    maze = KnownMaze.build(layout_name, image_size=predictor.image_size, seed=seed)
    table = maze.unsafe_table(predictor)
    free = ~maze.layout.obstacle_mask()
    return table, unsafe_metrics(table, maze.truth(), free)


def predictor_for(layout_name: str, batch_size: int | None = None, *, checkpoint: str | Path | None = None, seed: int = 0) -> KnownMazePredictor:
    """The known-maze predictor of a layout (``maze-4x4``, ``maze-11x11`` or a layout file),
    with the shipped checkpoint unless ``checkpoint`` is given; built once per process."""
    table, _ = _table(layout_name, None if checkpoint is None else str(checkpoint), seed)
    return KnownMazePredictor(table, batch_size=batch_size)


def maze_metrics(layout_name: str, *, checkpoint: str | Path | None = None, seed: int = 0) -> dict[str, float]:
    """Precision and recall of :func:`predictor_for`'s unsafe actions on a layout."""
    return dict(_table(layout_name, None if checkpoint is None else str(checkpoint), seed)[1])
