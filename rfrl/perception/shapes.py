"""Procedural object categories built from primitive shapes (boxes, cylinders, spheres).

A category is a function ``make(rng) -> list[Part]``: every call draws a new instance with
random sizes, proportions and colours. :data:`TEST_CATEGORIES` are the paper's five query
categories (chair, kettle, carton, basin, basket); :data:`TRAIN_CATEGORIES` holds 34 others,
used only for training. Instances are scaled to fit a footprint radius of
:data:`MAX_RADIUS` and a height of :data:`MAX_HEIGHT` (metres), so an object stays inside
one maze cell and out of the views of the neighbouring cells.
"""

from __future__ import annotations

import colorsys
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

__all__ = ["CATEGORIES", "MAX_HEIGHT", "MAX_RADIUS", "TEST_CATEGORIES", "TRAIN_CATEGORIES", "Part", "make_instance"]

MAX_RADIUS = 0.3
MAX_HEIGHT = 0.6


@dataclass(frozen=True)
class Part:
    """One primitive of an object.

    Attributes:
        kind: ``"box"`` (``size`` = full extents x, y, z), ``"cylinder"`` (``size`` = radius,
            length, unused) or ``"sphere"`` (``size`` = radius, unused, unused).
        size: the dimensions (metres), see ``kind``.
        pos: the centre in the object frame (z up, the floor at z = 0).
        rpy: roll, pitch, yaw (radians).
        rgb: colour in [0, 1].
    """

    kind: str
    size: tuple[float, float, float]
    pos: tuple[float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rgb: tuple[float, float, float] = (0.5, 0.5, 0.5)

    def half_extents(self) -> np.ndarray:
        """Axis-aligned half extents of the part in its own frame."""
        if self.kind == "box":
            return np.asarray(self.size) / 2
        if self.kind == "cylinder":
            return np.array([self.size[0], self.size[0], self.size[1] / 2])
        return np.full(3, self.size[0])


Make = Callable[[np.random.Generator], list[Part]]


def _rot(rpy: tuple[float, float, float]) -> np.ndarray:
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _bounds(parts: list[Part]) -> tuple[float, float, float]:
    """(footprint radius about the z axis, lowest z, highest z) of the parts."""
    radius, low, high = 0.0, math.inf, -math.inf
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    for part in parts:
        corners = (signs * part.half_extents()) @ _rot(part.rpy).T + np.asarray(part.pos)
        radius = max(radius, float(np.hypot(corners[:, 0], corners[:, 1]).max()))
        low, high = min(low, float(corners[:, 2].min())), max(high, float(corners[:, 2].max()))
    return radius, low, high


def make_instance(make: Make, rng: np.random.Generator) -> list[Part]:
    """Draws one instance of a category, centred, standing on the floor and fitted to a cell."""
    parts = make(rng)
    radius, low, high = _bounds(parts)
    scale = min(MAX_RADIUS / max(radius, 1e-6), MAX_HEIGHT / max(high - low, 1e-6))
    scale *= rng.uniform(0.8, 1.0)
    out = []
    for p in parts:
        size = tuple(s * scale for s in p.size)
        pos = (p.pos[0] * scale, p.pos[1] * scale, (p.pos[2] - low) * scale)
        out.append(replace(p, size=size, pos=pos))  # type: ignore[arg-type]
    return out


# -- helpers ----------------------------------------------------------------------------
def _colour(rng: np.random.Generator) -> tuple[float, float, float]:
    h, s, v = rng.uniform(), rng.uniform(0.3, 0.9), rng.uniform(0.35, 0.95)
    return colorsys.hsv_to_rgb(h, s, v)


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _box(sx: float, sy: float, sz: float, x: float, y: float, z: float, rgb, rpy=(0.0, 0.0, 0.0)) -> Part:
    return Part("box", (sx, sy, sz), (x, y, z), rpy, rgb)


def _cyl(r: float, h: float, x: float, y: float, z: float, rgb, rpy=(0.0, 0.0, 0.0)) -> Part:
    return Part("cylinder", (r, h, 0.0), (x, y, z), rpy, rgb)


def _sph(r: float, x: float, y: float, z: float, rgb) -> Part:
    return Part("sphere", (r, 0.0, 0.0), (x, y, z), (0.0, 0.0, 0.0), rgb)


def _ring(radius: float, height: float, z: float, thick: float, rgb, n: int = 10) -> list[Part]:
    """An open polygonal wall (a container's side) of ``n`` boxes."""
    side = 2 * radius * math.tan(math.pi / n) + thick
    return [
        _box(side, thick, height, radius * math.cos(t), radius * math.sin(t), z, rgb, (0.0, 0.0, t + math.pi / 2))
        for t in (2 * math.pi * k / n for k in range(n))
    ]


def _arch(span: float, rise: float, z0: float, thick: float, rgb, n: int = 7, axis: float = 0.0) -> list[Part]:
    """A half-ellipse arch in the vertical plane at yaw ``axis`` (a handle)."""
    pts = [(span / 2 * math.cos(math.pi * k / n), z0 + rise * math.sin(math.pi * k / n)) for k in range(n + 1)]
    parts = []
    for (x0, h0), (x1, h1) in itertools.pairwise(pts):
        length = math.hypot(x1 - x0, h1 - h0) + thick
        pitch = -math.atan2(h1 - h0, x1 - x0)
        cx, cz = (x0 + x1) / 2, (h0 + h1) / 2
        parts.append(_box(length, thick, thick, cx * math.cos(axis), cx * math.sin(axis), cz, rgb, (0.0, pitch, axis)))
    return parts


def _legs(w: float, d: float, h: float, t: float, rgb, round_: bool) -> list[Part]:
    out = []
    for sx in (-1, 1):
        for sy in (-1, 1):
            x, y = sx * (w / 2 - t), sy * (d / 2 - t)
            out.append(_cyl(t / 2, h, x, y, h / 2, rgb) if round_ else _box(t, t, h, x, y, h / 2, rgb))
    return out


# -- the paper's five test categories -----------------------------------------------------
def chair(rng: np.random.Generator) -> list[Part]:
    w, d, hs, hb = _u(rng, 0.4, 0.5), _u(rng, 0.4, 0.5), _u(rng, 0.35, 0.5), _u(rng, 0.3, 0.5)
    t, c, c2 = _u(rng, 0.03, 0.05), _colour(rng), _colour(rng)
    parts = _legs(w, d, hs, t, c, bool(rng.integers(2)))
    parts.append(_box(w, d, t, 0, 0, hs, c2))
    parts.append(_box(t, d, hb, -w / 2 + t / 2, 0, hs + hb / 2, c2))
    return parts


def kettle(rng: np.random.Generator) -> list[Part]:
    r, h, c, c2 = _u(rng, 0.14, 0.2), _u(rng, 0.2, 0.32), _colour(rng), _colour(rng)
    parts = [_cyl(r, h, 0, 0, h / 2, c), _cyl(r * 0.7, 0.03, 0, 0, h + 0.015, c2), _sph(0.03, 0, 0, h + 0.045, c2)]
    sl = _u(rng, 0.12, 0.2)
    parts.append(_cyl(0.025, sl, r + sl * 0.35, 0, h * 0.55, c, (0.0, math.radians(50), 0.0)))
    parts += _arch(r * 1.4, _u(rng, 0.1, 0.16), h + 0.02, 0.03, c2)
    return parts


def carton(rng: np.random.Generator) -> list[Part]:
    w, d, h, c, c2 = _u(rng, 0.18, 0.3), _u(rng, 0.18, 0.3), _u(rng, 0.35, 0.6), _colour(rng), _colour(rng)
    roof = _u(rng, 0.08, 0.14)
    ang = math.atan2(roof, w / 2)
    slant = math.hypot(roof, w / 2)
    parts = [_box(w, d, h, 0, 0, h / 2, c)]
    for s in (-1, 1):
        parts.append(_box(slant, d, 0.015, s * w / 4, 0, h + roof / 2, c, (0.0, s * ang, 0.0)))
    parts.append(_box(0.02, d, 0.05, 0, 0, h + roof + 0.02, c2))
    return parts


def basin(rng: np.random.Generator) -> list[Part]:
    r, wall, c, c2 = _u(rng, 0.25, 0.32), _u(rng, 0.08, 0.14), _colour(rng), _colour(rng)
    stand = _u(rng, 0.0, 0.25) if rng.uniform() < 0.5 else 0.0
    parts = [_cyl(r, 0.03, 0, 0, stand + 0.015, c)]
    parts += _ring(r, wall, stand + wall / 2, 0.03, c, n=12)
    if stand > 0:
        parts.append(_cyl(r * 0.3, stand, 0, 0, stand / 2, c2))
    return parts


def basket(rng: np.random.Generator) -> list[Part]:
    r, wall, c, c2 = _u(rng, 0.18, 0.26), _u(rng, 0.15, 0.25), _colour(rng), _colour(rng)
    parts = [_cyl(r, 0.03, 0, 0, 0.015, c)]
    parts += _ring(r, wall, wall / 2, 0.025, c, n=8)
    parts += _arch(2 * r, _u(rng, 0.15, 0.3), wall, 0.03, c2, axis=_u(rng, 0, math.pi))
    return parts


# -- 34 training categories ---------------------------------------------------------------
def table(rng: np.random.Generator) -> list[Part]:
    w, d, h, t, c = _u(rng, 0.5, 0.7), _u(rng, 0.4, 0.6), _u(rng, 0.3, 0.5), _u(rng, 0.03, 0.06), _colour(rng)
    return [*_legs(w, d, h, t, c, bool(rng.integers(2))), _box(w, d, 0.04, 0, 0, h, _colour(rng))]


def stool(rng: np.random.Generator) -> list[Part]:
    r, h, c = _u(rng, 0.15, 0.22), _u(rng, 0.35, 0.55), _colour(rng)
    return [_cyl(r, 0.05, 0, 0, h, _colour(rng)), _cyl(0.03, h, 0, 0, h / 2, c), _cyl(r * 0.8, 0.03, 0, 0, 0.015, c)]


def bench(rng: np.random.Generator) -> list[Part]:
    w, d, h, c = _u(rng, 0.7, 0.9), _u(rng, 0.2, 0.3), _u(rng, 0.2, 0.3), _colour(rng)
    return [_box(w, d, 0.04, 0, 0, h, c), _box(0.05, d, h, -w / 2 + 0.05, 0, h / 2, c), _box(0.05, d, h, w / 2 - 0.05, 0, h / 2, c)]


def bed(rng: np.random.Generator) -> list[Part]:
    w, d, h, c = _u(rng, 0.4, 0.5), _u(rng, 0.7, 0.9), _u(rng, 0.12, 0.2), _colour(rng)
    return [_box(w, d, h, 0, 0, h / 2, c), _box(w, 0.05, h * 2.5, 0, -d / 2, h * 1.25, _colour(rng)), _box(w * 0.7, 0.15, 0.06, 0, -d / 2 + 0.12, h + 0.03, _colour(rng))]


def sofa(rng: np.random.Generator) -> list[Part]:
    w, d, h, c = _u(rng, 0.7, 0.9), _u(rng, 0.35, 0.45), _u(rng, 0.15, 0.22), _colour(rng)
    return [_box(w, d, h, 0, 0, h / 2, c), _box(w, 0.1, h * 2.2, 0, -d / 2, h * 1.1, c),
            _box(0.1, d, h * 1.6, -w / 2, 0, h * 0.8, c), _box(0.1, d, h * 1.6, w / 2, 0, h * 0.8, c)]


def shelf(rng: np.random.Generator) -> list[Part]:
    w, d, h, n, c = _u(rng, 0.4, 0.6), _u(rng, 0.15, 0.25), _u(rng, 0.6, 0.9), int(rng.integers(3, 6)), _colour(rng)
    parts = [_box(0.03, d, h, -w / 2, 0, h / 2, c), _box(0.03, d, h, w / 2, 0, h / 2, c)]
    parts += [_box(w, d, 0.03, 0, 0, h * k / (n - 1) + 0.015, c) for k in range(n)]
    return parts


def cabinet(rng: np.random.Generator) -> list[Part]:
    w, d, h, c = _u(rng, 0.3, 0.5), _u(rng, 0.3, 0.4), _u(rng, 0.5, 0.8), _colour(rng)
    return [_box(w, d, h, 0, 0, h / 2, c), _sph(0.03, w / 2 + 0.02, 0.05, h * 0.6, _colour(rng)),
            _sph(0.03, w / 2 + 0.02, -0.05, h * 0.6, _colour(rng)), _box(0.02, d, 0.02, w / 2, 0, h * 0.3, _colour(rng))]


def lamp(rng: np.random.Generator) -> list[Part]:
    h, r, c = _u(rng, 0.5, 0.8), _u(rng, 0.12, 0.2), _colour(rng)
    return [_cyl(0.12, 0.03, 0, 0, 0.015, c), _cyl(0.015, h, 0, 0, h / 2, c), _cyl(r, r * 1.2, 0, 0, h, _colour(rng))]


def tree(rng: np.random.Generator) -> list[Part]:
    h, r = _u(rng, 0.2, 0.4), _u(rng, 0.15, 0.3)
    return [_cyl(0.04, h, 0, 0, h / 2, _colour(rng)), _sph(r, 0, 0, h + r * 0.8, _colour(rng))]


def pine(rng: np.random.Generator) -> list[Part]:
    n, c = int(rng.integers(3, 5)), _colour(rng)
    parts, z = [_cyl(0.04, 0.15, 0, 0, 0.075, _colour(rng))], 0.15
    for k in range(n):
        r, h = 0.3 * (1 - k / (n + 1)), 0.12
        parts.append(_cyl(r, h, 0, 0, z + h / 2, c))
        z += h
    return parts


def snowman(rng: np.random.Generator) -> list[Part]:
    r1, c = _u(rng, 0.14, 0.2), _colour(rng)
    r2, r3 = r1 * _u(rng, 0.6, 0.8), r1 * _u(rng, 0.4, 0.55)
    return [_sph(r1, 0, 0, r1, c), _sph(r2, 0, 0, 2 * r1 + r2 * 0.8, c), _sph(r3, 0, 0, 2 * r1 + 1.6 * r2 + r3 * 0.8, c),
            _cyl(r3 * 0.8, r3, 0, 0, 2 * r1 + 1.6 * r2 + 1.9 * r3, _colour(rng))]


def mushroom(rng: np.random.Generator) -> list[Part]:
    h, r = _u(rng, 0.15, 0.35), _u(rng, 0.2, 0.3)
    return [_cyl(_u(rng, 0.04, 0.08), h, 0, 0, h / 2, _colour(rng)), _cyl(r, 0.06, 0, 0, h, _colour(rng)), _sph(r * 0.6, 0, 0, h + 0.03, _colour(rng))]


def dumbbell(rng: np.random.Generator) -> list[Part]:
    l, r, c = _u(rng, 0.4, 0.6), _u(rng, 0.08, 0.14), _colour(rng)
    side = (math.pi / 2, 0.0, 0.0)
    return [_cyl(0.03, l, 0, 0, r, c, side), _cyl(r, 0.08, 0, l / 2, r, _colour(rng), side), _cyl(r, 0.08, 0, -l / 2, r, _colour(rng), side)]


def barrel(rng: np.random.Generator) -> list[Part]:
    r, h, c = _u(rng, 0.15, 0.25), _u(rng, 0.3, 0.5), _colour(rng)
    c2 = _colour(rng)
    return [_cyl(r, h, 0, 0, h / 2, c), _cyl(r * 1.05, 0.03, 0, 0, h * 0.2, c2), _cyl(r * 1.05, 0.03, 0, 0, h * 0.8, c2)]


def pillar(rng: np.random.Generator) -> list[Part]:
    r, h, c = _u(rng, 0.05, 0.1), _u(rng, 0.5, 0.8), _colour(rng)
    return [_box(0.3, 0.3, 0.05, 0, 0, 0.025, c), _cyl(r, h, 0, 0, h / 2, c), _box(0.25, 0.25, 0.05, 0, 0, h, c)]


def cross(rng: np.random.Generator) -> list[Part]:
    h, t, c = _u(rng, 0.5, 0.8), _u(rng, 0.05, 0.1), _colour(rng)
    return [_box(t, t, h, 0, 0, h / 2, c), _box(h * 0.6, t, t, 0, 0, h * 0.7, c)]


def arch(rng: np.random.Generator) -> list[Part]:
    w, h, t, c = _u(rng, 0.5, 0.7), _u(rng, 0.4, 0.6), _u(rng, 0.06, 0.1), _colour(rng)
    return [_box(t, t, h, -w / 2, 0, h / 2, c), _box(t, t, h, w / 2, 0, h / 2, c), _box(w + t, t, t, 0, 0, h, _colour(rng))]


def stairs(rng: np.random.Generator) -> list[Part]:
    n, w, c = int(rng.integers(3, 6)), _u(rng, 0.3, 0.5), _colour(rng)
    step = 0.6 / n
    return [_box(w, step, step * (k + 1), 0, -0.3 + step * (k + 0.5), step * (k + 1) / 2, c) for k in range(n)]


def pyramid(rng: np.random.Generator) -> list[Part]:
    n, c = int(rng.integers(3, 6)), _colour(rng)
    return [_box(0.6 * (1 - k / n), 0.6 * (1 - k / n), 0.1, 0, 0, 0.05 + 0.1 * k, c) for k in range(n)]


def lblock(rng: np.random.Generator) -> list[Part]:
    a, b, t, c = _u(rng, 0.4, 0.6), _u(rng, 0.3, 0.6), _u(rng, 0.1, 0.2), _colour(rng)
    return [_box(a, t, t, a / 2 - t / 2, 0, t / 2, c), _box(t, t, b, 0, 0, b / 2, c)]


def tblock(rng: np.random.Generator) -> list[Part]:
    a, b, t, c = _u(rng, 0.4, 0.6), _u(rng, 0.3, 0.6), _u(rng, 0.08, 0.15), _colour(rng)
    return [_box(t, t, b, 0, 0, b / 2, c), _box(a, t, t, 0, 0, b + t / 2, c)]


def car(rng: np.random.Generator) -> list[Part]:
    l, w, h, c = _u(rng, 0.6, 0.8), _u(rng, 0.3, 0.4), _u(rng, 0.1, 0.16), _colour(rng)
    wr, side = _u(rng, 0.06, 0.09), (math.pi / 2, 0.0, 0.0)
    parts = [_box(l, w, h, 0, 0, wr + h / 2, c), _box(l * 0.5, w * 0.9, h * 0.8, -l * 0.05, 0, wr + h * 1.4, _colour(rng))]
    parts += [_cyl(wr, 0.05, sx * l * 0.32, sy * w / 2, wr, (0.1, 0.1, 0.1), side) for sx in (-1, 1) for sy in (-1, 1)]
    return parts


def truck(rng: np.random.Generator) -> list[Part]:
    l, w, c = _u(rng, 0.7, 0.9), _u(rng, 0.3, 0.4), _colour(rng)
    side = (math.pi / 2, 0.0, 0.0)
    parts = [_box(l * 0.65, w, 0.3, -l * 0.15, 0, 0.25, c), _box(l * 0.25, w, 0.2, l * 0.35, 0, 0.2, _colour(rng))]
    parts += [_cyl(0.08, 0.05, x, sy * w / 2, 0.08, (0.1, 0.1, 0.1), side) for x in (-l * 0.35, l * 0.35) for sy in (-1, 1)]
    return parts


def rocket(rng: np.random.Generator) -> list[Part]:
    r, h, c = _u(rng, 0.06, 0.1), _u(rng, 0.4, 0.6), _colour(rng)
    parts = [_cyl(r, h, 0, 0, h / 2 + 0.1, c), _sph(r, 0, 0, h + 0.1, _colour(rng))]
    parts += [_box(0.02, 0.15, 0.15, 0, 0, 0.08, _colour(rng), (0.0, 0.0, t)) for t in (0.0, math.pi / 2)]
    return parts


def tower(rng: np.random.Generator) -> list[Part]:
    n, c = int(rng.integers(3, 6)), _colour(rng)
    parts, z = [], 0.0
    for _ in range(n):
        r, h = _u(rng, 0.08, 0.25), _u(rng, 0.08, 0.15)
        parts.append(_cyl(r, h, 0, 0, z + h / 2, c if rng.uniform() < 0.5 else _colour(rng)))
        z += h
    return parts


def fence(rng: np.random.Generator) -> list[Part]:
    n, w, h, c = int(rng.integers(3, 6)), _u(rng, 0.6, 0.8), _u(rng, 0.3, 0.5), _colour(rng)
    parts = [_box(0.04, 0.04, h, -w / 2 + w * k / (n - 1), 0, h / 2, c) for k in range(n)]
    parts += [_box(w, 0.03, 0.05, 0, 0.03, h * f, _colour(rng)) for f in (0.35, 0.8)]
    return parts


def ladder(rng: np.random.Generator) -> list[Part]:
    w, h, n, c = _u(rng, 0.25, 0.4), _u(rng, 0.6, 0.9), int(rng.integers(4, 7)), _colour(rng)
    parts = [_box(0.03, 0.03, h, sx * w / 2, 0, h / 2, c) for sx in (-1, 1)]
    parts += [_box(w, 0.025, 0.025, 0, 0, h * (k + 0.5) / n, c) for k in range(n)]
    return parts


def bottle(rng: np.random.Generator) -> list[Part]:
    r, h, c = _u(rng, 0.06, 0.1), _u(rng, 0.3, 0.45), _colour(rng)
    return [_cyl(r, h, 0, 0, h / 2, c), _cyl(r * 0.4, h * 0.35, 0, 0, h + h * 0.17, c), _cyl(r * 0.45, 0.03, 0, 0, h * 1.36, _colour(rng))]


def mug(rng: np.random.Generator) -> list[Part]:
    r, h, c = _u(rng, 0.1, 0.15), _u(rng, 0.15, 0.25), _colour(rng)
    return [_cyl(r, h, 0, 0, h / 2, c), _box(0.03, 0.03, h * 0.7, r + 0.07, 0, h / 2, c),
            _box(0.08, 0.03, 0.03, r + 0.04, 0, h * 0.85, c), _box(0.08, 0.03, 0.03, r + 0.04, 0, h * 0.15, c)]


def traffic_cone(rng: np.random.Generator) -> list[Part]:
    n, c = 5, _colour(rng)
    parts = [_box(0.3, 0.3, 0.03, 0, 0, 0.015, _colour(rng))]
    parts += [_cyl(0.12 * (1 - k / n) + 0.02, 0.1, 0, 0, 0.08 + 0.1 * k, c if k % 2 == 0 else (0.95, 0.95, 0.95)) for k in range(n)]
    return parts


def hydrant(rng: np.random.Generator) -> list[Part]:
    r, h, c = _u(rng, 0.07, 0.1), _u(rng, 0.3, 0.45), _colour(rng)
    side = (0.0, math.pi / 2, 0.0)
    return [_cyl(r, h, 0, 0, h / 2, c), _sph(r, 0, 0, h, c), _cyl(0.04, r * 3, 0, 0, h * 0.65, c, side), _cyl(r * 1.3, 0.04, 0, 0, 0.02, c)]


def mailbox(rng: np.random.Generator) -> list[Part]:
    h, c = _u(rng, 0.35, 0.55), _colour(rng)
    return [_box(0.04, 0.04, h, 0, 0, h / 2, _colour(rng)), _box(0.2, 0.35, 0.16, 0, 0, h + 0.08, c),
            _box(0.02, 0.03, 0.1, 0.11, 0.1, h + 0.15, (0.9, 0.1, 0.1))]


def signpost(rng: np.random.Generator) -> list[Part]:
    h, w, c = _u(rng, 0.4, 0.6), _u(rng, 0.3, 0.5), _colour(rng)
    return [_cyl(0.02, h, 0, 0, h / 2, (0.5, 0.5, 0.5)), _box(0.02, w, w * 0.6, 0, 0, h + w * 0.3, c)]


def hourglass(rng: np.random.Generator) -> list[Part]:
    r, h, c = _u(rng, 0.12, 0.2), _u(rng, 0.4, 0.6), _colour(rng)
    return [_cyl(r, 0.03, 0, 0, 0.015, c), _cyl(r, 0.03, 0, 0, h, c), _sph(r * 0.7, 0, 0, h * 0.27, _colour(rng)),
            _sph(r * 0.7, 0, 0, h * 0.73, _colour(rng)), _cyl(0.02, h, r * 0.9, 0, h / 2, c), _cyl(0.02, h, -r * 0.9, 0, h / 2, c)]


def wheel(rng: np.random.Generator) -> list[Part]:
    r, n, c = _u(rng, 0.2, 0.28), 12, _colour(rng)
    parts = [_sph(0.04, r * math.cos(2 * math.pi * k / n), 0, r + 0.04 + r * math.sin(2 * math.pi * k / n), c) for k in range(n)]
    return [*parts, _box(0.2, 0.15, 0.03, 0, 0, 0.015, _colour(rng))]


def robot(rng: np.random.Generator) -> list[Part]:
    w, h, c = _u(rng, 0.2, 0.3), _u(rng, 0.2, 0.3), _colour(rng)
    return [_box(0.05, 0.05, 0.2, -w / 4, 0, 0.1, c), _box(0.05, 0.05, 0.2, w / 4, 0, 0.1, c), _box(w, w * 0.6, h, 0, 0, 0.2 + h / 2, c),
            _box(w * 0.6, w * 0.5, w * 0.5, 0, 0, 0.2 + h + w * 0.25, _colour(rng)), _box(w * 1.6, 0.04, 0.04, 0, 0, 0.2 + h * 0.8, c)]


def tent(rng: np.random.Generator) -> list[Part]:
    w, d, h, c = _u(rng, 0.4, 0.6), _u(rng, 0.4, 0.6), _u(rng, 0.25, 0.4), _colour(rng)
    ang, slant = math.atan2(h, w / 2), math.hypot(h, w / 2)
    return [_box(slant, d, 0.02, s * w / 4, 0, h / 2, c, (0.0, s * ang, 0.0)) for s in (-1, 1)]


def duck(rng: np.random.Generator) -> list[Part]:
    r, c = _u(rng, 0.15, 0.2), _colour(rng)
    return [_sph(r, 0, 0, r, c), _sph(r * 0.55, r * 0.7, 0, r * 2, c), _box(0.1, 0.05, 0.03, r * 0.7 + r * 0.6, 0, r * 2, (0.95, 0.6, 0.1))]


def goalpost(rng: np.random.Generator) -> list[Part]:
    w, h, c = _u(rng, 0.6, 0.8), _u(rng, 0.3, 0.45), (0.95, 0.95, 0.95)
    return [_cyl(0.02, h, -w / 2, 0, h / 2, c), _cyl(0.02, h, w / 2, 0, h / 2, c), _cyl(0.02, w, 0, 0, h, c, (0.0, math.pi / 2, 0.0)),
            _box(w, 0.2, 0.01, 0, -0.1, 0.005, _colour(rng))]


def lollipop(rng: np.random.Generator) -> list[Part]:
    h, r = _u(rng, 0.35, 0.55), _u(rng, 0.08, 0.14)
    return [_cyl(0.015, h, 0, 0, h / 2, (0.9, 0.9, 0.9)), _cyl(r, 0.04, 0, 0, h + r, _colour(rng), (math.pi / 2, 0.0, 0.0))]


TEST_CATEGORIES: dict[str, Make] = {"chair": chair, "kettle": kettle, "carton": carton, "basin": basin, "basket": basket}
TRAIN_CATEGORIES: dict[str, Make] = {
    f.__name__: f for f in (
        table, stool, bench, bed, sofa, shelf, cabinet, lamp, tree, pine, snowman, mushroom, dumbbell, barrel,
        pillar, cross, arch, stairs, pyramid, lblock, tblock, car, truck, rocket, tower, fence, ladder, bottle,
        mug, traffic_cone, hydrant, mailbox, signpost, hourglass, wheel, robot, tent, duck, goalpost, lollipop,
    )
}
CATEGORIES: dict[str, Make] = {**TRAIN_CATEGORIES, **TEST_CATEGORIES}
