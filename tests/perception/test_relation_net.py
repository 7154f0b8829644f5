from __future__ import annotations

import numpy as np
import pytest
import torch

from rfrl.perception.dataset import sample_episode
from rfrl.perception.relation_net import RelationNetwork, relation_loss


def test_shapes_follow_the_original_architecture():
    net = RelationNetwork(84)
    assert net.feature_side == 19  # 3x84x84 -> 64x19x19
    assert net.embed(torch.rand(2, 3, 84, 84)).shape == (2, 64, 19, 19)
    scores = net(torch.rand(5, 2, 3, 84, 84), torch.rand(3, 3, 84, 84))
    assert scores.shape == (3, 5) and bool(((scores >= 0) & (scores <= 1)).all())
    # embedding ~113k and relation ~116k parameters, as the original
    emb = sum(p.numel() for p in net.embedding.parameters())
    rel = sum(p.numel() for p in net.parameters()) - emb
    assert 110_000 < emb < 115_000 and 110_000 < rel < 120_000


def test_k_shot_features_are_summed():
    net = RelationNetwork(24).eval()
    support = torch.rand(2, 3, 3, 24, 24)
    summed = net.class_features(support)
    torch.testing.assert_close(summed[1], net.embed(support[1]).sum(0))


def test_split_first_convolution_equals_convolving_concatenated_pairs():
    torch.manual_seed(0)
    net = RelationNetwork(32)
    c, q = net.embed(torch.rand(5, 3, 32, 32)), net.embed(torch.rand(7, 3, 32, 32))
    for mode in (net.train, net.eval):
        mode()
        torch.testing.assert_close(net.relate(c, q), net.relate_concatenated(c, q), atol=1e-5, rtol=1e-4)


def test_wrong_image_shapes_are_clear_errors():
    net = RelationNetwork(24)
    with pytest.raises(ValueError, match=r"\[\.\.\., 3, 24, 24\]"):
        net(torch.rand(5, 1, 3, 24, 24), torch.rand(2, 24, 24, 3))
    with pytest.raises(ValueError, match="support must be"):
        net.class_features(torch.rand(5, 3, 24, 24))
    with pytest.raises(ValueError, match="image_size"):
        RelationNetwork(8)


def test_loss_is_mse_on_one_hot_with_zero_rows_for_no_class():
    scores = torch.tensor([[0.9, 0.1], [0.2, 0.6], [0.3, 0.0]])
    loss = relation_loss(scores, torch.tensor([0, 1, -1]))
    expected = ((0.1**2 + 0.1**2) + (0.2**2 + 0.4**2) + (0.3**2)) / 6
    assert abs(loss.item() - expected) < 1e-6


def test_a_tiny_training_run_lowers_the_loss(tiny_train):
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    net = RelationNetwork(24)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    episodes = [sample_episode(tiny_train, rng, n_way=5, k_shot=2, n_query=3, n_negative=3) for _ in range(4)]

    def mean_loss() -> float:
        net.eval()
        with torch.no_grad():
            return float(np.mean([relation_loss(net(s, q), y).item() for s, q, y, _ in episodes]))

    before = mean_loss()
    for step in range(40):
        net.train()
        s, q, y, _ = episodes[step % 4]
        loss = relation_loss(net(s, q), y)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 0.5)
        opt.step()
    assert mean_loss() < 0.8 * before
