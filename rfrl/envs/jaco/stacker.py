"""One run's stacking robot: a :class:`~rfrl.envs.jaco.world.JacoWorld` and its actions.

Two modes share the rules, the disturbance and the detection:

- ``"full"``: the arm picks the block at its start position and places it on the target
  stack through the planned inverse-kinematics motion, the physics stepped all the way
  (:data:`rfrl.envs.jaco.timing.PICK_AND_PLACE_SECONDS` a placement). Restoring a stack moves
  the arm too: it unstacks the blocks above the common part back to their start positions and
  stacks the missing ones.
- ``"fast"``: the arm stays parked (asleep) and the block is set kinematically just above the
  stack top, then the physics settles for :data:`SETTLE_SECONDS`. Restoring a stack restores a
  saved simulator state of it (the one saved when the run first stood that stack).

When the new stack breaks a rule (:func:`~rfrl.envs.block_rules.falls`) the robot pushes the
new top block (:data:`PUSH_FORCE` newtons at its top edge for :data:`PUSH_SECONDS`, away
from the arm and the start positions) and lets it fall for up to :data:`FALL_SECONDS` (in fast mode
the fall stops being simulated once the block is past tipping back: tilted more than
:data:`GONE_TILT_DEG` degrees or a block size off the column; in full mode it falls while the
arm returns to its ready pose). Whatever the rules say, the result is read from the block
poses (:func:`~rfrl.envs.jaco.detect.read_stack`), and a placement fails when the stack read is
not the stack intended. After a failure the stack
before the action is put back by restoring the simulator state saved before it (the fallen
block is picked up, as a person would).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from rfrl.envs.block_rules import NUM_ACTIONS, block_index, falls, stack_name
from rfrl.envs.jaco.detect import StackReading
from rfrl.envs.jaco.layout import BlockLayout
from rfrl.envs.jaco.planner import Spot
from rfrl.envs.jaco.world import JacoWorld

__all__ = [
    "FALL_SECONDS",
    "GONE_TILT_DEG",
    "MODES",
    "PUSH_FORCE",
    "PUSH_SECONDS",
    "SETTLE_SECONDS",
    "TIME_STEPS",
    "BlockStacker",
    "Placement",
]

#: The two ways of acting (see the module docstring).
MODES: tuple[str, ...] = ("fast", "full")
#: Physics time step (s) of each mode: fast mode settles blocks at PyBullet's default 240 Hz;
#: full mode moves the arm at 120 Hz (a 120 Hz position-control loop), half the steps.
TIME_STEPS: dict[str, float] = {"fast": 1.0 / 240.0, "full": 1.0 / 120.0}
#: Seconds a kinematically placed block settles in fast mode (8 steps).
SETTLE_SECONDS = 1.0 / 30.0
#: Height (m) above the stack top at which fast mode sets a block.
PLACE_GAP = 0.0005
#: The disturbance that topples a stack breaking a rule: newtons at the top block's top edge...
PUSH_FORCE = 1.5
#: ...for this long (s)...
PUSH_SECONDS = 0.1
#: ...then the blocks fall for up to this long (s) before the stack is read.
FALL_SECONDS = 0.6
#: Fast mode: a pushed block tilted more than this (degrees) cannot tip back; the fall ends.
GONE_TILT_DEG = 45.0


@dataclass(frozen=True)
class Placement:
    """The outcome of one pick-and-place.

    Attributes:
        stack: the stack standing afterwards (the one before the action after a failure).
        failure: the stack read after the placement was not the one intended.
        reading: the poses' reading right after the placement (before any restore).
    """

    stack: tuple[int, ...]
    failure: bool
    reading: StackReading


class BlockStacker:
    """One run's JACO2 stacking robot in its own physics world.

    Args:
        layout: the table (default :class:`~rfrl.envs.jaco.layout.BlockLayout`).

    Keyword Args:
        mode: ``"fast"`` or ``"full"`` (see the module docstring).
        time_step: physics time step (s); default :data:`TIME_STEPS` of the mode.

    Example:
        >>> robot = BlockStacker(mode="fast")
        >>> robot.place("A").stack, robot.place("C").stack
        ((0,), (0, 2))
        >>> out = robot.place("D")      # D on C but not above B: the stack falls
        >>> out.failure, out.reading.stack, out.stack
        (True, (0, 2), (0, 2))
        >>> robot.close()
    """

    def __init__(self, layout: BlockLayout | None = None, *, mode: str = "fast",
                 time_step: float | None = None) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        self.mode = mode
        self.world = JacoWorld(layout, time_step=TIME_STEPS[mode] if time_step is None else time_step)
        dt = self.world.time_step
        self._settle = max(1, round(SETTLE_SECONDS / dt))
        self._push = max(1, round(PUSH_SECONDS / dt))
        self._fall = max(1, round(FALL_SECONDS / dt))
        self.layout = self.world.layout
        self.stack: tuple[int, ...] = ()
        self._fast = mode == "fast"
        self.world.park(sleep=self._fast)
        self.world.step(self._settle)
        self._saved: dict[tuple[int, ...], int] = {(): self.world.save()}

    # -- acting -------------------------------------------------------------------------
    def place(self, block: str | int, *, on_step: Callable[[str, int], None] | None = None) -> Placement:
        """Picks ``block`` at its start position and places it on the target stack.

        Args:
            block: a block name ``A``..``D`` or index.

        Keyword Args:
            on_step: full mode only: called after every physics step with the segment name
                and step (for videos).

        Raises:
            ValueError: an unknown block, or one already in the stack.
        """
        b = block_index(block)
        if b in self.stack:
            raise ValueError(f"block {stack_name([b])} is already placed in the stack {stack_name(self.stack)}")
        intended = (*self.stack, b)
        topples = falls(intended)
        if self._fast:
            before = self._saved_state(self.stack)
            self.world.set_block(b, self.layout.target, len(self.stack), gap=PLACE_GAP)
            self.world.step(self._settle)
            if topples:
                self._topple(b)
        else:
            before = self.world.save()
            plan = self.world.planner.pick_and_place(Spot(self.layout.start(b), 0), Spot(self.layout.target, len(self.stack)))
            self.world.execute(plan, b, on_step=self._disturber(b, topples, on_step))
        reading = self.world.read()
        failure = reading.stack != intended
        if failure:
            self.world.restore(before, sleep_arm=self._fast)
        else:
            self.stack = intended
            if self._fast and intended not in self._saved:
                self._saved[intended] = self.world.save()
        if not self._fast:
            self.world.forget(before)
        return Placement(stack=self.stack, failure=failure, reading=reading)

    def _topple(self, block: int) -> None:
        """Fast mode: pushes ``block`` and lets it fall until it is past tipping back."""
        cos_gone = math.cos(math.radians(GONE_TILT_DEG))
        tx, ty = self.layout.target
        for k in range(self._push + self._fall):
            if k < self._push:
                self.world.push(block, PUSH_FORCE)
            self.world.step()
            if k % 4 == 3:
                (x, y, _), (qx, qy, _, _) = self.world.block_pose(block)
                if 1.0 - 2.0 * (qx * qx + qy * qy) < cos_gone or math.hypot(x - tx, y - ty) > self.layout.block_size:
                    return

    def _disturber(self, block: int, topples: bool,
                   on_step: Callable[[str, int], None] | None) -> Callable[[str, int], None] | None:
        """Full mode: the hook that pushes the new top block as the arm heads back to ready."""
        if not topples:
            return on_step

        def hook(name: str, k: int) -> None:
            if name == "to-ready" and k <= self._push:
                self.world.push(block, PUSH_FORCE)
            if on_step is not None:
                on_step(name, k)

        return hook

    # -- restoring ----------------------------------------------------------------------
    def restore(self, stack: Sequence[str | int], *, on_step: Callable[[str, int], None] | None = None) -> None:
        """Puts the blocks into ``stack`` (bottom first; ``()`` clears the target): fast mode
        restores its saved state, full mode moves the arm (unstack, then restack).

        Raises:
            ValueError: an unknown block, a repeated block, or a stack that would fall.
        """
        target = tuple(block_index(b) for b in stack)
        if len(set(target)) != len(target):
            raise ValueError(f"a block appears twice in the stack {stack_name(target)}")
        for n in range(1, len(target) + 1):
            if falls(target[:n]):
                raise ValueError(f"cannot restore the stack {stack_name(target)}: {stack_name(target[:n])} falls over")
        if self._fast:
            self.world.restore(self._saved_state(target), sleep_arm=True)
            self.stack = target
            return
        keep = 0
        while keep < min(len(target), len(self.stack)) and target[keep] == self.stack[keep]:
            keep += 1
        planner = self.world.planner
        for level in range(len(self.stack) - 1, keep - 1, -1):
            b = self.stack[level]
            self.world.execute(planner.pick_and_place(Spot(self.layout.target, level), Spot(self.layout.start(b), 0)),
                               b, on_step=on_step)
            self._expect(self.stack[:level], f"unstacking {stack_name([b])}")
            self.stack = self.stack[:level]
        for level in range(keep, len(target)):
            b = target[level]
            self.world.execute(planner.pick_and_place(Spot(self.layout.start(b), 0), Spot(self.layout.target, level)),
                               b, on_step=on_step)
            self._expect(target[: level + 1], f"stacking {stack_name([b])}")
            self.stack = target[: level + 1]

    def reset(self) -> None:
        """Clears the target (every block back at its start position)."""
        self.restore(())

    def _expect(self, stack: tuple[int, ...], doing: str) -> None:
        got = self.world.read().stack
        if got != stack:
            raise RuntimeError(
                f"the arm failed {doing}: the poses show {stack_name(got)} instead of {stack_name(stack)}"
            )

    def _saved_state(self, stack: tuple[int, ...]) -> int:
        """Fast mode: the saved state of ``stack``, built from the empty table if needed."""
        if stack in self._saved:
            return self._saved[stack]
        below = self._saved_state(stack[:-1])
        self.world.restore(below, sleep_arm=True)
        self.world.set_block(stack[-1], self.layout.target, len(stack) - 1, gap=PLACE_GAP)
        self.world.step(self._settle)
        self._expect(stack, f"setting {stack_name(stack[-1:])}")
        self._saved[stack] = self.world.save()
        return self._saved[stack]

    # -- observing ----------------------------------------------------------------------
    def block_poses(self) -> np.ndarray:
        """``[4, 7]`` block positions and quaternions (xyzw)."""
        return self.world.block_poses()

    def unplaced(self) -> list[bool]:
        """Which blocks are not in the stack (the valid actions)."""
        return [b not in self.stack for b in range(NUM_ACTIONS)]

    def close(self) -> None:
        """Frees the world's physics client."""
        self.world.close()
