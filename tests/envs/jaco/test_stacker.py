"""One run's robot: the rules' outcomes emerge from the physics, in fast and full mode."""

from __future__ import annotations

import numpy as np
import pytest

from rfrl.envs.block_rules import STACKS, falls, stack_name
from rfrl.envs.jaco.stacker import BlockStacker
from rfrl.envs.jaco.timing import PICK_AND_PLACE_STEPS

STANDING = [s for s in STACKS if not any(falls(s[:n]) for n in range(1, len(s) + 1))]
MOVES = [(s, b) for s in STANDING for b in range(4) if b not in s]


@pytest.fixture(scope="module")
def fast():
    robot = BlockStacker(mode="fast")
    yield robot
    robot.close()


@pytest.mark.parametrize(("stack", "block"), MOVES, ids=[f"{stack_name(s)}+{'ABCD'[b]}" for s, b in MOVES])
def test_fast_mode_outcome_is_read_from_the_poses(fast, stack, block):
    fast.restore(stack)
    out = fast.place(block)
    new = (*stack, block)
    assert out.failure == falls(new)
    if out.failure:
        assert block not in out.reading.stack  # the pushed block is down
        assert out.reading.tilt_deg[block] > 10 or out.reading.offset[block] > fast.layout.block_size / 2
        assert out.stack == stack and fast.world.read().stack == stack  # put back as it was
    else:
        assert out.stack == out.reading.stack == new


def test_a_rule_breaking_stack_falls_onto_the_table():
    robot = BlockStacker(mode="fast")
    try:
        robot.place("A")
        robot.world.set_block("D", robot.layout.target, 1, gap=0.0005)
        robot.world.step(robot._settle)
        robot._topple(3)
        robot.world.step(round(1.0 / robot.world.time_step))  # let it come to rest
        pose = robot.world.block_poses()[3]
        assert pose[2] < robot.layout.block_size  # D lies on the table...
        assert np.hypot(*(pose[:2] - robot.layout.target)) > robot.layout.block_size  # ...beside A
        assert robot.world.read().stack == (0,)
    finally:
        robot.close()


def test_fast_restore_is_exact(fast):
    fast.restore("AC")
    poses = fast.block_poses()
    fast.place("B")
    fast.restore("")
    fast.restore("AC")
    assert np.array_equal(fast.block_poses(), poses)


def test_bad_actions_and_targets_are_clear_errors(fast):
    fast.restore("A")
    with pytest.raises(ValueError, match="already placed"):
        fast.place("A")
    with pytest.raises(ValueError, match="unknown block"):
        fast.place("Z")
    with pytest.raises(ValueError, match="ACD falls over"):
        fast.restore("ACD")
    with pytest.raises(ValueError, match="appears twice"):
        fast.restore("AA")
    with pytest.raises(ValueError, match="mode must be"):
        BlockStacker(mode="teleport")


def test_full_mode_failure_keeps_the_stack_before_it():
    robot = BlockStacker(mode="full")
    try:
        assert robot.place("A").stack == (0,)
        out = robot.place("D")  # D directly on A falls while the arm returns
        assert out.failure and out.stack == (0,)
        assert out.reading.tilt_deg[3] > 45  # it really fell over
        assert robot.world.read().stack == (0,)
        assert robot.place("B").stack == (0, 1)  # and the arm goes on from A
    finally:
        robot.close()


def test_full_mode_restore_moves_the_arm():
    robot = BlockStacker(mode="full")
    try:
        robot.restore("AC")
        steps = robot.world.steps
        robot.restore("AB")  # unstack C, then stack B
        assert robot.world.read().stack == (0, 1)
        assert robot.world.steps - steps == 2 * PICK_AND_PLACE_STEPS
        robot.reset()
        poses = robot.block_poses()
        assert robot.world.read().stack == ()
        assert np.abs(poses[:, :2] - np.array(robot.layout.starts)).max() < 0.01
    finally:
        robot.close()
