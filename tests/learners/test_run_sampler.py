"""RunSampler: each run samples its own transitions from its own stream."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from rfrl.learners.run_sampler import RunSampler


def _buffer(seeds: list[int], per_run: int = 4, steps: int = 30) -> TensorDictReplayBuffer:
    b = len(seeds)
    rb = TensorDictReplayBuffer(
        storage=LazyTensorStorage(100), sampler=RunSampler(seeds=torch.tensor(seeds), per_run=per_run), batch_size=b * per_run
    )
    for t in range(steps):
        rb.add(TensorDict(step=torch.full((b,), t), run=torch.arange(b), batch_size=[b]))
    return rb


def test_each_run_gets_its_own_rows_and_the_same_draws_alone() -> None:
    batch = _buffer([4, 8, 15])
    alone = _buffer([8])
    for _ in range(5):
        s = batch.sample().reshape(3, 4)
        assert (s["run"] == torch.arange(3).unsqueeze(-1)).all()
        assert torch.equal(s["step"][1], alone.sample()["step"])


def test_state_dict_continues_the_stream() -> None:
    rb = _buffer([1, 2])
    rb.sample()
    other = _buffer([1, 2])
    other.load_state_dict(rb.state_dict())
    assert torch.equal(rb.sample()["step"], other.sample()["step"])


def test_wrong_batch_size_and_foreign_state() -> None:
    sampler = RunSampler(seeds=torch.arange(2), per_run=3)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(10), sampler=sampler, batch_size=5)
    rb.add(TensorDict(x=torch.zeros(2), batch_size=[2]))
    with pytest.raises(ValueError, match="draws 3 samples"):
        rb.sample()
    with pytest.raises(ValueError, match="other runs"):
        sampler.load_state_dict(RunSampler(seeds=torch.arange(1, 3), per_run=3).state_dict())
