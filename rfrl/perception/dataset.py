"""Few-shot image data the project makes itself: rendered object categories and empty-floor views.

A split holds ``images[C, I, V, H, W, 3]`` (uint8: categories, instances, the four views) and
``negatives[M, H, W, 3]`` (views with no obstacle in range: empty floor, and the void past the
maze's edge). :func:`generate` renders the three splits with PyBullet and caches each as a
compressed ``.npz``: ``train`` (the training categories), ``val`` (new instances of the
training categories, for calibration) and ``test`` (the five held-out categories). Every
instance is drawn from its own seed ``(seed, split, category, instance)``, so a split is the
same whatever else is generated.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from rfrl.perception.render import FLOOR_RGB, Scene
from rfrl.perception.shapes import (
    TEST_CATEGORIES,
    TRAIN_CATEGORIES,
    Part,
    make_instance,
)

__all__ = [
    "DATA_VERSION",
    "SPLIT_SIZES",
    "FewShotSplit",
    "default_cache_dir",
    "generate",
    "instance",
    "load_split",
    "render_instances",
    "render_split",
    "sample_episode",
    "split_path",
    "to_float",
]

DATA_VERSION = 2
_SPLIT_IDS = {"train": 1, "val": 2, "test": 3}


def default_cache_dir() -> Path:
    """``$RFRL_CACHE/perception`` or ``~/.cache/rfrl/perception`` (``$XDG_CACHE_HOME`` honoured)."""
    if os.environ.get("RFRL_CACHE"):
        return Path(os.environ["RFRL_CACHE"]) / "perception"
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "rfrl" / "perception"


@dataclass
class FewShotSplit:
    """Images of object categories seen from four sides, plus views with no obstacle.

    Attributes:
        names: the category names (``C``).
        images: ``[C, I, 4, H, W, 3]`` uint8 (views looking N, S, E, W).
        negatives: ``[M, H, W, 3]`` uint8 views of empty floor or of nothing (past the edge).
    """

    names: tuple[str, ...]
    images: np.ndarray
    negatives: np.ndarray

    def __post_init__(self) -> None:
        if self.images.ndim != 6 or self.images.shape[-1] != 3 or self.images.dtype != np.uint8:
            raise ValueError(f"images must be uint8 [C, I, V, H, W, 3], got {self.images.dtype} {self.images.shape}")
        if len(self.names) != self.images.shape[0]:
            raise ValueError(f"{len(self.names)} names for {self.images.shape[0]} categories")
        if self.negatives.ndim != 4 or self.negatives.shape[1:] != self.images.shape[3:]:
            raise ValueError(f"negatives must be [M, H, W, 3] like the images, got {self.negatives.shape}")

    @property
    def image_size(self) -> int:
        return int(self.images.shape[3])

    def save(self, path: str | Path) -> Path:
        """Writes the split as one compressed ``.npz``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, names=np.array(self.names), images=self.images, negatives=self.negatives, version=DATA_VERSION)
        return path

    @classmethod
    def load(cls, path: str | Path) -> FewShotSplit:
        """Reads a split written by :meth:`save`."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no few-shot split at {str(path)!r}; create it with `rfrl perception generate`")
        with np.load(path, allow_pickle=False) as data:
            if int(data["version"]) != DATA_VERSION:
                raise ValueError(f"{path} holds data version {int(data['version'])}, rfrl expects {DATA_VERSION}; regenerate it")
            return cls(tuple(str(n) for n in data["names"]), data["images"], data["negatives"])


def _jitter_light(rng: np.random.Generator) -> list[float]:
    return [float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)), float(rng.uniform(0.8, 1.5))]


def _floor_rgb(rng: np.random.Generator) -> tuple[float, float, float]:
    return tuple(float(np.clip(c + rng.uniform(-0.06, 0.06), 0, 1)) for c in FLOOR_RGB)  # type: ignore[return-value]


def _add_floor(scene: Scene, rng: np.random.Generator) -> None:
    """A 3 x 3-cell floor around the origin; in one scene of three it ends at an edge of the
    centre cell on one side (the views from a maze's border cells)."""
    low, high = [-1.5, -1.5], [1.5, 1.5]
    if rng.uniform() < 1 / 3:
        axis = int(rng.integers(2))
        if rng.uniform() < 0.5:
            low[axis] = -0.5
        else:
            high[axis] = 0.5
    scene.add_floor((low[0], low[1]), (high[0], high[1]), _floor_rgb(rng))


def instance(split: str, category: int, index: int, *, seed: int = 0) -> tuple[list[Part], list[float], float, np.random.Generator]:
    """``(parts, light, yaw, rng)`` of instance ``index`` of a split's ``category`` (its own seed;
    ``rng`` continues the instance's stream, for its floor)."""
    cats = TEST_CATEGORIES if split == "test" else TRAIN_CATEGORIES
    rng = np.random.default_rng([seed, _SPLIT_IDS[split], category, index])
    parts = make_instance(list(cats.values())[category], rng)
    return parts, _jitter_light(rng), float(rng.uniform(0, 2 * np.pi)), rng


def render_instances(scene: Scene, split: str, category: int, indices: Sequence[int], *, seed: int = 0) -> np.ndarray:
    """``[len(indices), 4, H, W, 3]``: the four views of the given instances of a category."""
    out = np.empty((len(indices), 4, scene.image_size, scene.image_size, 3), dtype=np.uint8)
    for n, i in enumerate(indices):
        parts, light, yaw, rng = instance(split, category, i, seed=seed)
        scene.clear()
        scene.light = light
        _add_floor(scene, rng)
        scene.add_object(parts, (0.0, 0.0), yaw)
        out[n] = scene.views((0.0, 0.0))
    return out


def render_split(split: str, *, instances: int, negatives: int, image_size: int, seed: int = 0) -> FewShotSplit:
    """Renders one split: ``instances`` objects per category and ``negatives`` no-obstacle views."""
    if split not in _SPLIT_IDS:
        raise ValueError(f"unknown split {split!r}; use one of {sorted(_SPLIT_IDS)}")
    if instances < 1 or negatives < 0:
        raise ValueError(f"need instances >= 1 and negatives >= 0, got {instances} and {negatives}")
    cats = TEST_CATEGORIES if split == "test" else TRAIN_CATEGORIES
    sid = _SPLIT_IDS[split]
    neg = np.empty((negatives, image_size, image_size, 3), dtype=np.uint8)
    with Scene(image_size) as scene:
        images = np.stack([render_instances(scene, split, c, range(instances), seed=seed) for c in range(len(cats))])
        for m in range(negatives):
            rng = np.random.default_rng([seed, sid, 1000, m])
            scene.clear()
            scene.light = _jitter_light(rng)
            if m % 8 != 7:  # one in eight: the void past the maze's edge
                _add_floor(scene, rng)
            neg[m] = scene.view((0.0, 0.0), int(rng.integers(4)))
    return FewShotSplit(tuple(cats), images, neg)


#: instances per category and negative views of each split (:func:`generate`'s defaults)
SPLIT_SIZES: dict[str, tuple[int, int]] = {"train": (40, 800), "val": (20, 300), "test": (50, 400)}


def split_path(cache_dir: str | Path, split: str, image_size: int, seed: int = 0) -> Path:
    """Where :func:`generate` caches a split."""
    return Path(cache_dir) / f"v{DATA_VERSION}-{image_size}px-seed{seed}" / f"{split}.npz"


def _cached(path: Path, instances: int, negatives: int) -> bool:
    if not path.is_file():
        return False
    try:
        split = FewShotSplit.load(path)
    except (ValueError, OSError, KeyError):
        return False
    return split.images.shape[1] == instances and len(split.negatives) == negatives


def generate(
    cache_dir: str | Path | None = None, *, image_size: int = 32, seed: int = 0,
    sizes: dict[str, tuple[int, int]] | None = None, force: bool = False,
) -> dict[str, Path]:
    """Renders (or finds cached) ``train``, ``val`` and ``test`` splits; returns their paths."""
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    out = {}
    for split, (instances, negatives) in (sizes or SPLIT_SIZES).items():
        path = split_path(cache, split, image_size, seed)
        if force or not _cached(path, instances, negatives):
            render_split(split, instances=instances, negatives=negatives, image_size=image_size, seed=seed).save(path)
        out[split] = path
    return out


def load_split(split: str, *, cache_dir: str | Path | None = None, image_size: int = 32, seed: int = 0) -> FewShotSplit:
    """A cached split, rendered first if missing (with the default sizes)."""
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = split_path(cache, split, image_size, seed)
    if not path.is_file():
        generate(cache, image_size=image_size, seed=seed, sizes={split: SPLIT_SIZES[split]})
    return FewShotSplit.load(path)


def to_float(images: np.ndarray | torch.Tensor) -> torch.Tensor:
    """uint8 ``[..., H, W, 3]`` -> float ``[..., 3, H, W]`` in [-0.5, 0.5] (the network's input)."""
    t = torch.as_tensor(images)
    if t.dtype != torch.uint8 or t.shape[-1] != 3:
        raise ValueError(f"expected uint8 images [..., H, W, 3], got {t.dtype} {tuple(t.shape)}")
    return t.movedim(-1, -3).float().div_(255.0).sub_(0.5)


def sample_episode(
    split: FewShotSplit, rng: np.random.Generator, *, n_way: int = 5, k_shot: int = 5, n_query: int = 15, n_negative: int = 0,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, np.ndarray]:
    """One C-way K-shot episode: support and query from different instances, a random view each.

    Returns:
        ``(support [n_way, k_shot, 3, H, W], query [Q, 3, H, W], labels [Q], classes)``:
        labels index ``classes`` (the episode's categories); ``-1`` marks the ``n_negative``
        no-obstacle queries appended at the end.
    """
    c, i = split.images.shape[:2]
    if n_way > c:
        raise ValueError(f"a {n_way}-way episode needs {n_way} categories; the split has {c}")
    if k_shot + n_query > i:
        raise ValueError(f"{k_shot} shots + {n_query} queries need that many instances per category; the split has {i}")
    classes = rng.choice(c, n_way, replace=False)
    picks = np.stack([rng.choice(i, k_shot + n_query, replace=False) for _ in classes])
    views = rng.integers(0, split.images.shape[2], size=picks.shape)
    chosen = split.images[classes[:, None], picks, views]  # [n_way, k+q, H, W, 3]
    support = to_float(chosen[:, :k_shot])
    query = chosen[:, k_shot:].reshape(-1, *chosen.shape[2:])
    labels = np.repeat(np.arange(n_way), n_query)
    if n_negative:
        neg = split.negatives[rng.choice(len(split.negatives), n_negative, replace=len(split.negatives) < n_negative)]
        query = np.concatenate([query, neg])
        labels = np.concatenate([labels, -np.ones(n_negative, dtype=np.int64)])
    return support, to_float(query), torch.as_tensor(labels, dtype=torch.int64), classes
