"""B independent multi-layer perceptrons evaluated as one batched matrix product."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import torch
from torch import nn

__all__ = ["BatchedMLP"]

#: Mixed into a run's seed to seed its initial weights (a stream of its own).
_INIT_STREAM = 0x5EED_1A1E


class BatchedMLP(nn.Module):
    """``B`` MLPs with the same layer sizes and their own weights: run ``b`` maps ``x[b]``.

    The input is ``[B, ..., F]`` (any leading sample dimensions after the run dimension);
    every layer is one ``torch.baddbmm`` over the runs (weights ``[B, in, out]``), ReLU
    between layers, so the cost is one kernel a layer whatever ``B`` is. The product computes
    each run's matrix on its own, and an optimiser whose update is elementwise (Adam with
    ``foreach``; not the ``fused`` kernel, whose vector tails round differently) updates run
    ``b``'s slice exactly as it would update the run alone, so a run's numbers do not depend
    on the batch (``tests/learners/test_batched_mlp.py`` pins this). Weights are initialised
    per run from a generator seeded by the run's seed (PyTorch's ``nn.Linear`` scheme).

    Args:
        in_features: input size ``F``.
        out_features: output size (the number of actions for a Q-network).
        hidden: hidden layer sizes (``()`` gives a linear map).

    Keyword Args:
        seeds: ``[B]`` integer seeds, one per run.
        zero_last: start the last layer at zero, so every output starts at exactly 0 (like a
            zero-initialised Q-table).
        bias: give every layer a bias. Without biases a linear map of one-hot inputs is
            exactly a table (no update of one state moves another's outputs).

    Example:
        >>> net = BatchedMLP(3, 2, (8,), seeds=torch.tensor([0, 1]))
        >>> net(torch.ones(2, 5, 3)).shape
        torch.Size([2, 5, 2])
        >>> alone = BatchedMLP(3, 2, (8,), seeds=torch.tensor([1]))
        >>> bool((alone(torch.ones(1, 5, 3))[0] == net(torch.ones(2, 5, 3))[1]).all())
        True
    """

    def __init__(
        self,
        in_features: int,
        out_features: int,
        hidden: Sequence[int] = (64,),
        *,
        seeds: torch.Tensor,
        zero_last: bool = False,
        bias: bool = True,
    ) -> None:
        super().__init__()
        sizes = [int(in_features), *map(int, hidden), int(out_features)]
        if any(s < 1 for s in sizes):
            raise ValueError(f"BatchedMLP layer sizes must be >= 1, got {sizes}")
        seeds = torch.as_tensor(seeds, dtype=torch.int64).reshape(-1)
        if seeds.numel() < 1:
            raise ValueError("BatchedMLP needs at least one seed (one run)")
        self.batch_size = seeds.numel()
        self.sizes = tuple(sizes)
        layers = list(itertools.pairwise(sizes))
        weights: list[list[torch.Tensor]] = [[] for _ in layers]
        biases: list[list[torch.Tensor]] = [[] for _ in layers]
        for seed in seeds.tolist():
            gen = torch.Generator().manual_seed((int(seed) * 0x9E3779B1 + _INIT_STREAM) % (2**63))
            for i, (fan_in, fan_out) in enumerate(layers):
                bound = 1.0 / math.sqrt(fan_in)
                if zero_last and i == len(layers) - 1:
                    w, b = torch.zeros(fan_in, fan_out), torch.zeros(fan_out)
                else:
                    w = (torch.rand(fan_in, fan_out, generator=gen) * 2 - 1) * bound
                    b = (torch.rand(fan_out, generator=gen) * 2 - 1) * bound
                weights[i].append(w)
                biases[i].append(b.unsqueeze(0))
        self.weights = nn.ParameterList(nn.Parameter(torch.stack(w)) for w in weights)
        self.biases = nn.ParameterList(nn.Parameter(torch.stack(b)) for b in biases) if bias else None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() < 2 or x.shape[0] != self.batch_size or x.shape[-1] != self.sizes[0]:
            raise ValueError(
                f"BatchedMLP expects [{self.batch_size}, ..., {self.sizes[0]}] inputs, got {tuple(x.shape)}"
            )
        lead = x.shape[1:-1]
        h = x.reshape(self.batch_size, -1, self.sizes[0])
        last = len(self.weights) - 1
        for i, w in enumerate(self.weights):
            h = torch.bmm(h, w) if self.biases is None else torch.baddbmm(self.biases[i], h, w)
            if i < last:
                h = torch.relu(h)
        return h.reshape(self.batch_size, *lead, self.sizes[-1])

    def extra_repr(self) -> str:
        return f"runs={self.batch_size}, sizes={self.sizes}"
