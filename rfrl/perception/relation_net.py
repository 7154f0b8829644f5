"""The relation network of Sung et al. (CVPR 2018, "Learning to Compare"), as the paper's Eq. 7 uses it.

``r_ij = g(C(f(x_i), f(x_j)))``: an embedding ``f`` maps images to feature maps, the K support
maps of a class are **summed** into one class map, each query map is concatenated with each
class map on channels, and the relation module ``g`` scores the pair in [0, 1]. Training
minimises the MSE between the scores and the one-hot labels (:func:`relation_loss`).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["RelationNetwork", "relation_loss"]


def _block(c_in: int, padding: int, pool: bool) -> nn.Sequential:
    layers: list[nn.Module] = [nn.Conv2d(c_in, 64, 3, padding=padding), nn.BatchNorm2d(64), nn.ReLU()]
    if pool:
        layers.append(nn.MaxPool2d(2))
    return nn.Sequential(*layers)


class RelationNetwork(nn.Module):
    """Embedding module ``f`` and relation module ``g`` of a relation network.

    ``f``: four blocks Conv3x3(64)-BN-ReLU, the first two unpadded and max-pooled, the last
    two padded (3x84x84 -> 64x19x19 at the original size). ``g``: two blocks
    Conv3x3(64)-BN-ReLU-MaxPool on the 128-channel pair map, then Linear(.., hidden)-ReLU-
    Linear(hidden, 1)-sigmoid. At 84 pixels ``g``'s convolutions are unpadded as in the
    original; for small images (feature maps under 10 pixels) they are padded so two pools
    still fit.

    Args:
        image_size: side of the square RGB input images.

    Keyword Args:
        hidden: width of the relation module's hidden layer (8 in the original).

    Example:
        >>> net = RelationNetwork(32)
        >>> support, query = torch.rand(5, 2, 3, 32, 32), torch.rand(7, 3, 32, 32)
        >>> net(support, query).shape
        torch.Size([7, 5])
    """

    def __init__(self, image_size: int, *, hidden: int = 8) -> None:
        super().__init__()
        if not isinstance(image_size, int) or image_size < 16:
            raise ValueError(f"image_size must be an integer >= 16, got {image_size!r}")
        self.image_size = image_size
        self.hidden = hidden
        self.embedding = nn.Sequential(_block(3, 0, True), _block(64, 0, True), _block(64, 1, False), _block(64, 1, False))
        side = ((image_size - 2) // 2 - 2) // 2
        self.feature_side = side
        pad = 0 if side >= 10 else 1
        out = side
        for _ in range(2):
            out = (out - 2 * (1 - pad)) // 2
        if out < 1:
            raise ValueError(f"image_size {image_size} is too small for the relation module")
        self.relation_conv = nn.Sequential(_block(128, pad, True), _block(64, pad, True))
        self.relation_fc = nn.Sequential(nn.Linear(64 * out * out, hidden), nn.ReLU(), nn.Linear(hidden, 1), nn.Sigmoid())

    def _check(self, images: torch.Tensor, what: str) -> None:
        expected = (3, self.image_size, self.image_size)
        if images.dim() < 4 or tuple(images.shape[-3:]) != expected:
            raise ValueError(
                f"{what} images must have shape [..., 3, {self.image_size}, {self.image_size}] "
                f"(channels first, float), got {tuple(images.shape)}"
            )

    def embed(self, images: torch.Tensor) -> torch.Tensor:
        """``f``: ``[M, 3, H, W]`` images -> ``[M, 64, h, w]`` feature maps."""
        self._check(images, "embedded")
        return self.embedding(images.reshape(-1, *images.shape[-3:]))

    def class_features(self, support: torch.Tensor) -> torch.Tensor:
        """``[N, K, 3, H, W]`` support images -> ``[N, 64, h, w]`` summed class maps."""
        self._check(support, "support")
        if support.dim() != 5:
            raise ValueError(f"support must be [N, K, 3, H, W], got {tuple(support.shape)}")
        n, k = support.shape[:2]
        return self.embed(support).reshape(n, k, *self._feature_shape()).sum(1)

    def _feature_shape(self) -> tuple[int, int, int]:
        return (64, self.feature_side, self.feature_side)

    def relate(self, class_maps: torch.Tensor, query_maps: torch.Tensor) -> torch.Tensor:
        """``g``: ``[N, 64, h, w]`` class maps and ``[Q, 64, h, w]`` query maps -> ``[Q, N]`` scores.

        ``g`` sees ``C(class, query)``, the maps concatenated on channels. Its first convolution
        is linear, so it is computed as the sum of one convolution of each class map (with the
        first 64 input channels' weights) and one of each query map (the last 64), broadcast
        over the ``Q x N`` pairs: the same numbers as convolving every concatenated pair, at a
        fraction of the cost.
        """
        first = self.relation_conv[0]
        conv = first[0]
        n, q = class_maps.shape[0], query_maps.shape[0]
        c = F.conv2d(class_maps, conv.weight[:, :64], conv.bias, padding=conv.padding)
        x = F.conv2d(query_maps, conv.weight[:, 64:], None, padding=conv.padding)
        x = (x.unsqueeze(1) + c.unsqueeze(0)).reshape(q * n, *c.shape[1:])
        x = self.relation_conv[1](first[1:](x))
        return self.relation_fc(x.flatten(1)).reshape(q, n)

    def relate_concatenated(self, class_maps: torch.Tensor, query_maps: torch.Tensor) -> torch.Tensor:
        """:meth:`relate` written literally: ``g`` applied to every concatenated pair (slower)."""
        n, q = class_maps.shape[0], query_maps.shape[0]
        pairs = torch.cat(
            [class_maps.unsqueeze(0).expand(q, -1, -1, -1, -1), query_maps.unsqueeze(1).expand(-1, n, -1, -1, -1)], dim=2
        ).reshape(q * n, 128, *class_maps.shape[-2:])
        return self.relation_fc(self.relation_conv(pairs).flatten(1)).reshape(q, n)

    def forward(self, support: torch.Tensor, query: torch.Tensor) -> torch.Tensor:
        """``[N, K, 3, H, W]`` support and ``[Q, 3, H, W]`` query images -> ``[Q, N]`` relation scores."""
        self._check(query, "query")
        return self.relate(self.class_features(support), self.embed(query))


def relation_loss(scores: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """MSE between ``[Q, N]`` scores and one-hot ``labels`` (``-1``: a query of no class, all zeros)."""
    target = torch.zeros_like(scores)
    known = labels >= 0
    target[known.nonzero().squeeze(-1), labels[known]] = 1.0
    return ((scores - target) ** 2).mean()
