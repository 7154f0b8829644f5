from __future__ import annotations

import numpy as np
import pytest

from rfrl.perception.dataset import (
    FewShotSplit,
    generate,
    load_split,
    render_split,
    sample_episode,
    split_path,
    to_float,
)
from rfrl.perception.shapes import TEST_CATEGORIES, TRAIN_CATEGORIES


def test_splits_hold_their_categories_views_and_negatives(tiny_train, tiny_test):
    assert tiny_train.names == tuple(TRAIN_CATEGORIES)
    assert tiny_test.names == tuple(TEST_CATEGORIES)
    assert tiny_test.images.shape == (5, 8, 4, 24, 24, 3)
    assert tiny_test.negatives.shape == (16, 24, 24, 3)
    # the four views of an instance differ (it is seen from four sides)
    views = tiny_test.images[0, 0]
    assert len({v.tobytes() for v in views}) == 4


def test_rendering_is_deterministic_per_instance(tiny_test):
    again = render_split("test", instances=3, negatives=2, image_size=24, seed=5)
    np.testing.assert_array_equal(again.images, tiny_test.images[:, :3])
    other = render_split("test", instances=3, negatives=2, image_size=24, seed=6)
    assert not np.array_equal(other.images, again.images)


def test_generate_caches_npz_and_regenerates_on_other_sizes(tmp_path):
    sizes = {"test": (2, 3)}
    paths = generate(tmp_path, image_size=24, sizes=sizes)
    assert paths["test"] == split_path(tmp_path, "test", 24) and paths["test"].suffix == ".npz"
    stamp = paths["test"].stat().st_mtime_ns
    generate(tmp_path, image_size=24, sizes=sizes)
    assert paths["test"].stat().st_mtime_ns == stamp  # cached
    generate(tmp_path, image_size=24, sizes={"test": (3, 3)})
    loaded = load_split("test", cache_dir=tmp_path, image_size=24)
    assert loaded.images.shape[1] == 3


def test_save_load_round_trip_and_errors(tmp_path, tiny_test):
    path = tiny_test.save(tmp_path / "t.npz")
    back = FewShotSplit.load(path)
    assert back.names == tiny_test.names
    np.testing.assert_array_equal(back.images, tiny_test.images)
    with pytest.raises(FileNotFoundError, match="rfrl perception generate"):
        FewShotSplit.load(tmp_path / "missing.npz")
    with pytest.raises(ValueError, match="uint8"):
        FewShotSplit(("a",), np.zeros((1, 2, 4, 8, 8, 3), dtype=np.float32), np.zeros((0, 8, 8, 3), dtype=np.uint8))
    with pytest.raises(ValueError, match="unknown split"):
        render_split("holdout", instances=1, negatives=0, image_size=16)


def test_episodes_draw_support_and_queries_from_different_instances(tiny_test):
    rng = np.random.default_rng(0)
    support, query, labels, classes = sample_episode(tiny_test, rng, n_way=5, k_shot=3, n_query=4, n_negative=6)
    assert support.shape == (5, 3, 3, 24, 24)
    assert query.shape == (26, 3, 24, 24)
    assert labels.tolist() == [c for c in range(5) for _ in range(4)] + [-1] * 6
    assert sorted(classes.tolist()) == [0, 1, 2, 3, 4]
    assert float(support.min()) >= -0.5 and float(support.max()) <= 0.5
    # no query image equals a support image of its class
    for c in range(5):
        sup = {s.numpy().tobytes() for s in support[c]}
        assert not any(q.numpy().tobytes() in sup for q in query[labels == c])
    with pytest.raises(ValueError, match="instances"):
        sample_episode(tiny_test, rng, k_shot=5, n_query=5)
    with pytest.raises(ValueError, match="categories"):
        sample_episode(tiny_test, rng, n_way=6, k_shot=1, n_query=1)


def test_to_float_checks_its_input():
    assert to_float(np.zeros((2, 8, 8, 3), dtype=np.uint8)).shape == (2, 3, 8, 8)
    with pytest.raises(ValueError, match="uint8"):
        to_float(np.zeros((2, 8, 8, 3), dtype=np.float32))
