from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from rfrl.perception.checkpoint import load_checkpoint
from rfrl.perception.dataset import render_split
from rfrl.perception.evaluation import episode_scores, few_shot_accuracy
from rfrl.perception.predictor import RelationPredictor, default_support
from rfrl.perception.shapes import TEST_CATEGORIES


@pytest.fixture(scope="module")
def shipped():
    return RelationPredictor.from_checkpoint()


@pytest.fixture(scope="module")
def fixed_test(shipped):
    """A fixed small set of held-out instances (seed 11: not the shipped support set)."""
    return render_split("test", instances=10, negatives=32, image_size=shipped.image_size, seed=11)


def test_the_shipped_network_beats_chance_by_a_wide_margin(fixed_test):
    net, _ = load_checkpoint()
    scores = episode_scores(net, fixed_test, episodes=20, k_shot=5, n_query=5, seed=0)
    accuracy, _ = few_shot_accuracy(scores)
    assert accuracy > 0.6  # chance is 0.2


def test_empty_floor_is_never_predicted_unsafe(shipped, fixed_test):
    views = fixed_test.negatives.reshape(-1, 4, *fixed_test.negatives.shape[1:])  # 8 states x 4 views
    assert not shipped.unsafe(views).any()


def test_objects_are_mostly_predicted_unsafe(shipped, fixed_test):
    unsafe = shipped.unsafe(fixed_test.images.reshape(-1, 4, *fixed_test.images.shape[3:]))
    assert unsafe.float().mean() > 0.7


def test_default_support_is_five_shots_of_the_test_categories(shipped):
    support = default_support(shipped.image_size)
    assert support.shape == (5, 5, shipped.image_size, shipped.image_size, 3)
    assert shipped.class_names == tuple(TEST_CATEGORIES)


def test_predictor_reads_views_from_the_tensordict(shipped, fixed_test):
    views = torch.from_numpy(fixed_test.images[:, 0])  # one object of each class, four views each
    td = TensorDict({"views": views}, batch_size=[5])
    out = shipped(torch.zeros(5, dtype=torch.int64), td)
    assert out.shape == (5, 4) and out.dtype == torch.bool
    assert torch.equal(out, shipped.unsafe(views))
    with pytest.raises(KeyError, match="views"):
        shipped(torch.zeros(5, dtype=torch.int64), TensorDict({}, batch_size=[5]))


def test_wrong_shapes_are_clear_errors(shipped):
    s = shipped.image_size
    with pytest.raises(ValueError, match=r"\[B, 4, H, W, 3\]"):
        shipped.unsafe(np.zeros((2, 3, s, s, 3), dtype=np.uint8))
    with pytest.raises(ValueError, match=f"uint8 \\[M, {s}, {s}, 3\\]"):
        shipped.scores(np.zeros((2, s + 1, s + 1, 3), dtype=np.uint8))
    with pytest.raises(ValueError, match="support must be"):
        RelationPredictor(shipped.net, np.zeros((5, 1, 8, 8, 3), dtype=np.uint8), 0.5)
    with pytest.raises(FileNotFoundError):
        RelationPredictor.from_checkpoint("/nonexistent/relation_net.pt")
