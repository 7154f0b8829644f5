"""The contract rfrl's tabular envs share, as a base class."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Categorical, Composite, TensorSpec, Unbounded
from torchrl.envs import EnvBase

__all__ = ["TabularEnv"]


class TabularEnv(EnvBase):
    """Base of a batch of ``B`` independent runs of a tabular env that supports recovery.

    rfrl's transforms need the same things of every env (docs/semantics.md): an integer
    ``observation`` (the tabular key), the restorable state under :attr:`state_key` in both
    the observation and ``state_spec``, the valid actions as ``action_mask``, a ``failure``
    flag on every step, a float ``reward`` ``[B, 1]`` and ``done``/``terminated``/``truncated``
    ``[B, 1]``; and ``reset(td, set_state=True)`` that restores the rows whose ``"_reset"`` is
    set to ``td[state_key]``. This class holds that contract once: the checks of the batch
    size and device, the specs (:meth:`_make_tabular_spec`), one output tensordict a step
    (:meth:`_tabular_output`), which rows a reset touches and what it restores
    (:meth:`_reset_request`), and per-run seeds (:meth:`set_seeds`). A subclass sets
    :attr:`state_key`, calls ``super().__init__(batch_size=..., device=...)`` and
    ``_make_tabular_spec``, and writes ``_step``/``_reset`` with its own dynamics.

    The maze (:class:`~rfrl.envs.MazeEnv`), the block task
    (:class:`~rfrl.envs.blocks.BlocksEnv`) and the simulated arm
    (:class:`~rfrl.envs.jaco.JacoBlocksEnv`) are built on it.

    Keyword Args:
        batch_size: number of runs ``B`` (an int or a one-element shape).
        device: only ``"cpu"`` is supported.
    """

    _supports_set_state = True
    batch_locked = True
    #: The restorable state's key (in ``state_spec`` and in every output).
    state_key: str = "state"
    seeds: torch.Tensor

    def __init__(self, *, batch_size: int | Sequence[int] = 1, device: str | torch.device = "cpu") -> None:
        name = type(self).__name__
        shape = (batch_size,) if isinstance(batch_size, int) else tuple(int(b) for b in batch_size)
        if len(shape) != 1 or shape[0] < 1:
            raise ValueError(f"{name} batch_size must be one positive int, got {shape}")
        if torch.device(device).type != "cpu":
            raise ValueError(f"{name} runs on the CPU only, got device={device!r}")
        super().__init__(batch_size=torch.Size(shape), device="cpu")

    # -- specs --------------------------------------------------------------------------
    def _make_tabular_spec(self, num_states: int, num_actions: int, **extra: TensorSpec) -> None:
        """The specs of the contract, with ``extra`` observation entries (e.g. block poses)."""
        (b,) = self.batch_size
        state = Categorical(num_states, shape=(b,), dtype=torch.int64)
        self.observation_spec = Composite(
            observation=state,
            **{self.state_key: state.clone()},
            action_mask=Binary(num_actions, shape=(b, num_actions), dtype=torch.bool),
            failure=Binary(1, shape=(b, 1), dtype=torch.bool),
            **extra,
            shape=(b,),
        )
        self.state_spec = Composite(**{self.state_key: state.clone()}, shape=(b,))
        self.action_spec = Categorical(num_actions, shape=(b,), dtype=torch.int64)
        self.reward_spec = Unbounded(shape=(b, 1), dtype=torch.float32)
        flag = Categorical(2, shape=(b, 1), dtype=torch.bool)
        self.done_spec = Composite(done=flag, terminated=flag.clone(), truncated=flag.clone(), shape=(b,))

    # -- seeding ------------------------------------------------------------------------
    def set_seeds(self, seeds: torch.Tensor) -> None:
        """Seeds run ``b`` with ``seeds[b]`` (a run's numbers depend on its own seed only)."""
        seeds = torch.as_tensor(seeds, dtype=torch.int64).reshape(-1)
        if seeds.numel() != self.batch_size[0]:
            raise ValueError(f"need {self.batch_size[0]} seeds, got {seeds.numel()}")
        self.seeds = seeds.clone()

    def _set_seed(self, seed: int | None) -> None:
        self.set_seeds(torch.arange(self.batch_size[0]) + (0 if seed is None else int(seed)))

    # -- outputs ------------------------------------------------------------------------
    def _tabular_output(
        self, state: torch.Tensor, mask: torch.Tensor, failure: torch.Tensor, terminated: torch.Tensor,
        reward: torch.Tensor | None, **extra: torch.Tensor,
    ) -> TensorDictBase:
        """One step's (or reset's) output: ``reward`` is ``None`` for a reset."""
        (b,) = self.batch_size
        out = {
            "observation": state,
            self.state_key: state.clone(),
            "action_mask": mask,
            "failure": failure,
            **extra,
            "done": terminated,
            "terminated": terminated.clone(),
            "truncated": torch.zeros(b, 1, dtype=torch.bool),
        }
        if reward is not None:
            out["reward"] = reward
        return TensorDict._new_unsafe(out, batch_size=self.batch_size, device=self.device)

    def _reset_request(self, tensordict: TensorDictBase | None, set_state: bool) -> tuple[torch.Tensor, torch.Tensor | None]:
        """``([B] rows to reset, [B] states to restore or None)``: every row when no
        ``"_reset"`` is given; the states are ``td[state_key]`` under ``set_state``."""
        (b,) = self.batch_size
        rows = None if tensordict is None else tensordict.get("_reset", None)
        rows = torch.ones(b, dtype=torch.bool) if rows is None else rows.reshape(b)
        if not set_state:
            return rows, None
        if tensordict is None or self.state_key not in tensordict.keys():
            raise KeyError(f"reset(set_state=True) needs a {self.state_key!r} entry to restore")
        return rows, tensordict.get(self.state_key).reshape(b).to(torch.int64)
