"""Replay sampling with one random stream per run: each run draws its minibatch from its own data."""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
import torch
from torchrl.data.replay_buffers.samplers import Sampler
from torchrl.data.replay_buffers.storages import Storage

from rfrl.row_random import uniform

__all__ = ["REPLAY_STREAM", "RunSampler"]

#: Stream id of the replay draws (see :mod:`rfrl.row_random`).
REPLAY_STREAM = 41


@numba.njit(cache=True)
def _draw(seeds, draws, per_run, filled, out_time, out_run):  # pragma: no cover - compiled
    for b in range(seeds.shape[0]):
        for j in range(per_run):
            u = uniform(seeds[b], REPLAY_STREAM, draws[b])
            draws[b] += 1
            out_time[b * per_run + j] = min(int(u * filled), filled - 1)
            out_run[b * per_run + j] = b


class RunSampler(Sampler):
    """Samples ``per_run`` stored steps for every run, run-major, from per-run random streams.

    The replay storage holds one ``[B]`` tensordict a step (every run's transition of that
    step, a :class:`~torchrl.data.LazyTensorStorage` of shape ``[capacity, B]``). A sample is
    the index pair ``(time, run)`` of length ``B * per_run``: run ``b``'s entries come first
    as a block, drawn uniformly (with replacement) from the filled steps with the run's own
    counter-based stream, so the minibatch of run ``b`` depends on its seed and draw count
    only (all runs fill the buffer at the same rate). Reshape the sample to ``[B, per_run]``.

    Keyword Args:
        seeds: ``[B]`` run seeds.
        per_run: samples a run per minibatch (the buffer's ``batch_size`` must be
            ``B * per_run``).

    Example:
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> rb = TensorDictReplayBuffer(storage=LazyTensorStorage(10), sampler=RunSampler(seeds=torch.tensor([0, 1]), per_run=3), batch_size=6)
        >>> for t in range(4):
        ...     _ = rb.add(TensorDict(step=torch.tensor([t, t]), run=torch.tensor([0, 1]), batch_size=[2]))
        >>> rb.sample()["run"].tolist()
        [0, 0, 0, 1, 1, 1]
    """

    def __init__(self, *, seeds: torch.Tensor, per_run: int) -> None:
        super().__init__()
        if per_run < 1:
            raise ValueError(f"per_run must be >= 1, got {per_run}")
        self.seeds = torch.as_tensor(seeds, dtype=torch.int64).reshape(-1).clone()
        self.draws = torch.zeros_like(self.seeds)
        self.per_run = int(per_run)

    def sample(self, storage: Storage, batch_size: int) -> tuple[tuple[torch.Tensor, torch.Tensor], dict]:
        b = self.seeds.numel()
        if batch_size != b * self.per_run:
            raise ValueError(f"RunSampler draws {self.per_run} samples for each of {b} runs; the buffer asked for {batch_size}")
        filled = len(storage)
        if filled == 0:
            raise RuntimeError("cannot sample from an empty replay buffer")
        time = np.empty(batch_size, np.int64)
        run = np.empty(batch_size, np.int64)
        _draw(self.seeds.numpy(), self.draws.numpy(), self.per_run, filled, time, run)
        return (torch.from_numpy(time), torch.from_numpy(run)), {}

    def _empty(self) -> None:
        self.draws.zero_()

    def state_dict(self) -> dict[str, Any]:
        return {"seeds": self.seeds.clone(), "draws": self.draws.clone(), "per_run": self.per_run}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        if int(state_dict["per_run"]) != self.per_run or not torch.equal(state_dict["seeds"], self.seeds):
            raise ValueError("RunSampler state belongs to other runs (seeds or per_run differ)")
        self.draws.copy_(state_dict["draws"])

    def dumps(self, path: Any) -> None:
        torch.save(self.state_dict(), f"{path}/run_sampler.pt")

    def loads(self, path: Any) -> None:
        self.load_state_dict(torch.load(f"{path}/run_sampler.pt", weights_only=True))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(runs={self.seeds.numel()}, per_run={self.per_run})"
