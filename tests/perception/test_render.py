from __future__ import annotations

import numpy as np
import pytest

from rfrl.perception.render import Scene
from rfrl.perception.shapes import Part

BOX = [Part("box", (0.5, 0.5, 0.5), (0.0, 0.0, 0.25), rgb=(0.9, 0.1, 0.1))]


def test_an_object_shows_in_the_cell_looked_at_and_only_there():
    with Scene(24) as scene:
        scene.add_floor((-3.5, -3.5), (3.5, 3.5))
        empty = scene.views((0.0, 0.0))
        ids = scene.add_object(BOX, (0.0, 0.0))
        seen = scene.views((0.0, 0.0))
        assert seen.shape == (4, 24, 24, 3) and seen.dtype == np.uint8
        assert all((seen[d] != empty[d]).any() for d in range(4))
        for body in ids:
            scene.p.removeBody(body, physicsClientId=scene.client)
        scene._bodies.clear()
        # the same object two cells beyond, one cell beside: out of range (far plane, field of view)
        scene.add_object(BOX, (0.0, 2.0))
        scene.add_object(BOX, (1.0, 0.0))
        assert (scene.view((0.0, 0.0), 0) == empty[0]).all()


def test_views_of_nothing_are_uniform_background():
    with Scene(16) as scene:
        img = scene.view((0.0, 0.0), 2)
    assert (img == img[0, 0]).all()


def test_bad_arguments_are_clear_errors():
    with pytest.raises(ValueError, match="image_size"):
        Scene(4)
    with Scene(16) as scene:
        with pytest.raises(ValueError, match="direction"):
            scene.view((0.0, 0.0), 4)
        with pytest.raises(ValueError, match="part kind"):
            scene.add_object([Part("cone", (0.1, 0.1, 0.1), (0, 0, 0))], (0.0, 0.0))
