"""Where things stand on the JACO table: block size, start positions, the target, the arm's poses."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from rfrl.envs.block_rules import BLOCKS, block_index

__all__ = ["BlockLayout"]

_XY = tuple[float, float]


def _default_starts() -> tuple[_XY, ...]:
    # on an arc 0.45 m from the arm's axis, 24 and 36 degrees either side of the target
    return ((0.364, -0.265), (0.411, -0.183), (0.411, 0.183), (0.364, 0.265))


@dataclass(frozen=True)
class BlockLayout:
    """The fixed geometry of the block-stacking table (metres, world frame; the arm's base
    sits at the origin on the table top, ``z = 0``).

    Attributes:
        block_size: edge of the cube blocks.
        block_mass: kg.
        friction: lateral friction of blocks and table.
        starts: the start ``(x, y)`` of blocks A, B, C, D (where picks and unstacks happen).
            Every block stands turned to face the arm's axis (see :meth:`yaw`).
        target: the ``(x, y)`` of the target column.
        push: the horizontal direction of the disturbance that topples a rule-breaking stack
            (away from the arm and the start positions, so fallen blocks hit neither).
        ready: the tool's parking point (the arm waits there between pick-and-places).
        hover: height of the tool above a grasp or place pose before descending.
        grasp_offset: height of the tool frame above the centre of a grasped block.
        table_half: half extents ``(x, y)`` of the table top.
        table_centre: ``(x, y)`` of the table's centre.
    """

    block_size: float = 0.05
    block_mass: float = 0.1
    friction: float = 0.8
    starts: tuple[_XY, ...] = field(default_factory=_default_starts)
    target: _XY = (0.45, 0.0)
    push: _XY = (1.0, 0.0)
    ready: tuple[float, float, float] = (0.38, 0.0, 0.30)
    hover: float = 0.06
    grasp_offset: float = 0.012
    table_half: _XY = (0.55, 0.6)
    table_centre: _XY = (0.35, 0.0)

    def __post_init__(self) -> None:
        if len(self.starts) != len(BLOCKS):
            raise ValueError(f"need one start position per block {BLOCKS}, got {len(self.starts)}")
        if not 0.01 <= self.block_size <= 0.1:
            raise ValueError(f"block_size must lie in [0.01, 0.1] m (the hand's grasp), got {self.block_size}")
        if self.block_mass <= 0:
            raise ValueError(f"block_mass must be > 0, got {self.block_mass}")
        points = [*self.starts, self.target]
        for i, a in enumerate(points):
            for b in points[i + 1 :]:
                if math.dist(a, b) < 1.5 * self.block_size:
                    raise ValueError(f"positions {a} and {b} are closer than 1.5 block sizes")
        if math.hypot(*self.push) == 0:
            raise ValueError("push direction must be a non-zero (x, y) vector")

    def start(self, block: str | int) -> _XY:
        """The start ``(x, y)`` of a block (a name ``A``..``D`` or an index)."""
        return self.starts[block_index(block)]

    @staticmethod
    def yaw(xy: Sequence[float]) -> float:
        """The yaw (rad) of a block standing at ``xy``, and of the hand grasping it: facing the
        arm's axis, so the wrist need not turn when the arm swings between two positions."""
        return math.atan2(xy[1], xy[0])

    def level_height(self, level: int) -> float:
        """The centre height of a block at ``level`` of the target column (0 on the table)."""
        return (level + 0.5) * self.block_size

    @property
    def push_unit(self) -> _XY:
        """The disturbance direction as a unit vector."""
        n = math.hypot(*self.push)
        return (self.push[0] / n, self.push[1] / n)
