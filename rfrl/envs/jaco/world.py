"""One PyBullet world of the block-stacking task: a table, the JACO2 arm, four blocks, a target.

Every world owns its PyBullet client (``p.DIRECT``, no display), so worlds in one process
never interact. The blocks never sleep (a restored block must wake up); the arm can be put to
sleep while it is parked (fast mode), which makes a physics step three times cheaper.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, suppress

import numpy as np

from rfrl.envs.block_rules import BLOCKS, COLORS, block_index
from rfrl.envs.jaco._pybullet import pybullet as p
from rfrl.envs.jaco.arm import FINGER_OPEN, JacoArm, top_down
from rfrl.envs.jaco.detect import StackReading, read_stack
from rfrl.envs.jaco.layout import BlockLayout
from rfrl.envs.jaco.planner import Segment, planner_for

__all__ = ["DEFAULT_TIME_STEP", "SOLVER_ITERATIONS", "JacoWorld"]

#: Physics time step (s): PyBullet's default 240 Hz.
DEFAULT_TIME_STEP = 1.0 / 240.0
#: Constraint-solver iterations a step (PyBullet's default is 50; 20 keeps a four-block stack
#: within 0.5 mm over 2 s at 40 % less cost).
SOLVER_ITERATIONS = 20
_TABLE_THICKNESS = 0.04
_GRASP_FORCE = 60.0  # N, the strength of the grasp constraint
_CAMERA_EYE = (1.15, -0.85, 0.78)  # outside every body (the tiny renderer can hang inside one)
_CAMERA_TARGET = (0.3, 0.0, 0.24)
_OWNERS: dict[int, weakref.ref] = {}  # client id -> the world that connected it


def _yawed(xy: Sequence[float]) -> list[float]:
    """The orientation of an upright block at ``xy``, facing the arm's axis."""
    return list(p.getQuaternionFromEuler((0.0, 0.0, BlockLayout.yaw(xy))))


