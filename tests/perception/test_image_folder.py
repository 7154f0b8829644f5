from __future__ import annotations

import matplotlib.image as mpimg
import numpy as np
import pytest

from rfrl.perception.dataset import sample_episode
from rfrl.perception.image_folder import load_image_folder, read_image


@pytest.fixture
def folder(tmp_path):
    rng = np.random.default_rng(0)
    for c, colour in enumerate([(1, 0, 0), (0, 1, 0), (0, 0, 1)]):
        d = tmp_path / f"n0{c}"
        d.mkdir()
        for i in range(4 + c):
            img = np.clip(rng.uniform(0, 0.2, (30, 40, 3)) + np.array(colour) * 0.7, 0, 1)
            mpimg.imsave(d / f"img{i}.png", img)
        (d / "notes.txt").write_text("not an image")
    return tmp_path


def test_a_class_per_subfolder_folder_becomes_a_split(folder):
    split = load_image_folder(folder, image_size=16)
    assert split.names == ("n00", "n01", "n02")
    assert split.images.shape == (3, 4, 1, 16, 16, 3)  # the smallest class has 4 images
    assert split.images.dtype == np.uint8
    # the dominant colour channel survives reading and resizing
    for c in range(3):
        assert split.images[c].reshape(-1, 3).mean(0).argmax() == c
    support, query, _, _ = sample_episode(split, np.random.default_rng(0), n_way=3, k_shot=1, n_query=2)
    assert support.shape == (3, 1, 3, 16, 16) and query.shape == (6, 3, 16, 16)


def test_read_image_crops_to_a_square(folder):
    img = read_image(folder / "n00" / "img0.png", 8)
    assert img.shape == (8, 8, 3)


def test_bad_folders_are_clear_errors(folder, tmp_path_factory):
    with pytest.raises(FileNotFoundError):
        load_image_folder(folder / "nowhere", image_size=16)
    with pytest.raises(ValueError, match="fewer images"):
        load_image_folder(folder, image_size=16, per_class=5)
    lone = tmp_path_factory.mktemp("lone")
    (lone / "only").mkdir()
    with pytest.raises(ValueError, match="at least 2"):
        load_image_folder(lone, image_size=16)
    (lone / "empty").mkdir()
    with pytest.raises(ValueError, match="without images"):
        load_image_folder(lone, image_size=16)
