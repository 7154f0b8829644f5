"""Checkpoint and resume: a resumed DQN batch continues exactly as an uninterrupted one."""

from __future__ import annotations

import pytest
import torch

from rfrl.experiment import RunSpec, build_batch
from rfrl.learners.dqn_checkpoint import load_checkpoint, save_checkpoint
from rfrl.training import train

SPECS = [RunSpec(m, seed=s, max_steps=25, slip=p) for m, s, p in (("rfrl", 0, 0.2), ("fp", 1, 0.0), ("msr", 2, 0.2), ("standard", 3, 0.0))]
OPTIONS = {"learning_starts": 30, "buffer_size": 500, "minibatch": 8, "target_update": 20, "hidden": (8,), "train_every": 2}


def _fresh():
    return build_batch("maze-4x4", SPECS, learner="dqn", learner_options=OPTIONS)


def test_resumed_run_equals_uninterrupted_run(tmp_path) -> None:
    b = _fresh()
    full = train(b.env, b.learner, counter=b.counter, convergence=b.convergence, episodes=8)
    b = _fresh()
    part = train(b.env, b.learner, counter=b.counter, convergence=b.convergence, episodes=8, stop_after=90)
    assert part.state is not None and part.records == []
    path = tmp_path / "run.pt"
    save_checkpoint(path, b, part.state)
    restored = _fresh()
    state = load_checkpoint(path, restored)
    assert restored.danger_set.num_rows == b.danger_set.num_rows > 0
    assert len(restored.learner.buffer) == len(b.learner.buffer) == 90
    rest = train(restored.env, restored.learner, counter=restored.counter, convergence=restored.convergence,
                 episodes=8, resume=state)
    assert rest.records == full.records
    assert torch.equal(rest.curves, full.curves)
    assert torch.equal(rest.q_values, full.q_values)
    assert rest.env_steps == full.env_steps


def test_checkpoint_of_another_batch_is_refused(tmp_path) -> None:
    b = _fresh()
    part = train(b.env, b.learner, counter=b.counter, convergence=b.convergence, episodes=8, stop_after=40)
    save_checkpoint(tmp_path / "run.pt", b, part.state)
    other = build_batch("maze-4x4", SPECS[:2], learner="dqn", learner_options=OPTIONS)
    with pytest.raises(ValueError, match="runs"):
        load_checkpoint(tmp_path / "run.pt", other)
