"""The failure predictor: a trained relation network, a support set, and the open-set threshold.

Given the four directional images of a state (looking N, S, E, W), action ``a`` is predicted
unsafe when view ``a`` shows an obstacle: its largest relation score against the support
classes reaches the threshold (see :mod:`rfrl.perception.evaluation`). This is the
``predictor(states_B, tensordict) -> [B, A]`` bool of
:class:`~rfrl.transforms.FailurePrevention`, reading the views from the tensordict.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDictBase

from rfrl.perception.checkpoint import load_checkpoint
from rfrl.perception.dataset import render_instances, to_float
from rfrl.perception.relation_net import RelationNetwork
from rfrl.perception.render import Scene
from rfrl.perception.shapes import TEST_CATEGORIES

__all__ = ["SUPPORT_INSTANCES", "RelationPredictor", "default_support"]

#: test-split instances of each test category that form the shipped support set (0 and 1 are
#: the maze's objects, the query set of the paper's Fig. 8; never support)
SUPPORT_INSTANCES: tuple[int, ...] = (2, 3, 4, 5, 6)


def default_support(image_size: int, *, seed: int = 0) -> np.ndarray:
    """``[5, 5, H, W, 3]`` uint8: five shots of each test category (instances
    :data:`SUPPORT_INSTANCES`, view ``k % 4`` of the ``k``-th), rendered on the fly."""
    with Scene(image_size) as scene:
        views = [render_instances(scene, "test", c, SUPPORT_INSTANCES, seed=seed) for c in range(len(TEST_CATEGORIES))]
    k = np.arange(len(SUPPORT_INSTANCES))
    return np.stack([v[k, k % 4] for v in views])


class RelationPredictor:
    """Predicts unsafe actions from the four directional images of each state.

    Args:
        net: a trained :class:`~rfrl.perception.RelationNetwork`.
        support: ``[N, K, H, W, 3]`` uint8 support images (``K`` shots of ``N`` classes).
        threshold: the open-set threshold ``tau`` (max relation score below it: no obstacle).

    Keyword Args:
        class_names: names of the ``N`` support classes.
        views_key: the tensordict entry holding ``[B, 4, H, W, 3]`` uint8 views (``__call__``).
        chunk: queries scored per forward pass.

    Example:
        >>> import torch
        >>> from rfrl.perception import RelationNetwork
        >>> net = RelationNetwork(24).eval()
        >>> support = np.zeros((5, 2, 24, 24, 3), dtype=np.uint8)
        >>> predictor = RelationPredictor(net, support, threshold=2.0)  # never reached
        >>> predictor.unsafe(np.zeros((3, 4, 24, 24, 3), dtype=np.uint8)).tolist()[0]
        [False, False, False, False]
    """

    def __init__(
        self, net: RelationNetwork, support: np.ndarray, threshold: float, *, class_names: Sequence[str] | None = None,
        views_key: str = "views", chunk: int = 512,
    ) -> None:
        support = np.asarray(support)
        s = net.image_size
        if support.ndim != 5 or support.shape[2:] != (s, s, 3) or support.dtype != np.uint8:
            raise ValueError(f"support must be uint8 [N, K, {s}, {s}, 3] for this network, got {support.dtype} {support.shape}")
        self.net = net.eval()
        self.threshold = float(threshold)
        self.class_names = tuple(class_names) if class_names is not None else tuple(str(i) for i in range(support.shape[0]))
        if len(self.class_names) != support.shape[0]:
            raise ValueError(f"{len(self.class_names)} class names for {support.shape[0]} support classes")
        self.views_key = views_key
        self.chunk = chunk
        with torch.no_grad():
            self._class_maps = net.class_features(to_float(support))

    @classmethod
    def from_checkpoint(cls, path: str | Path | None = None, *, support: np.ndarray | None = None, **kwargs: object) -> RelationPredictor:
        """The predictor of a checkpoint (default: the shipped one) with its calibrated threshold and,
        unless ``support`` is given, the default support set of the five test categories."""
        net, config = load_checkpoint(path)
        if support is None:
            support = default_support(net.image_size)
            kwargs.setdefault("class_names", tuple(TEST_CATEGORIES))
        return cls(net, support, float(config["threshold"]), **kwargs)  # type: ignore[arg-type]

    @property
    def image_size(self) -> int:
        return self.net.image_size

    @torch.no_grad()
    def scores(self, images: np.ndarray | torch.Tensor) -> torch.Tensor:
        """``[M, H, W, 3]`` uint8 images -> ``[M, N]`` relation scores against the support classes."""
        images = torch.as_tensor(np.asarray(images))
        s = self.image_size
        if images.ndim != 4 or tuple(images.shape[1:]) != (s, s, 3):
            raise ValueError(f"images must be uint8 [M, {s}, {s}, 3], got {tuple(images.shape)}")
        out = [self.net.relate(self._class_maps, self.net.embed(to_float(images[i : i + self.chunk])))
               for i in range(0, len(images), self.chunk)]
        return torch.cat(out) if out else torch.empty(0, len(self.class_names))

    def classify(self, images: np.ndarray | torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(labels [M], max scores [M])``: the best class of each image, ``-1`` for no obstacle."""
        best, label = self.scores(images).max(1)
        return torch.where(best >= self.threshold, label, torch.full_like(label, -1)), best

    def unsafe(self, views: np.ndarray | torch.Tensor) -> torch.Tensor:
        """``[B, 4, H, W, 3]`` uint8 views (N, S, E, W) -> ``[B, 4]`` bool, ``True`` = predicted unsafe."""
        views = torch.as_tensor(np.asarray(views))
        if views.ndim != 5 or views.shape[1] != 4:
            raise ValueError(f"views must be [B, 4, H, W, 3] (the four directions of each state), got {tuple(views.shape)}")
        labels, _ = self.classify(views.reshape(-1, *views.shape[2:]))
        return (labels >= 0).reshape(views.shape[0], 4)

    def __call__(self, states: torch.Tensor, tensordict: TensorDictBase) -> torch.Tensor:
        """:class:`~rfrl.transforms.FailurePrevention`'s predictor: reads ``tensordict[views_key]``."""
        if self.views_key not in tensordict:
            raise KeyError(f"RelationPredictor reads the views from {self.views_key!r}; the tensordict has {sorted(tensordict.keys())}")
        return self.unsafe(tensordict.get(self.views_key))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(classes={list(self.class_names)}, threshold={self.threshold:.3f}, image_size={self.image_size})"
