"""One PyBullet world: standing stacks, exact restores, determinism, camera, lost connections."""

from __future__ import annotations

import time

import numpy as np
import pytest

from rfrl.envs.jaco._pybullet import pybullet as p
from rfrl.envs.jaco.layout import BlockLayout
from rfrl.envs.jaco.world import JacoWorld


@pytest.fixture
def world():
    w = JacoWorld()
    yield w
    w.close()


def _stack(world: JacoWorld, blocks: str) -> None:
    for level, b in enumerate(blocks):
        world.set_block(b, world.layout.target, level, gap=0.0005)
        world.step(8)


def test_starts_with_blocks_at_their_start_positions(world):
    poses = world.block_poses()
    assert np.allclose(poses[:, :2], world.layout.starts, atol=1e-6)
    assert np.allclose(poses[:, 2], world.layout.block_size / 2, atol=1e-3)
    assert world.read().stack == ()


def test_a_stack_stands_for_two_simulated_seconds(world):
    _stack(world, "ABCD")
    before = world.block_poses()
    world.step(round(2.0 / world.time_step))
    after = world.block_poses()
    assert world.read().stack == (0, 1, 2, 3)
    assert np.abs(after[:, :3] - before[:, :3]).max() < 0.002
    assert world.read().tilt_deg.max() < 1.0


def test_restore_is_exact(world):
    _stack(world, "AB")
    state = world.save()
    poses = world.block_poses()
    _stack(world, "")
    world.set_block("C", world.layout.target, 2)
    world.push("B", 5.0)
    world.step(120)
    assert not np.array_equal(world.block_poses(), poses)
    world.restore(state)
    assert np.array_equal(world.block_poses(), poses)
    world.step(60)
    assert world.read().stack == (0, 1)
    world.forget(state)


def test_two_worlds_are_identical(world):
    other = JacoWorld()
    try:
        for w in (world, other):
            _stack(w, "AD")
            for _ in range(24):
                w.push("D", 1.5)
                w.step()
            w.step(200)
        assert np.array_equal(world.block_poses(), other.block_poses())
        assert world.read().stack == (0,)  # D was pushed off A
    finally:
        other.close()


def test_camera_sees_the_scene(world):
    image = world.render(64, 48)
    assert image.shape == (48, 64, 3) and image.dtype == np.uint8
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 10  # not a blank frame


def test_bad_block_names_are_clear_errors(world):
    with pytest.raises(ValueError, match="unknown block 'E'"):
        world.set_block("E", world.layout.target, 0)
    with pytest.raises(ValueError, match="block index"):
        world.push(7, 1.0)


def test_bad_layouts_are_clear_errors():
    with pytest.raises(ValueError, match="one start position per block"):
        BlockLayout(starts=((0.4, 0.2),))
    with pytest.raises(ValueError, match="closer than"):
        BlockLayout(target=(0.364, -0.26))
    with pytest.raises(ValueError, match="time_step"):
        JacoWorld(time_step=0.5)


def test_a_lost_connection_is_a_clear_error(world):
    p.disconnect(world.client)
    start = time.perf_counter()
    for call in (world.step, world.block_poses, world.read, lambda: world.render(32, 24), world.save):
        with pytest.raises(ConnectionError, match="disconnected"):
            call()
    assert time.perf_counter() - start < 5.0
    assert not world.connected


def test_closing_never_disconnects_a_later_world():
    first = JacoWorld()
    first.close()
    second = JacoWorld()  # PyBullet may hand out the same client id again
    try:
        first.close()
        del first
        assert second.connected and second.read().stack == ()
    finally:
        second.close()
