"""Reading the stack from poses: level, offset and tilt decide, and a gap ends the stack."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfrl.envs.jaco.detect import TILT_LIMIT_DEG, XY_TOLERANCE, Z_TOLERANCE, read_stack

SIZE, TARGET = 0.05, (0.45, 0.0)


def _poses(levels: dict[int, int]) -> np.ndarray:
    """Upright blocks: ``levels[block] = level`` in the column, the others far away."""
    poses = np.zeros((4, 7))
    poses[:, 6] = 1.0
    for b in range(4):
        level = levels.get(b)
        if level is None:
            poses[b, :3] = (0.1 * b, 0.4, SIZE / 2)
        else:
            poses[b, :3] = (*TARGET, (level + 0.5) * SIZE)
    return poses


def _tilt(poses: np.ndarray, block: int, degrees: float) -> None:
    half = math.radians(degrees) / 2
    poses[block, 3:] = (math.sin(half), 0.0, 0.0, math.cos(half))


def test_reads_the_column_bottom_first():
    assert read_stack(_poses({2: 0, 0: 1, 3: 2}), TARGET, SIZE).stack == (2, 0, 3)
    assert read_stack(_poses({}), TARGET, SIZE).stack == ()


def test_a_gap_ends_the_stack():
    assert read_stack(_poses({0: 0, 1: 2}), TARGET, SIZE).stack == (0,)
    assert read_stack(_poses({1: 1}), TARGET, SIZE).stack == ()


@pytest.mark.parametrize("degrees", [TILT_LIMIT_DEG + 1, 45, 90, 180])
def test_a_tilted_block_is_not_standing(degrees):
    poses = _poses({0: 0, 1: 1, 2: 2})
    _tilt(poses, 1, degrees)
    reading = read_stack(poses, TARGET, SIZE)
    assert reading.stack == (0,)
    assert reading.tilt_deg[1] == pytest.approx(degrees, abs=1e-6)


def test_small_tilt_offset_and_sag_still_stand():
    poses = _poses({0: 0, 1: 1})
    _tilt(poses, 1, TILT_LIMIT_DEG - 1)
    poses[1, 0] += 0.9 * XY_TOLERANCE * SIZE
    poses[0, 2] -= 0.9 * Z_TOLERANCE * SIZE
    assert read_stack(poses, TARGET, SIZE).stack == (0, 1)


def test_off_the_column_or_level_is_not_standing():
    poses = _poses({0: 0, 1: 1})
    poses[1, 1] += 1.1 * XY_TOLERANCE * SIZE
    assert read_stack(poses, TARGET, SIZE).stack == (0,)
    poses = _poses({0: 0, 1: 1})
    poses[1, 2] -= 1.1 * Z_TOLERANCE * SIZE
    assert read_stack(poses, TARGET, SIZE).stack == (0,)


def test_bad_shape_is_a_clear_error():
    with pytest.raises(ValueError, match="poses must be"):
        read_stack(np.zeros((4, 3)), TARGET, SIZE)
