from __future__ import annotations

import numpy as np
import pytest
import torch
from torchrl.envs import TransformedEnv

from rfrl.danger_set import DangerSet
from rfrl.envs import MazeEnv
from rfrl.envs.maze_layout import MazeLayout
from rfrl.perception.known_maze import (
    MAZE_OBJECTS,
    KnownMaze,
    KnownMazePredictor,
    maze_metrics,
    predictor_for,
    unsafe_metrics,
)
from rfrl.registry import PERCEPTION_GROUP, load
from rfrl.transforms import FailurePrevention


@pytest.fixture(scope="module")
def maze4():
    return KnownMaze.build("maze-4x4", image_size=24)


def test_objects_follow_the_paper(maze4):
    placed = maze4.objects[maze4.objects >= 0]
    assert len(placed) == 4 and len(set(placed.tolist())) == 4  # 4 of the 10, no repeats
    assert ((maze4.objects >= 0) == maze4.layout.obstacle_mask().numpy()).all()
    layout = MazeLayout.from_name("maze-11x11")
    from rfrl.perception.known_maze import _assign

    counts = np.bincount(_assign(layout.num_obstacles, np.random.default_rng([0, 4])), minlength=len(MAZE_OBJECTS))
    assert counts.sum() == 43 and counts.min() >= 1 and counts.max() <= 5  # every object, < 5 duplicates


def test_views_show_the_neighbouring_cell(maze4):
    v = maze4.views
    assert v.shape == (16, 4, 24, 24, 3)
    assert not v[5].any()  # an obstacle cell: the robot never stands there
    edge = v[0, 0]  # north of the start: past the maze's edge, nothing in range
    assert (edge == edge[0, 0]).all()
    floor_view, object_view = v[0, 1], v[1, 1]  # south of cell 0 is floor, south of cell 1 is an obstacle
    assert not (floor_view == edge).all()
    assert (object_view != floor_view).any()


def test_unsafe_metrics_count_pairs():
    truth = torch.tensor([[True, False], [False, True]])
    pred = torch.tensor([[True, True], [False, False]])
    m = unsafe_metrics(pred, truth, torch.tensor([True, True]))
    assert (m["precision"], m["recall"]) == (0.5, 0.5)


def test_lookup_predictor_checks_its_input():
    p = KnownMazePredictor(torch.zeros(16, 4, dtype=torch.bool), batch_size=2)
    with pytest.raises(ValueError, match="serves 2 runs"):
        p(torch.tensor([0, 1, 2]), None)
    with pytest.raises(ValueError, match="0..15"):
        p(torch.tensor([0, 16]), None)
    with pytest.raises(ValueError, match="bool"):
        KnownMazePredictor(torch.zeros(16, 4))


def test_the_plugin_feeds_failure_prevention():
    factory = load(PERCEPTION_GROUP, "known-maze")
    predictor = factory("maze-4x4", 2)
    m = maze_metrics("maze-4x4")
    assert m["precision"] >= 0.5 and m["recall"] >= 0.5
    env = MazeEnv("maze-4x4", batch_size=2)
    ds = DangerSet(batch_size=2, num_states=16, num_actions=4)
    env = TransformedEnv(env, FailurePrevention(ds, predictor=predictor))
    td = env.reset()
    td["action"] = torch.tensor([2, 1])  # east to cell 1, south to cell 4
    td = env.step(td)["next"]
    table = predictor_for("maze-4x4").table
    for b, cell in enumerate((1, 4)):
        assert torch.equal(ds.lookup(torch.tensor([cell, cell]))[b], table[cell])
        assert not (td["action_mask"][b] & table[cell]).any()  # predicted unsafe actions are masked
