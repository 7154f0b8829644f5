"""Reading the stack at the target from simulated block poses (never from the rules).

A block stands in the target column at level ``k`` when its centre lies within
:data:`XY_TOLERANCE` block sizes of the column's axis, within :data:`Z_TOLERANCE` block sizes
of the level's centre height ``(k + 1/2) * size``, and its own vertical axis is tilted less
than :data:`TILT_LIMIT_DEG` degrees. The stack is the run of such blocks from level 0
upwards; a gap ends it. A block that fell lies tilted, lower, or beside the column, so it is
not part of the stack, and the blocks above a fallen one are not either.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["TILT_LIMIT_DEG", "XY_TOLERANCE", "Z_TOLERANCE", "StackReading", "read_stack"]

#: Horizontal distance from the column's axis, in block sizes, a standing block may have.
XY_TOLERANCE = 0.4
#: Vertical distance from its level's centre, in block sizes, a standing block may have.
Z_TOLERANCE = 0.2
#: Largest tilt (degrees) of a standing block's vertical axis.
TILT_LIMIT_DEG = 10.0
_COS_TILT = math.cos(math.radians(TILT_LIMIT_DEG))


@dataclass(frozen=True)
class StackReading:
    """What the poses show at the target.

    Attributes:
        stack: block indices standing in the column, bottom first.
        tilt_deg: ``[4]`` tilt of every block's vertical axis (degrees).
        offset: ``[4]`` horizontal distance of every block's centre from the column (m).
    """

    stack: tuple[int, ...]
    tilt_deg: np.ndarray
    offset: np.ndarray


def read_stack(poses: np.ndarray, target: tuple[float, float], size: float) -> StackReading:
    """The stack standing at ``target``, from ``poses`` (``[4, 7]``: x, y, z, quaternion xyzw).

    Example:
        >>> poses = np.zeros((4, 7)); poses[:, 6] = 1.0            # upright blocks
        >>> poses[:, :3] = [[0.4, 0, 0.025], [0.4, 0, 0.075], [0.1, 0.3, 0.025], [0.4, 0.05, 0.025]]
        >>> read_stack(poses, (0.4, 0.0), 0.05).stack               # A, then B on A; C, D elsewhere
        (0, 1)
    """
    poses = np.asarray(poses, dtype=float)
    if poses.ndim != 2 or poses.shape[1] != 7:
        raise ValueError(f"poses must be [blocks, 7] (xyz + quaternion xyzw), got shape {poses.shape}")
    qx, qy = poses[:, 3], poses[:, 4]
    up = 1.0 - 2.0 * (qx * qx + qy * qy)  # the z-z entry of each block's rotation matrix
    tilt = np.degrees(np.arccos(np.clip(up, -1.0, 1.0)))
    offset = np.hypot(poses[:, 0] - target[0], poses[:, 1] - target[1])
    upright = (up >= _COS_TILT) & (offset <= XY_TOLERANCE * size)
    stack: list[int] = []
    level = 0
    while True:
        centre = (level + 0.5) * size
        here = [i for i in range(poses.shape[0])
                if upright[i] and abs(poses[i, 2] - centre) <= Z_TOLERANCE * size]
        if len(here) != 1:
            break
        stack.append(here[0])
        level += 1
    return StackReading(stack=tuple(stack), tilt_deg=tilt, offset=offset)
