"""The arm in a PyBullet client: inverse kinematics reaches the task's poses, or says it cannot."""

from __future__ import annotations

import numpy as np
import pytest

from rfrl.envs.jaco._pybullet import pybullet as p
from rfrl.envs.jaco.arm import IK_TOLERANCE, JacoArm, top_down
from rfrl.envs.jaco.layout import BlockLayout
from rfrl.envs.jaco.urdf import HOME_POSE

LAYOUT = BlockLayout()


@pytest.fixture(scope="module")
def arm():
    client = p.connect(p.DIRECT)
    yield JacoArm(client)
    p.disconnect(client)


def _poses():
    """Every pick and place pose of the default layout: grasp and hover, each level."""
    spots = [(xy, 0) for xy in LAYOUT.starts] + [(LAYOUT.target, k) for k in range(4)]
    for xy, level in spots:
        z = LAYOUT.level_height(level) + LAYOUT.grasp_offset
        for lift in (0.0, LAYOUT.hover):
            yield (xy[0], xy[1], z + lift), LAYOUT.yaw(xy)


@pytest.mark.parametrize(("point", "yaw"), list(_poses()))
def test_ik_reaches_every_pick_and_place_pose(arm, point, yaw):
    q = arm.solve_ik(point, top_down(yaw), HOME_POSE)
    arm.reset(q)
    pos, quat = arm.tool_pose()
    assert np.linalg.norm(pos - point) < IK_TOLERANCE
    rot = np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)
    assert rot[:, 2] @ (0, 0, -1) > np.cos(np.radians(3))  # the tool points down
    revolute = ~arm.continuous
    assert np.all(q[revolute] >= np.array(arm.lower)[revolute] - 1e-9)
    assert np.all(q[revolute] <= np.array(arm.upper)[revolute] + 1e-9)


@pytest.mark.parametrize("point", [(1.5, 0.0, 0.1), (0.0, 0.0, 1.5), (0.45, 0.0, -0.6)])
def test_out_of_reach_is_a_clear_error(arm, point):
    with pytest.raises(ValueError, match="out of the arm's reach"):
        arm.solve_ik(point, top_down(0.0), HOME_POSE)


def test_fingers_close_towards_the_hand_axis(arm):
    tips = []
    for angle in (0.2, 1.2):
        arm.reset(HOME_POSE, angle)
        tool, _ = arm.tool_pose()
        axis = np.array(p.getMatrixFromQuaternion(arm.tool_pose()[1])).reshape(3, 3)[:, 2]
        radial = []
        for j in arm.tips:
            pos = np.array(p.getLinkState(arm.body, j, computeForwardKinematics=True, physicsClientId=arm.client)[4])
            d = pos - tool
            radial.append(np.linalg.norm(d - (d @ axis) * axis))
        tips.append(radial)
    assert np.all(np.array(tips[1]) < np.array(tips[0]) - 0.02)
