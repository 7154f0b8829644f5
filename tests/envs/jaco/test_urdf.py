"""The project's JACO2 URDF: regenerated text, joints and limits as loaded by PyBullet, FK."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from rfrl.envs.jaco._pybullet import pybullet as p
from rfrl.envs.jaco.urdf import (
    ARM_JOINTS,
    FINGER_JOINTS,
    FINGER_TIP_JOINTS,
    HOME_POSE,
    LINKS,
    TOOL_LINK,
    URDF_PATH,
    build_urdf,
)


@pytest.fixture(scope="module")
def robot():
    client = p.connect(p.DIRECT)
    body = p.loadURDF(str(URDF_PATH), useFixedBase=True, physicsClientId=client)
    joints = {}
    for j in range(p.getNumJoints(body, physicsClientId=client)):
        info = p.getJointInfo(body, j, physicsClientId=client)
        joints[info[1].decode()] = (j, info)
    yield client, body, joints
    p.disconnect(client)


def test_shipped_file_is_the_generated_one():
    assert URDF_PATH.read_text() == build_urdf()
    assert build_urdf() == build_urdf()
    ET.fromstring(build_urdf())  # well-formed XML


def test_six_arm_joints_and_three_fingers_with_tips(robot):
    _, _, joints = robot
    revolute = {n for n, (_, info) in joints.items() if info[2] == p.JOINT_REVOLUTE}
    assert set(ARM_JOINTS) | set(FINGER_JOINTS) | set(FINGER_TIP_JOINTS) == revolute
    assert len(ARM_JOINTS) == 6 and len(FINGER_JOINTS) == 3 and len(FINGER_TIP_JOINTS) == 3
    for tip, finger in zip(FINGER_TIP_JOINTS, FINGER_JOINTS):
        parent_link = joints[tip][1][16]
        assert parent_link == joints[finger][0], "the distal joint hangs on its proximal link"


@pytest.mark.parametrize(
    ("index", "lower_deg", "upper_deg", "effort", "velocity_deg"),
    [(1, None, None, 40, 36), (2, 47, 313, 80, 36), (3, 19, 341, 40, 36),
     (4, None, None, 20, 48), (5, None, None, 20, 48), (6, None, None, 20, 48)],
)
def test_arm_limits_as_documented(robot, index, lower_deg, upper_deg, effort, velocity_deg):
    _, _, joints = robot
    _, info = joints[ARM_JOINTS[index - 1]]
    lower, upper = info[8], info[9]
    if lower_deg is None:  # continuous: PyBullet reports lower > upper (no limit)
        assert lower > upper
    else:
        assert math.degrees(lower) == pytest.approx(lower_deg, abs=1e-3)
        assert math.degrees(upper) == pytest.approx(upper_deg, abs=1e-3)
    assert info[10] == pytest.approx(effort)
    assert math.degrees(info[11]) == pytest.approx(velocity_deg, abs=1e-3)
    assert tuple(info[13]) == (0.0, 0.0, 1.0)


def test_finger_limits_as_documented(robot):
    _, _, joints = robot
    for name, upper in [*((n, 1.51) for n in FINGER_JOINTS), *((n, 2.0) for n in FINGER_TIP_JOINTS)]:
        info = joints[name][1]
        assert (info[8], info[9]) == pytest.approx((0.0, upper))
        assert (info[10], info[11]) == pytest.approx((2.0, 1.0))


def test_masses_and_centres_of_mass(robot):
    client, body, joints = robot
    total = p.getDynamicsInfo(body, -1, physicsClientId=client)[0]
    for j in range(p.getNumJoints(body, physicsClientId=client)):
        total += p.getDynamicsInfo(body, j, physicsClientId=client)[0]
    assert total == pytest.approx(sum(link.mass for link in LINKS[1:]))  # the fixed root reports 0
    assert 4.6 < total < 5.0  # "total about 4.8 kg"
    arm_link = joints[ARM_JOINTS[1]][0]  # joint 2's child: the arm, extending along -y
    com = p.getDynamicsInfo(body, arm_link, physicsClientId=client)[3]
    assert com == pytest.approx((0.0, -0.2065, -0.01), abs=1e-6)


def test_forward_kinematics_at_home_pose(robot):
    client, body, joints = robot
    for name, q in zip(ARM_JOINTS, HOME_POSE):
        p.resetJointState(body, joints[name][0], q, physicsClientId=client)
    tool = next(j for j, info in joints.values() if info[12].decode() == TOOL_LINK)
    pos = p.getLinkState(body, tool, computeForwardKinematics=True, physicsClientId=client)[4]
    assert np.linalg.norm(np.subtract(pos, (0.213, -0.257, 0.507))) < 0.01
