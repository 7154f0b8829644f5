"""PyBullet scenes rendered on the CPU (``ER_TINY_RENDERER``): objects on a floor, seen from four sides.

The robot's camera sits in its cell, :data:`CAMERA_BACK` metres (horizontally) from the centre
of the cell it looks at, :data:`CAMERA_HEIGHT` above the floor, aimed at that centre at
:data:`TARGET_HEIGHT`. Its field of view (:data:`FOV` degrees) and far plane (:data:`FAR`) are
chosen so that only the looked-at cell is in range: objects in the cells beyond it or beside
it are clipped (an object fits a footprint of radius 0.3, see :mod:`rfrl.perception.shapes`).
Directions are the maze's actions: 0 north (+y), 1 south (-y), 2 east (+x), 3 west (-x).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Sequence
from typing import Self

import numpy as np

from rfrl.perception.shapes import Part

__all__ = ["CAMERA_BACK", "CAMERA_HEIGHT", "DIRECTIONS", "FAR", "FLOOR_RGB", "FOV", "TARGET_HEIGHT", "Scene"]

CAMERA_BACK = 1.3
CAMERA_HEIGHT = 0.5
TARGET_HEIGHT = 0.3
FOV = 40.0
NEAR = 0.1
FAR = 1.8
FLOOR_RGB = (0.55, 0.55, 0.5)
#: unit vectors (x, y) of the directions N, S, E, W
DIRECTIONS: tuple[tuple[int, int], ...] = ((0, 1), (0, -1), (1, 0), (-1, 0))


def _pybullet():  # imported lazily: pybullet is the optional "sim" extra
    try:
        import pybullet
    except ImportError as err:  # pragma: no cover - pybullet is installed in development
        raise ImportError("rfrl.perception renders with PyBullet: pip install 'rfrl[sim]'") from err
    return pybullet


class Scene:
    """A PyBullet ``DIRECT`` client holding a floor and objects, rendered from a robot's camera.

    Args:
        image_size: side of the square RGB images (pixels).

    Keyword Args:
        light: ``(x, y, z)`` light direction of the tiny renderer (``None``: its default).

    Example:
        >>> from rfrl.perception.shapes import Part
        >>> with Scene(24) as scene:
        ...     scene.add_floor((-1.5, -1.5), (1.5, 1.5))
        ...     _ = scene.add_object([Part("box", (0.3, 0.3, 0.4), (0.0, 0.0, 0.2))], (0.0, 0.0))
        ...     scene.view((0.0, -1.0), 0).shape
        (24, 24, 3)
    """

    def __init__(self, image_size: int, *, light: Sequence[float] | None = None) -> None:
        if not isinstance(image_size, int) or image_size < 8:
            raise ValueError(f"image_size must be an integer >= 8, got {image_size!r}")
        self.p = _pybullet()
        self.image_size = image_size
        self.light = None if light is None else [float(v) for v in light]
        self.client = self.p.connect(self.p.DIRECT)
        self._proj = self.p.computeProjectionMatrixFOV(FOV, 1.0, NEAR, FAR, physicsClientId=self.client)
        self._bodies: list[int] = []
        self._floors: list[int] = []

    # -- building -----------------------------------------------------------------------
    def add_floor(self, low: tuple[float, float], high: tuple[float, float], rgb: Sequence[float] = FLOOR_RGB) -> None:
        """A floor slab (top at z = 0) covering the rectangle ``low``-``high`` (x, y)."""
        p = self.p
        half = [(high[0] - low[0]) / 2, (high[1] - low[1]) / 2, 0.01]
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[*rgb, 1.0], physicsClientId=self.client)
        centre = [(high[0] + low[0]) / 2, (high[1] + low[1]) / 2, -0.01]
        self._floors.append(p.createMultiBody(0, -1, vis, centre, physicsClientId=self.client))

    def add_object(self, parts: Sequence[Part], xy: tuple[float, float], yaw: float = 0.0) -> list[int]:
        """Places an object (its parts) at floor position ``xy``, turned by ``yaw``; returns its bodies."""
        p, cid = self.p, self.client
        q_yaw = p.getQuaternionFromEuler([0.0, 0.0, yaw])
        c, s = math.cos(yaw), math.sin(yaw)
        ids = []
        for part in parts:
            if part.kind == "box":
                vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[v / 2 for v in part.size], rgbaColor=[*part.rgb, 1.0], physicsClientId=cid)
            elif part.kind == "cylinder":
                vis = p.createVisualShape(p.GEOM_CYLINDER, radius=part.size[0], length=part.size[1], rgbaColor=[*part.rgb, 1.0], physicsClientId=cid)
            elif part.kind == "sphere":
                vis = p.createVisualShape(p.GEOM_SPHERE, radius=part.size[0], rgbaColor=[*part.rgb, 1.0], physicsClientId=cid)
            else:
                raise ValueError(f"unknown part kind {part.kind!r}; use box, cylinder or sphere")
            x, y, z = part.pos
            pos = [xy[0] + c * x - s * y, xy[1] + s * x + c * y, z]
            _, orn = p.multiplyTransforms([0, 0, 0], q_yaw, [0, 0, 0], p.getQuaternionFromEuler(part.rpy))
            ids.append(p.createMultiBody(0, -1, vis, pos, orn, physicsClientId=cid))
        self._bodies.extend(ids)
        return ids

    def clear_objects(self) -> None:
        """Removes every object (the floors stay)."""
        for body in self._bodies:
            self.p.removeBody(body, physicsClientId=self.client)
        self._bodies.clear()

    def clear(self) -> None:
        """Removes every object and floor."""
        self.clear_objects()
        for body in self._floors:
            self.p.removeBody(body, physicsClientId=self.client)
        self._floors.clear()

    # -- rendering ----------------------------------------------------------------------
    def view(self, cell_xy: tuple[float, float], direction: int) -> np.ndarray:
        """``[H, W, 3]`` uint8: the camera looking in ``direction`` at the cell centred at ``cell_xy``."""
        if direction not in range(4):
            raise ValueError(f"direction must be 0..3 (N, S, E, W), got {direction!r}")
        dx, dy = DIRECTIONS[direction]
        eye = [cell_xy[0] - dx * CAMERA_BACK, cell_xy[1] - dy * CAMERA_BACK, CAMERA_HEIGHT]
        view = self.p.computeViewMatrix(eye, [cell_xy[0], cell_xy[1], TARGET_HEIGHT], [0, 0, 1], physicsClientId=self.client)
        kwargs = {} if self.light is None else {"lightDirection": self.light}
        _, _, rgba, _, _ = self.p.getCameraImage(
            self.image_size, self.image_size, view, self._proj, renderer=self.p.ER_TINY_RENDERER,
            physicsClientId=self.client, **kwargs,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(self.image_size, self.image_size, 4)[..., :3].copy()

    def views(self, cell_xy: tuple[float, float]) -> np.ndarray:
        """``[4, H, W, 3]``: the cell at ``cell_xy`` seen from its four sides (looking N, S, E, W)."""
        return np.stack([self.view(cell_xy, d) for d in range(4)])

    # -- lifetime -----------------------------------------------------------------------
    def close(self) -> None:
        """Disconnects the PyBullet client (idempotent)."""
        if self.client is not None and self.client >= 0:
            self.p.disconnect(physicsClientId=self.client)
            self.client = -1

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort at interpreter exit
        with contextlib.suppress(Exception):  # pybullet may already be torn down
            self.close()
