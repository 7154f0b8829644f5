from __future__ import annotations

import numpy as np
import pytest

from rfrl.perception.shapes import (
    CATEGORIES,
    MAX_HEIGHT,
    MAX_RADIUS,
    TEST_CATEGORIES,
    TRAIN_CATEGORIES,
    Part,
    _bounds,
    make_instance,
)


def test_the_paper_test_categories_and_at_least_30_disjoint_training_ones():
    assert list(TEST_CATEGORIES) == ["chair", "kettle", "carton", "basin", "basket"]
    assert len(TRAIN_CATEGORIES) >= 30
    assert not set(TRAIN_CATEGORIES) & set(TEST_CATEGORIES)


@pytest.mark.parametrize("name", sorted(CATEGORIES))
def test_every_instance_fits_a_cell_and_stands_on_the_floor(name):
    rng = np.random.default_rng(3)
    for _ in range(3):
        parts = make_instance(CATEGORIES[name], rng)
        radius, low, high = _bounds(parts)
        assert radius <= MAX_RADIUS + 1e-9
        assert high - low <= MAX_HEIGHT + 1e-9
        assert abs(low) < 1e-9
        assert all(p.kind in ("box", "cylinder", "sphere") for p in parts)


def test_instances_are_random_but_seeded():
    a = make_instance(CATEGORIES["chair"], np.random.default_rng(1))
    b = make_instance(CATEGORIES["chair"], np.random.default_rng(1))
    c = make_instance(CATEGORIES["chair"], np.random.default_rng(2))
    assert a == b
    assert a != c


def test_part_half_extents():
    assert Part("cylinder", (0.1, 0.4, 0.0), (0, 0, 0)).half_extents().tolist() == [0.1, 0.1, 0.2]
