"""Pick-and-place motions of the JACO2 arm: inverse-kinematics waypoints, timed segments.

A pick-and-place is nine segments: from the ready pose to above the block, down, close the
fingers (then the grasp holds), up, across to above the place, down, release (open the
fingers), up, and back to the ready pose. Every move follows a straight line of the tool
(inverse kinematics every 2 cm, the tool pointing down and turning to face the arm's axis)
with a trapezoidal speed profile (a quarter of the time accelerating, a quarter braking), and
lasts a fixed time (:data:`TRANSIT_SECONDS` across, :data:`VERTICAL_SECONDS` up or down) unless
the joints' documented velocities need longer, so a pick-and-place in the default layout
always takes the same number of physics steps (:mod:`rfrl.envs.jaco.timing`). The planner
works in a private PyBullet client, so planning never disturbs a simulation.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from rfrl.envs.jaco._pybullet import pybullet as p
from rfrl.envs.jaco.arm import FINGER_CLOSED, FINGER_OPEN, JacoArm, top_down
from rfrl.envs.jaco.layout import BlockLayout
from rfrl.envs.jaco.urdf import HOME_POSE

__all__ = [
    "CLOSE_SECONDS",
    "OPEN_SECONDS",
    "TRANSIT_SECONDS",
    "VERTICAL_SECONDS",
    "MotionPlanner",
    "Segment",
    "Spot",
    "planner_for",
]

#: Duration of a move between the ready pose and a hover pose, or between two hover poses.
TRANSIT_SECONDS = 1.75
#: Duration of a descent to a grasp or place pose, or of the lift back.
VERTICAL_SECONDS = 0.45
#: Duration of closing the fingers on a block (or opening them to release it): the fingers'
#: documented 1 rad/s over the 0.7 rad between open and closed.
CLOSE_SECONDS = 1.05
#: Duration of opening the fingers to release a block.
OPEN_SECONDS = 1.05
_BLEND = 0.25  # fraction of a move spent accelerating (and braking)
_PEAK = 1.0 / (1.0 - _BLEND)  # peak speed of the trapezoidal profile, relative to the mean
_SPEED_MARGIN = 0.9  # plan joint speeds up to this fraction of the documented velocities
_WAYPOINT_SPACING = 0.02  # m of tool travel between inverse-kinematics waypoints
_PLACE_GAP = 0.001  # the held block is released this far above its support


@dataclass(frozen=True)
class Spot:
    """Where a block is picked or placed: ``(x, y)`` and the level (0 = on the table)."""

    xy: tuple[float, float]
    level: int


@dataclass(frozen=True)
class Segment:
    """One timed piece of a motion.

    Attributes:
        name: what it does (``"to-block"``, ``"descend"``, ``"close"``, ...).
        path: ``[K, 6]`` joint waypoints, traversed with a trapezoidal speed profile (one row:
            hold still).
        finger: ``(from, to)`` proximal finger angles, interpolated over the segment.
        steps: physics steps.
        event: ``"attach"`` (grasp the block at the segment's end), ``"detach"`` (let go at its
            start) or ``""``.
    """

    name: str
    path: np.ndarray
    finger: tuple[float, float]
    steps: int
    event: str = ""

    def at(self, k: int) -> tuple[np.ndarray, float]:
        """Joint targets and finger angle after ``k`` of the segment's ``steps`` steps."""
        s = _progress(k / self.steps)
        f = self.finger[0] + (self.finger[1] - self.finger[0]) * s
        if len(self.path) == 1:
            return self.path[0], f
        u = s * (len(self.path) - 1)
        i = min(int(u), len(self.path) - 2)
        return self.path[i] + (u - i) * (self.path[i + 1] - self.path[i]), f


def _progress(t: float) -> float:
    """Fraction of the path covered at time fraction ``t`` (trapezoidal speed profile)."""
    if t < _BLEND:
        return _PEAK * t * t / (2 * _BLEND)
    if t > 1.0 - _BLEND:
        return 1.0 - _PEAK * (1.0 - t) ** 2 / (2 * _BLEND)
    return _PEAK * (t - _BLEND / 2)


_Pose = tuple[tuple[float, float, float], float]  # tool position, yaw


