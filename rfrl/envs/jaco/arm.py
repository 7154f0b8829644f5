"""The JACO2 arm inside one PyBullet client: joints, motors, forward and inverse kinematics."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import numpy as np

from rfrl.envs.jaco._pybullet import pybullet as p
from rfrl.envs.jaco.urdf import (
    ARM_JOINTS,
    FINGER_JOINTS,
    FINGER_TIP_JOINTS,
    HOME_POSE,
    TOOL_LINK,
    URDF_PATH,
)

__all__ = ["FINGER_CLOSED", "FINGER_OPEN", "IK_TOLERANCE", "JacoArm", "top_down"]

#: Proximal finger angle of the open hand (rad; 0 is wide open): the fingertips stand 7 cm
#: from the hand's axis, 4 cm clear of a 5 cm block, so closing on it is a short move.
FINGER_OPEN = 0.5
#: Proximal finger angle commanded to close on a block (the fingers stop at the block).
FINGER_CLOSED = 1.2
#: Largest tool-position error (m) an inverse-kinematics solution may leave.
IK_TOLERANCE = 0.01
#: The distal joints follow the proximal ones at this ratio (the hand's underactuated tips).
_TIP_RATIO = 0.5
_ORIENTATION_TOLERANCE = math.radians(3.0)


def top_down(yaw: float = 0.0) -> tuple[float, float, float, float]:
    """The tool orientation (quaternion) that points the fingers straight down, turned by
    ``yaw`` about the vertical."""
    return tuple(p.getQuaternionFromEuler((math.pi, 0.0, yaw)))  # type: ignore[return-value]


class JacoArm:
    """The project's JACO2 URDF loaded into one PyBullet client (fixed base at ``base``).

    Joint angles are Kinova's (rad). Joints 1, 4, 5, 6 are continuous, 2 and 3 revolute with
    their documented limits; the hand has three proximal finger joints and three distal tips
    (the tips follow the proximal joints). Motors use position control with the documented
    efforts; the motion planner keeps joint speeds within the documented velocities.

    Args:
        client: the PyBullet client id.

    Keyword Args:
        base: position of the arm's base.
    """

    def __init__(self, client: int, *, base: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        self.client = client
        self.body = p.loadURDF(str(URDF_PATH), basePosition=list(base), useFixedBase=True,
                               physicsClientId=client)
        index = {}
        self.lower, self.upper, self.effort, self.velocity = [], [], [], []
        for j in range(p.getNumJoints(self.body, physicsClientId=client)):
            info = p.getJointInfo(self.body, j, physicsClientId=client)
            index[info[1].decode()] = j
            index[info[12].decode()] = j  # child link name -> its index
        self.arm = [index[n] for n in ARM_JOINTS]
        self.fingers = [index[n] for n in FINGER_JOINTS]
        self.tips = [index[n] for n in FINGER_TIP_JOINTS]
        self.tool = index[TOOL_LINK]
        self.movable = [j for j in range(p.getNumJoints(self.body, physicsClientId=client))
                        if p.getJointInfo(self.body, j, physicsClientId=client)[2] != p.JOINT_FIXED]
        for j in self.arm:
            info = p.getJointInfo(self.body, j, physicsClientId=client)
            self.lower.append(info[8])
            self.upper.append(info[9])
            self.effort.append(info[10])
            self.velocity.append(info[11])
        self.continuous = np.array([lo > hi for lo, hi in zip(self.lower, self.upper)])
        finger = p.getJointInfo(self.body, self.fingers[0], physicsClientId=client)
        self._finger_effort, self.finger_velocity = finger[10], finger[11]
        self.reset(HOME_POSE, FINGER_OPEN)

    # -- joints -----------------------------------------------------------------------
    def reset(self, q: Sequence[float], finger: float = FINGER_OPEN) -> None:
        """Puts the joints at ``q`` (and the fingers at ``finger``) at rest, and holds them."""
        for j, angle in zip(self.arm, q):
            p.resetJointState(self.body, j, float(angle), 0.0, physicsClientId=self.client)
        for j in self.fingers:
            p.resetJointState(self.body, j, finger, 0.0, physicsClientId=self.client)
        for j in self.tips:
            p.resetJointState(self.body, j, finger * _TIP_RATIO, 0.0, physicsClientId=self.client)
        self.command(q, finger)

    def command(self, q: Sequence[float], finger: float, velocity: Sequence[float] | None = None) -> None:
        """Sets the motor targets: arm joints at ``q`` (optionally moving at ``velocity``),
        proximal fingers at ``finger`` (tips follow)."""
        self.target_q, self.target_finger = [float(x) for x in q], float(finger)
        kwargs = {} if velocity is None else {"targetVelocities": [float(v) for v in velocity]}
        p.setJointMotorControlArray(
            self.body, self.arm, p.POSITION_CONTROL, targetPositions=self.target_q,
            forces=self.effort, positionGains=[0.3] * 6, velocityGains=[1.0] * 6,
            physicsClientId=self.client, **kwargs,
        )
        p.setJointMotorControlArray(
            self.body, self.fingers + self.tips, p.POSITION_CONTROL,
            targetPositions=[finger] * 3 + [finger * _TIP_RATIO] * 3,
            forces=[self._finger_effort] * 6, physicsClientId=self.client,
        )

    def reissue(self) -> None:
        """Sends the last motor targets again (PyBullet's saved states do not hold them)."""
        self.command(self.target_q, self.target_finger)

    def joint_positions(self) -> np.ndarray:
        """The six arm joint angles (rad)."""
        states = p.getJointStates(self.body, self.arm, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def finger_positions(self) -> np.ndarray:
        """The three proximal finger angles (rad)."""
        states = p.getJointStates(self.body, self.fingers, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def tool_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The tool frame's position and orientation (xyzw quaternion), from forward kinematics."""
        state = p.getLinkState(self.body, self.tool, computeForwardKinematics=True, physicsClientId=self.client)
        return np.array(state[4]), np.array(state[5])

    # -- inverse kinematics -------------------------------------------------------------
    def solve_ik(self, position: Sequence[float], orientation: Sequence[float], seed: Sequence[float],
                 *, tolerance: float = IK_TOLERANCE) -> np.ndarray:
        """Joint angles that put the tool at ``position`` with ``orientation``, near ``seed``.

        Damped least squares on PyBullet's Jacobian of the tool frame, from ``seed`` (the
        joints are moved, so use a client that is not simulating), until the error is below
        0.01 mm and 0.01 degrees; revolute joints stay within their limits. If that stalls
        (a far seed), it starts again from PyBullet's own inverse-kinematics solution and from
        the home pose.

        Raises:
            ValueError: the pose is out of reach (error above ``tolerance`` or a tilted tool).
        """
        target = np.array([float(x) for x in position])
        orn = [float(x) for x in orientation]
        best: tuple[float, float, np.ndarray] | None = None
        for start in self._seeds(target, orn, np.asarray(seed, dtype=float)):
            q = self._refine(target, orn, start)
            pos, quat = self.tool_pose()
            miss = float(np.linalg.norm(pos - target))
            angle = 2 * math.acos(min(1.0, abs(float(np.dot(quat, orn)))))
            if best is None or miss < best[0]:
                best = (miss, angle, q)
            if miss <= tolerance and angle <= _ORIENTATION_TOLERANCE:
                return q
        assert best is not None
        raise ValueError(
            f"tool pose {tuple(round(float(x), 3) for x in target)} is out of the arm's reach: inverse "
            f"kinematics leaves {100 * best[0]:.1f} cm and {math.degrees(best[1]):.1f} degrees of error"
        )

    def _seeds(self, target: np.ndarray, orn: list[float], seed: np.ndarray) -> Iterator[np.ndarray]:
        """Starting points of the search: ``seed``, PyBullet's own solution, the home pose."""
        yield seed
        self.reset(seed)
        full = p.calculateInverseKinematics(self.body, self.tool, list(target), orn, maxNumIterations=100,
                                            residualThreshold=1e-5, physicsClientId=self.client)
        yield np.clip(np.array(full[:6]), np.where(self.continuous, -np.inf, self.lower),
                      np.where(self.continuous, np.inf, self.upper))
        yield np.array(HOME_POSE)

    def _refine(self, target: np.ndarray, orn: list[float], q: np.ndarray) -> np.ndarray:
        """Damped least squares from ``q``; leaves the joints at the result."""
        goal_rot = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        lower = np.where(self.continuous, -np.inf, self.lower)
        upper = np.where(self.continuous, np.inf, self.upper)
        q = q.copy()
        zeros = [0.0] * len(self.movable)
        for _ in range(200):
            self.reset(q)
            state = p.getLinkState(self.body, self.tool, computeForwardKinematics=True, physicsClientId=self.client)
            pos, rot = np.array(state[4]), np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
            error = np.concatenate([target - pos, _rotation_error(goal_rot @ rot.T)])
            if np.linalg.norm(error[:3]) < 1e-5 and np.linalg.norm(error[3:]) < 2e-4:
                break
            joints = list(q) + [s[0] for s in p.getJointStates(self.body, self.movable[6:], physicsClientId=self.client)]
            lin, ang = p.calculateJacobian(self.body, self.tool, [0.0, 0.0, 0.0], joints, zeros, zeros,
                                           physicsClientId=self.client)
            jac = np.vstack([np.array(lin)[:, :6], np.array(ang)[:, :6]])
            step = jac.T @ np.linalg.solve(jac @ jac.T + 1e-3 * np.eye(6), error)
            norm = np.linalg.norm(step)
            if norm > 0.2:  # at most ~11 degrees a joint per iteration
                step *= 0.2 / norm
            q = np.clip(q + step, lower, upper)
        self.reset(q)
        return q


def _rotation_error(rot: np.ndarray) -> np.ndarray:
    """The rotation vector (axis times angle) of the rotation matrix ``rot``."""
    cos = max(-1.0, min(1.0, (np.trace(rot) - 1.0) / 2.0))
    angle = math.acos(cos)
    axis = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    if angle < 1e-9:
        return axis / 2.0
    if math.pi - angle < 1e-6:  # half a turn: any perpendicular axis; take the largest diagonal
        k = int(np.argmax(np.diag(rot)))
        v = np.sqrt(max(0.0, (rot[k, k] + 1) / 2)) * np.eye(3)[k]
        return v * angle / max(np.linalg.norm(v), 1e-12)
    return axis * angle / (2 * math.sin(angle))
