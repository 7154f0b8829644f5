"""PICK_AND_PLACE_SECONDS is what a full-motion pick-and-place takes in the simulation."""

from __future__ import annotations

import pytest

from rfrl.envs.jaco.stacker import BlockStacker
from rfrl.envs.jaco.timing import PICK_AND_PLACE_SECONDS, PICK_AND_PLACE_STEPS


def test_one_pick_and_place_takes_the_documented_simulated_time():
    robot = BlockStacker(mode="full")
    try:
        start_steps, start_seconds = robot.world.steps, robot.world.seconds
        assert robot.place("A").stack == (0,)
        assert robot.world.steps - start_steps == PICK_AND_PLACE_STEPS
        assert robot.world.seconds - start_seconds == pytest.approx(PICK_AND_PLACE_SECONDS)
        assert PICK_AND_PLACE_STEPS * robot.world.time_step == pytest.approx(PICK_AND_PLACE_SECONDS)
    finally:
        robot.close()
