"""Checkpoint and resume a batch mid-training: a resumed run continues exactly as an uninterrupted one.

A checkpoint holds everything the next step depends on: the learner (online and target
networks, optimiser, replay buffer, exploration and replay stream counters, step counts), the
env's transforms (DangerSet, the recovery history S_N, the reset counters and step budgets),
the base env's current state (restored through ``reset(td, set_state=True)``) and random
stream counters, the convergence check's greedy tables, and the loop's own bookkeeping
(:class:`~rfrl.training.loop.LoopState`: curves, streaks, the next step's input).

    batch = build_batch("maze-11x11", specs, learner="dqn")
    part = train(batch.env, batch.learner, counter=batch.counter, convergence=batch.convergence,
                 episodes=600, stop_after=20_000)
    save_checkpoint("run.pt", batch, part.state)
    ...                                   # later, in a new process
    batch = build_batch("maze-11x11", specs, learner="dqn")
    state = load_checkpoint("run.pt", batch)
    result = train(batch.env, batch.learner, counter=batch.counter, convergence=batch.convergence,
                   episodes=600, resume=state)
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict

from rfrl.experiment import Batch
from rfrl.training.loop import LoopState

__all__ = ["load_checkpoint", "save_checkpoint"]

_FORMAT = 1
_CHECK_ARRAYS = ("greedy", "dirty", "success")


def _base_state(batch: Batch, carrier: Any) -> dict[str, Any]:
    base = batch.env.base_env
    keys = list(base.state_spec.keys(True, True))
    out: dict[str, Any] = {"state": {k: carrier.get(k).clone() for k in keys}}
    for name in ("seeds", "draws"):  # the env's random streams (slips), when it has them
        value = getattr(base, name, None)
        if isinstance(value, torch.Tensor):
            out[name] = value.clone()
    return out


def _restore_base(batch: Batch, saved: dict[str, Any]) -> None:
    base = batch.env.base_env
    (b,) = base.batch_size
    state = TensorDict(dict(saved["state"]), batch_size=base.batch_size)
    state.set("_reset", torch.ones(b, 1, dtype=torch.bool))
    base._reset(state, set_state=True)  # the set-state hook, as MultiStateRecovery restores
    for name in ("seeds", "draws"):
        if name in saved:
            getattr(base, name).copy_(saved[name])


def save_checkpoint(path: str | Path, batch: Batch, state: LoopState) -> None:
    """Writes the batch's complete state at the moment ``state`` was taken (``train(...,
    stop_after=n).state``) to ``path``."""
    if state is None:
        raise ValueError("no loop state: train(..., stop_after=n) returns one when it stops early")
    learner = batch.learner
    if not hasattr(learner, "checkpoint_state"):
        raise TypeError(f"{type(learner).__name__} cannot be checkpointed (no checkpoint_state())")
    check = batch.convergence
    payload = {
        "format": _FORMAT,
        "loop": asdict(state),
        "transforms": batch.env.transform.state_dict(),
        "base_env": _base_state(batch, state.carrier),
        "learner": learner.checkpoint_state(),
        "convergence": None if check is None else {k: getattr(check, k).clone() for k in _CHECK_ARRAYS},
    }
    torch.save(payload, Path(path))


def load_checkpoint(path: str | Path, batch: Batch) -> LoopState:
    """Restores a freshly built ``batch`` (same env, specs and learner options as the saved
    one) from ``path``; returns the :class:`~rfrl.training.loop.LoopState` to pass as
    ``train(..., resume=...)``."""
    payload = torch.load(Path(path), weights_only=False)
    if payload.get("format") != _FORMAT:
        raise ValueError(f"{path}: not an rfrl checkpoint of format {_FORMAT}")
    loop = payload["loop"]
    if loop["streak"].shape != (batch.env.batch_size[0],):
        raise ValueError(f"{path} holds {loop['streak'].shape[0]} runs, the batch has {batch.env.batch_size[0]}")
    learner = batch.learner
    make_collector = getattr(learner, "make_collector", None)
    if make_collector is not None:
        make_collector(batch.env)  # building the collector resets the env: do it before restoring
    batch.env.transform.load_state_dict(payload["transforms"])
    _restore_base(batch, payload["base_env"])
    learner.load_checkpoint_state(payload["learner"])
    if batch.convergence is not None and payload["convergence"] is not None:
        for name in _CHECK_ARRAYS:
            getattr(batch.convergence, name).copy_(payload["convergence"][name])
    return LoopState(**loop)
