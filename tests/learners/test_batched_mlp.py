"""BatchedMLP: shapes, per-run initialisation, and a run's training independent of its batch."""

from __future__ import annotations

import pytest
import torch

from rfrl.learners.batched_mlp import BatchedMLP


def _train(seeds: list[int], steps: int = 60) -> list[torch.Tensor]:
    net = BatchedMLP(11, 4, (16,), seeds=torch.tensor(seeds))
    opt = torch.optim.Adam(net.parameters(), lr=1e-2, foreach=True)
    for t in range(steps):
        x = torch.stack([torch.randn(8, 11, generator=torch.Generator().manual_seed(s * 1000 + t)) for s in seeds])
        y = torch.stack([torch.randn(8, 4, generator=torch.Generator().manual_seed(s * 77 + t)) for s in seeds])
        loss = torch.nn.functional.smooth_l1_loss(net(x), y, reduction="none").mean((-1, -2)).sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return [p.detach() for p in net.parameters()]


def test_run_trains_the_same_alone_and_in_a_batch() -> None:
    alone = _train([5])
    batch = _train([1, 2, 3, 5, 9, 11, 13])
    for a, b in zip(alone, batch):
        assert torch.equal(a[0], b[3])


def test_initialisation_depends_on_the_seed_only() -> None:
    a = BatchedMLP(3, 2, (4,), seeds=torch.tensor([7, 8]))
    b = BatchedMLP(3, 2, (4,), seeds=torch.tensor([9, 7]))
    assert torch.equal(a.weights[0][0], b.weights[0][1])
    assert not torch.equal(a.weights[0][0], a.weights[0][1])


def test_zero_last_starts_every_output_at_zero() -> None:
    net = BatchedMLP(5, 3, (8, 8), seeds=torch.arange(4), zero_last=True)
    assert torch.equal(net(torch.randn(4, 6, 5)), torch.zeros(4, 6, 3))


def test_shapes_and_errors() -> None:
    net = BatchedMLP(5, 3, (), seeds=torch.arange(2))
    assert net(torch.randn(2, 5)).shape == (2, 3)
    assert net(torch.randn(2, 4, 7, 5)).shape == (2, 4, 7, 3)
    with pytest.raises(ValueError, match="expects"):
        net(torch.randn(3, 5))
    with pytest.raises(ValueError, match="layer sizes"):
        BatchedMLP(5, 0, seeds=torch.arange(2))
