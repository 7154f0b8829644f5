"""The dangerous-action set A_d(s) of the paper (Eq. 2), shared by failure prevention and recovery."""

from __future__ import annotations

import numba
import numpy as np
import torch
from torch import nn

__all__ = ["DangerSet"]


@numba.njit(cache=True)
def _record(unsafe, states, actions, where):  # pragma: no cover - compiled
    for b in range(states.shape[0]):  # check everything before writing anything
        if where[b]:
            s, a = states[b], actions[b]
            if s < 0 or s >= unsafe.shape[1] or a < 0 or a >= unsafe.shape[2]:
                raise ValueError("DangerSet.record: state or action out of range")
    for b in range(states.shape[0]):
        if where[b]:
            unsafe[b, states[b], actions[b]] = True


class DangerSet(nn.Module):
    """Per-run sets of state-action pairs known (or predicted) to cause a failure.

    ``A_d(s)`` of the paper, stored densely as a ``[B, S, A]`` boolean buffer: run ``b`` has
    recorded action ``a`` as dangerous in state ``s`` when ``unsafe[b, s, a]`` is set. States
    are integer keys (a tabular observation). One instance is shared by
    :class:`~rfrl.transforms.FailurePrevention` (which masks with it) and
    :class:`~rfrl.transforms.MultiStateRecovery` (which ranks states by it); recording is
    idempotent, so either may record a failure first. The buffer is part of ``state_dict()``.

    Args:
        batch_size: number of independent runs ``B``.
        num_states: number of state keys ``S``.
        num_actions: number of actions ``A``.

    Example:
        >>> ds = DangerSet(batch_size=2, num_states=3, num_actions=4)
        >>> ds.record(torch.tensor([1, 2]), torch.tensor([0, 3]), torch.tensor([True, False]))
        >>> ds.lookup(torch.tensor([1, 2])).int().tolist()
        [[1, 0, 0, 0], [0, 0, 0, 0]]
        >>> ds.count().tolist()
        [1, 0]
    """

    unsafe: torch.Tensor

    def __init__(self, *, batch_size: int, num_states: int, num_actions: int) -> None:
        super().__init__()
        for name, value in (("batch_size", batch_size), ("num_states", num_states), ("num_actions", num_actions)):
            if int(value) < 1:
                raise ValueError(f"DangerSet {name} must be >= 1, got {value}")
        self.batch_size = int(batch_size)
        self.num_states = int(num_states)
        self.num_actions = int(num_actions)
        self.register_buffer(
            "unsafe", torch.zeros(self.batch_size, self.num_states, self.num_actions, dtype=torch.bool)
        )
        self.register_buffer(
            "_row_offset", torch.arange(self.batch_size) * self.num_states, persistent=False
        )

    @property
    def unsafe_np(self) -> np.ndarray:
        """The buffer as a numpy view (shares memory), for compiled kernels."""
        if getattr(self, "_np_source", None) is not self.unsafe:
            self._np_source = self.unsafe
            self._np_view = self.unsafe.numpy()
        return self._np_view

    def key_of(self, observation: torch.Tensor) -> torch.Tensor:
        """The state keys of a batch of observations: a tabular observation is its own key."""
        return observation

    def _rows(self, states: torch.Tensor) -> torch.Tensor:
        """Flat row indices ``b * S + s`` for a ``[B]`` or ``[B, N]`` tensor of states."""
        if states.numel() and (int(states.min()) < 0 or int(states.max()) >= self.num_states):
            raise ValueError(
                f"DangerSet: state keys must lie in 0..{self.num_states - 1}, got "
                f"{int(states.min())}..{int(states.max())}"
            )
        offset = self._row_offset if states.dim() == 1 else self._row_offset.unsqueeze(-1)
        return states + offset

    def lookup(self, states: torch.Tensor) -> torch.Tensor:
        """``A_d`` of each run's state: ``[B] -> [B, A]`` (or ``[B, N] -> [B, N, A]``)."""
        flat = self.unsafe.view(-1, self.num_actions)
        rows = self._rows(states)
        return flat.index_select(0, rows.reshape(-1)).view(*rows.shape, self.num_actions)

    def record(self, states: torch.Tensor, actions: torch.Tensor, where: torch.Tensor) -> None:
        """Adds ``(states[b], actions[b])`` to run ``b``'s set for the rows where ``where`` is set."""
        _record(self.unsafe_np, states.numpy(), actions.numpy(), where.numpy())

    def add(self, states: torch.Tensor, unsafe_BA: torch.Tensor) -> None:
        """Adds whole rows of predicted unsafe actions: ``unsafe_BA[b]`` at ``states[b]``."""
        flat = self.unsafe.view(-1, self.num_actions)
        rows = self._rows(states)
        flat[rows] = flat[rows] | unsafe_BA

    def count(self) -> torch.Tensor:
        """``[B]`` number of recorded state-action pairs per run."""
        return self.unsafe.flatten(1).sum(-1)

    def clear(self) -> None:
        """Forgets every recorded pair."""
        self.unsafe.zero_()

    def extra_repr(self) -> str:
        return f"batch_size={self.batch_size}, num_states={self.num_states}, num_actions={self.num_actions}"
