"""Pick-and-place motions: joint speeds within the documented limits, a fixed duration."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from rfrl.envs.jaco.layout import BlockLayout
from rfrl.envs.jaco.planner import Segment, Spot, planner_for
from rfrl.envs.jaco.stacker import TIME_STEPS
from rfrl.envs.jaco.timing import PICK_AND_PLACE_STEPS
from rfrl.envs.jaco.world import JacoWorld

DEFAULT_TIME_STEP = TIME_STEPS["full"]

LAYOUT = BlockLayout()


@pytest.fixture(scope="module")
def planner():
    return planner_for(LAYOUT, DEFAULT_TIME_STEP)


def _moves():
    for i, xy in enumerate(LAYOUT.starts):
        for level in range(4):
            yield f"{'ABCD'[i]}-on-{level}", Spot(xy, 0), Spot(LAYOUT.target, level)
            yield f"{'ABCD'[i]}-off-{level}", Spot(LAYOUT.target, level), Spot(xy, 0)


@pytest.mark.parametrize(("name", "source", "dest"), list(_moves()), ids=[m[0] for m in _moves()])
def test_motion_within_velocity_limits_and_fixed_length(planner, name, source, dest):
    plan = planner.pick_and_place(source, dest)
    assert sum(seg.steps for seg in plan) == PICK_AND_PLACE_STEPS
    limits = np.array(planner._arm.velocity)
    for seg in plan:
        q = np.array([seg.at(k)[0] for k in range(seg.steps + 1)])
        speed = np.abs(np.diff(q, axis=0)).max(axis=0) / DEFAULT_TIME_STEP
        assert np.all(speed <= limits * 1.001), f"{seg.name} exceeds the joint velocities: {speed} > {limits}"
        fingers = np.array([seg.at(k)[1] for k in range(seg.steps + 1)])
        assert np.abs(np.diff(fingers)).max() / DEFAULT_TIME_STEP <= planner._arm.finger_velocity * 1.001
    # segments join up: each starts where the previous ended
    for a, b in itertools.pairwise(plan):
        assert np.allclose(a.at(a.steps)[0], b.at(0)[0], atol=1e-4)
    assert plan[0].at(0)[0] == pytest.approx(planner.ready_q)
    assert plan[-1].at(plan[-1].steps)[0] == pytest.approx(planner.ready_q, abs=1e-4)


def test_segment_profile_starts_and_ends_at_rest():
    path = np.array([[0.0] * 6, [1.0] * 6])
    seg = Segment("move", path, (0.2, 1.2), 100)
    q0, f0 = seg.at(0)
    q1, f1 = seg.at(100)
    assert np.allclose(q0, 0) and np.allclose(q1, 1) and (f0, f1) == pytest.approx((0.2, 1.2))
    first, middle = seg.at(1)[0][0] - q0[0], seg.at(51)[0][0] - seg.at(50)[0][0]
    assert first < middle / 10  # accelerates from rest


def test_unreachable_layout_is_a_clear_error():
    far = BlockLayout(starts=((0.40, -0.20), (0.45, -0.10), (0.40, 0.20), (1.40, 0.0)))
    with pytest.raises(ValueError, match="out of the arm's reach"):
        planner_for(far, DEFAULT_TIME_STEP)
    with pytest.raises(ValueError, match="out of the arm's reach"):
        JacoWorld(far)