class JacoWorld:
    """A table with the JACO2 arm at the origin, blocks A-D at their start positions and a
    target marker, in a private PyBullet client.

    Args:
        layout: the table's geometry (default :class:`~rfrl.envs.jaco.layout.BlockLayout`).

    Keyword Args:
        time_step: physics time step in seconds.

    Raises:
        ValueError: a start position or the target is out of the arm's reach.
        ConnectionError: the world's physics client was disconnected (by any later call).

    Example:
        >>> world = JacoWorld()
        >>> world.read().stack, world.block_poses().shape
        ((), (4, 7))
        >>> world.close()
    """

    def __init__(self, layout: BlockLayout | None = None, *, time_step: float = DEFAULT_TIME_STEP) -> None:
        self.layout = layout or BlockLayout()
        if not 0.0 < time_step <= 0.02:
            raise ValueError(f"time_step must lie in (0, 0.02] s, got {time_step}")
        self.time_step = float(time_step)
        self.planner = planner_for(self.layout, self.time_step)  # raises if the layout is out of reach
        self.client = p.connect(p.DIRECT)
        _OWNERS[self.client] = weakref.ref(self)  # PyBullet reuses the ids of closed clients
        self.steps = 0
        self._grasp: int | None = None
        self._ghost: int | None = None
        try:
            self._build()
        except BaseException:
            self.close()
            raise

    def _build(self) -> None:
        c, lay = self.client, self.layout
        p.setTimeStep(self.time_step, physicsClientId=c)
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setPhysicsEngineParameter(deterministicOverlappingPairs=1, numSolverIterations=SOLVER_ITERATIONS,
                                    physicsClientId=c)
        half = [lay.table_half[0], lay.table_half[1], _TABLE_THICKNESS / 2]
        centre = [lay.table_centre[0], lay.table_centre[1], -_TABLE_THICKNESS / 2]
        self.table = p.createMultiBody(
            0, p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c),
            p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.78, 0.68, 0.52, 1], physicsClientId=c),
            basePosition=centre, physicsClientId=c,
        )
        p.changeDynamics(self.table, -1, lateralFriction=lay.friction, physicsClientId=c)
        mark = [0.7 * lay.block_size, 0.7 * lay.block_size, 0.0005]
        self.marker = p.createMultiBody(
            0, -1, p.createVisualShape(p.GEOM_BOX, halfExtents=mark, rgbaColor=[0.9, 0.1, 0.1, 1], physicsClientId=c),
            basePosition=[*lay.target, 0.0005], physicsClientId=c,
        )
        self.arm = JacoArm(c)
        self.park()
        h = lay.block_size / 2
        shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[h, h, h], physicsClientId=c)
        self.blocks: list[int] = []
        for name in BLOCKS:
            body = p.createMultiBody(
                lay.block_mass, shape,
                p.createVisualShape(p.GEOM_BOX, halfExtents=[h, h, h], rgbaColor=list(COLORS[name]), physicsClientId=c),
                basePosition=[*lay.start(name), h], baseOrientation=_yawed(lay.start(name)), physicsClientId=c,
            )
            p.changeDynamics(body, -1, lateralFriction=lay.friction, restitution=0.0, spinningFriction=0.001,
                             activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING, physicsClientId=c)
            self.blocks.append(body)

    # -- connection ---------------------------------------------------------------------
    @contextmanager
    def _connected(self) -> Iterator[None]:
        try:
            yield
        except p.error as err:
            if not p.isConnected(self.client):
                raise ConnectionError(
                    f"the PyBullet physics client {self.client} of this JacoWorld is disconnected "
                    "(p.disconnect was called, or the server died); build a new world"
                ) from err
            raise

    @property
    def connected(self) -> bool:
        """Whether the world's physics client is still connected."""
        return bool(p.isConnected(self.client))

    def close(self) -> None:
        """Disconnects the world's client (idempotent; never a later world's client that
        PyBullet gave the same id)."""
        owner = _OWNERS.get(self.client)
        if owner is not None and owner() is self:
            del _OWNERS[self.client]
            if p.isConnected(self.client):
                p.disconnect(self.client)

    # -- physics ------------------------------------------------------------------------
    def step(self, n: int = 1, *, each: Callable[[], None] | None = None) -> None:
        """Steps the physics ``n`` times (calling ``each`` before every step)."""
        with self._connected():
            for _ in range(n):
                if each is not None:
                    each()
                p.stepSimulation(physicsClientId=self.client)
                self.steps += 1

    def block_poses(self) -> np.ndarray:
        """``[4, 7]`` the blocks' positions and orientations (x, y, z, quaternion xyzw)."""
        with self._connected():
            out = np.empty((len(self.blocks), 7))
            for i, body in enumerate(self.blocks):
                pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=self.client)
                out[i, :3], out[i, 3:] = pos, orn
            return out

    def block_pose(self, block: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """One block's position and orientation (quaternion xyzw)."""
        with self._connected():
            return p.getBasePositionAndOrientation(self.blocks[block], physicsClientId=self.client)

    def read(self) -> StackReading:
        """The stack standing at the target, read from the block poses."""
        return read_stack(self.block_poses(), self.layout.target, self.layout.block_size)

    def set_block(self, block: str | int, xy: Sequence[float], level: int, *, gap: float = 0.0) -> None:
        """Puts a block, upright (facing the arm) and at rest, at ``xy`` on ``level`` (``gap`` m
        above it)."""
        i = block_index(block)
        with self._connected():
            z = self.layout.level_height(level) + gap
            p.resetBasePositionAndOrientation(self.blocks[i], [xy[0], xy[1], z], _yawed(xy), physicsClientId=self.client)
            p.resetBaseVelocity(self.blocks[i], [0, 0, 0], [0, 0, 0], physicsClientId=self.client)

    def push(self, block: str | int, force: float) -> None:
        """Pushes a block horizontally (along the layout's push direction) at the middle of
        its trailing top edge with ``force`` newtons, during the next physics step."""
        body = self.blocks[block_index(block)]
        ux, uy = self.layout.push_unit
        h = self.layout.block_size / 2
        with self._connected():
            pos, _ = p.getBasePositionAndOrientation(body, physicsClientId=self.client)
            at = [pos[0] - ux * h, pos[1] - uy * h, pos[2] + h]
            p.applyExternalForce(body, -1, [ux * force, uy * force, 0.0], at, p.WORLD_FRAME,
                                 physicsClientId=self.client)

    # -- the arm ------------------------------------------------------------------------
    def park(self, *, sleep: bool = False) -> None:
        """Puts the arm at the ready pose, fingers open, holding; ``sleep`` freezes it (the
        physics skips it until something touches it)."""
        with self._connected():
            self.detach()
            self.touch()
            self.arm.reset(self.planner.ready_q, FINGER_OPEN)
            state = p.ACTIVATION_STATE_SLEEP if sleep else p.ACTIVATION_STATE_WAKE_UP
            if sleep:
                p.changeDynamics(self.arm.body, -1, activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING,
                                 physicsClientId=self.client)
            p.changeDynamics(self.arm.body, -1, activationState=state, physicsClientId=self.client)

    def attach(self, block: str | int) -> None:
        """Grasps a block: a fixed constraint holds it at the nominal grasp below the tool, and
        the hand stops colliding with it (the closed fingers would fight the constraint,
        tripling the cost of a step) until :meth:`touch` after the fingers open."""
        self.detach()
        lay, arm = self.layout, self.arm
        body = self.blocks[block_index(block)]
        self._set_hand_contact(body, False)
        # the tool points down and faces the block: the grasp turns the block by the tool's roll
        tool_inverse = p.invertTransform([0, 0, 0], top_down(0.0))[1]
        self._grasp = p.createConstraint(
            arm.body, arm.tool, self.blocks[block_index(block)], -1, p.JOINT_FIXED, [0, 0, 0],
            parentFramePosition=[0, 0, lay.grasp_offset], childFramePosition=[0, 0, 0],
            parentFrameOrientation=tool_inverse, physicsClientId=self.client,
        )
        p.changeConstraint(self._grasp, maxForce=_GRASP_FORCE, physicsClientId=self.client)
        self._ghost = body

    def detach(self) -> None:
        """Lets go of the held block (if any); the hand still passes through it until
        :meth:`touch`."""
        if self._grasp is not None:
            if p.isConnected(self.client):
                p.removeConstraint(self._grasp, physicsClientId=self.client)
            self._grasp = None

    def touch(self) -> None:
        """The hand collides with the last grasped block again (after the fingers opened)."""
        if self._ghost is not None:
            if p.isConnected(self.client):
                self._set_hand_contact(self._ghost, True)
            self._ghost = None

    def _set_hand_contact(self, body: int, enable: bool) -> None:
        for link in [self.arm.arm[-1], *self.arm.fingers, *self.arm.tips]:  # the hand (joint 6's link), fingers
            p.setCollisionFilterPair(self.arm.body, body, link, -1, int(enable), physicsClientId=self.client)

    def execute(self, segments: Sequence[Segment], block: str | int,
                on_step: Callable[[str, int], None] | None = None) -> None:
        """Runs a planned motion that moves ``block``, stepping the physics; ``on_step(name,
        k)`` is called after step ``k`` of each segment (a push it applies acts during the
        next step; it can also take video frames)."""
        with self._connected():
            p.changeDynamics(self.arm.body, -1, activationState=p.ACTIVATION_STATE_WAKE_UP, physicsClientId=self.client)
            for seg in segments:
                if seg.event == "detach":
                    self.detach()
                for k in range(1, seg.steps + 1):
                    q, finger = seg.at(k)
                    self.arm.command(q, finger)
                    p.stepSimulation(physicsClientId=self.client)
                    self.steps += 1
                    if on_step is not None:
                        on_step(seg.name, k)
                if seg.event == "attach":
                    self.attach(block)
                elif seg.event == "detach":
                    self.touch()

    # -- states -------------------------------------------------------------------------
    def save(self) -> int:
        """Saves the simulator state in memory; returns its id (free it with :meth:`forget`)."""
        with self._connected():
            return p.saveState(physicsClientId=self.client)

    def restore(self, state: int, *, sleep_arm: bool = False) -> None:
        """Restores a saved state, then re-issues the arm's motor targets (saved states do not
        hold them) and lets go of any block."""
        with self._connected():
            self.detach()
            self.touch()
            p.restoreState(stateId=state, physicsClientId=self.client)
            self.arm.reissue()
            if sleep_arm:
                p.changeDynamics(self.arm.body, -1, activationState=p.ACTIVATION_STATE_SLEEP, physicsClientId=self.client)

    def forget(self, state: int) -> None:
        """Frees a saved state."""
        if p.isConnected(self.client):
            p.removeState(state, physicsClientId=self.client)

    # -- camera -------------------------------------------------------------------------
    def render(self, width: int = 160, height: int = 120) -> np.ndarray:
        """An RGB image ``[height, width, 3]`` (uint8) from PyBullet's tiny CPU renderer."""
        with self._connected():
            view = p.computeViewMatrix(_CAMERA_EYE, _CAMERA_TARGET, [0, 0, 1], physicsClientId=self.client)
            proj = p.computeProjectionMatrixFOV(45.0, width / height, 0.05, 5.0, physicsClientId=self.client)
            _, _, rgba, _, _ = p.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER,
                                                shadow=0, lightDirection=[1, -1, 2], physicsClientId=self.client)
            return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()

    @property
    def seconds(self) -> float:
        """Simulated time elapsed (physics steps times the time step)."""
        return self.steps * self.time_step

    def __del__(self) -> None:  # pragma: no cover - best effort
        if p is not None and getattr(self, "client", None) is not None:
            with suppress(p.error):
                self.close()