class MotionPlanner:
    """Plans the arm's pick-and-place motions for one layout (cached: the layout is fixed).

    Args:
        layout: the table's :class:`~rfrl.envs.jaco.layout.BlockLayout`.

    Keyword Args:
        time_step: the physics time step (s) the motions are timed for.
    """

    def __init__(self, layout: BlockLayout, *, time_step: float) -> None:
        self.layout = layout
        self.time_step = float(time_step)
        self._client = p.connect(p.DIRECT)
        try:
            self._arm = JacoArm(self._client)
            self.ready_q = self._arm.solve_ik(layout.ready, top_down(self.ready_pose[1]), HOME_POSE)
            self._hover: dict[Spot, np.ndarray] = {}
            self._plans: dict[tuple[Spot, Spot], tuple[Segment, ...]] = {}
            levels = range(len(layout.starts))
            self.check_reach([Spot(xy, 0) for xy in layout.starts] + [Spot(layout.target, k) for k in levels])
        except BaseException:
            self.close()
            raise

    # -- poses --------------------------------------------------------------------------
    def tool_pose(self, spot: Spot, *, hover: bool = False, place: bool = False) -> _Pose:
        """The tool position and yaw that grasp (or place, or hover above) a block at ``spot``."""
        lay = self.layout
        z = lay.level_height(spot.level) + lay.grasp_offset + (_PLACE_GAP if place else 0.0)
        return (spot.xy[0], spot.xy[1], z + (lay.hover if hover else 0.0)), lay.yaw(spot.xy)

    @property
    def ready_pose(self) -> _Pose:
        """The tool's parking position and yaw."""
        return self.layout.ready, self.layout.yaw(self.layout.ready[:2])

    def _line(self, q: np.ndarray, start: _Pose, end: _Pose) -> np.ndarray:
        """Joint waypoints along the straight tool line ``start -> end``, from ``q`` at ``start``."""
        (a, yaw_a), (b, yaw_b) = start, end
        turn = (yaw_b - yaw_a + math.pi) % (2 * math.pi) - math.pi
        n = max(1, math.ceil(max(math.dist(a, b), 0.05 * abs(turn)) / _WAYPOINT_SPACING))
        path = [q]
        for i in range(1, n + 1):
            point = tuple(x + (y - x) * i / n for x, y in zip(a, b))
            path.append(self._arm.solve_ik(point, top_down(yaw_a + turn * i / n), path[-1]))
        return np.array(path)

    def _hover_q(self, spot: Spot) -> np.ndarray:
        if spot not in self._hover:
            self._hover[spot] = self._line(self.ready_q, self.ready_pose, self.tool_pose(spot, hover=True))[-1]
        return self._hover[spot]

    def _steps(self, path: np.ndarray, seconds: float) -> int:
        """Steps for ``path``: ``seconds``, or longer if a joint would exceed its velocity."""
        need = 0.0
        if len(path) > 1:
            per_piece = np.abs(np.diff(path, axis=0)).max(axis=0) * (len(path) - 1)
            need = float((per_piece * _PEAK / (_SPEED_MARGIN * np.array(self._arm.velocity))).max())
        return math.ceil(round(max(seconds, need) / self.time_step, 6))

    def _move(self, name: str, path: np.ndarray, finger: float, seconds: float) -> Segment:
        return Segment(name, path, (finger, finger), self._steps(path, seconds))

    def _grip(self, name: str, path: np.ndarray, finger: tuple[float, float], seconds: float, event: str) -> Segment:
        """Fingers from ``finger[0]`` to ``finger[1]``, within their documented velocity."""
        need = abs(finger[1] - finger[0]) * _PEAK / (_SPEED_MARGIN * self._arm.finger_velocity)
        return Segment(name, path, finger, self._steps(path, max(seconds, need)), event)

    # -- motions ------------------------------------------------------------------------
    def pick_and_place(self, source: Spot, dest: Spot) -> tuple[Segment, ...]:
        """The segments that move the block at ``source`` to ``dest`` and return to ready.

        Raises:
            ValueError: a pose on the way is out of the arm's reach.
        """
        key = (source, dest)
        if key in self._plans:
            return self._plans[key]
        a_hover, b_hover = self.tool_pose(source, hover=True), self.tool_pose(dest, hover=True)
        to_block = self._line(self.ready_q, self.ready_pose, a_hover)
        down = self._line(to_block[-1], a_hover, self.tool_pose(source))
        up = down[::-1]
        across = self._line(up[-1], a_hover, b_hover)
        lower = self._line(across[-1], b_hover, self.tool_pose(dest, place=True))
        lift = lower[::-1]
        back = self._line(lift[-1], b_hover, self.ready_pose)
        grasp, release = down[-1:], lower[-1:]
        plan = (
            self._move("to-block", to_block, FINGER_OPEN, TRANSIT_SECONDS),
            self._move("descend", down, FINGER_OPEN, VERTICAL_SECONDS),
            self._grip("close", grasp, (FINGER_OPEN, FINGER_CLOSED), CLOSE_SECONDS, "attach"),
            self._move("lift", up, FINGER_CLOSED, VERTICAL_SECONDS),
            self._move("across", across, FINGER_CLOSED, TRANSIT_SECONDS),
            self._move("lower", lower, FINGER_CLOSED, VERTICAL_SECONDS),
            self._grip("release", release, (FINGER_CLOSED, FINGER_OPEN), OPEN_SECONDS, "detach"),
            self._move("retreat", lift, FINGER_OPEN, VERTICAL_SECONDS),
            self._move("to-ready", back, FINGER_OPEN, TRANSIT_SECONDS),
        )
        self._plans[key] = plan
        return plan

    def check_reach(self, spots: list[Spot]) -> None:
        """Plans the hover, grasp and place poses of ``spots`` (raises if one is out of reach)."""
        for spot in spots:
            q = self._hover_q(spot)
            self._line(q, self.tool_pose(spot, hover=True), self.tool_pose(spot))

    def close(self) -> None:
        """Disconnects the planner's private client."""
        if p.isConnected(self._client):
            p.disconnect(self._client)


@functools.lru_cache(maxsize=8)
def planner_for(layout: BlockLayout, time_step: float) -> MotionPlanner:
    """The process's shared planner of ``layout`` (plans are cached across worlds)."""
    return MotionPlanner(layout, time_step=time_step)
