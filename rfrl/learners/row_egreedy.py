"""ε-greedy exploration with one random stream per run: TorchRL's EGreedyModule, batch-invariant."""

from __future__ import annotations

import numba
import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import TensorSpec
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules import EGreedyModule

from rfrl.row_random import uniform

__all__ = ["EXPLORE_STREAM", "RowEGreedy"]

#: Stream id of the DQN's exploration draws (see :mod:`rfrl.row_random`).
EXPLORE_STREAM = 37


@numba.njit(cache=True)
def _explore(action, mask, eps, seeds, draws, out):  # pragma: no cover - compiled
    num_actions = mask.shape[1]
    for b in range(action.shape[0]):
        u = uniform(seeds[b], EXPLORE_STREAM, draws[b])
        draws[b] += 1
        out[b] = action[b]
        e = eps[b]
        if not u < e:
            continue
        v = u / e  # uniform on [0, 1) again within the exploring branch
        count = 0
        for a in range(num_actions):
            if mask[b, a]:
                count += 1
        if count == 0:  # an all-False mask: any action (never after FailurePrevention)
            out[b] = min(int(v * num_actions), num_actions - 1)
            continue
        j = min(int(v * count), count - 1)
        for a in range(num_actions):
            if mask[b, a]:
                if j == 0:
                    out[b] = a
                    break
                j -= 1


class RowEGreedy(EGreedyModule):
    """:class:`~torchrl.modules.EGreedyModule` whose every run has its own ε and random stream.

    TorchRL's module draws from the global generator, so a run's exploration would depend on
    its neighbours in the batch. This subclass keeps the module's interface (the ``spec``,
    ``action_mask_key``, annealing with :meth:`step`, acting only under the ``RANDOM``
    exploration type) but draws one counter-based number per run and step
    (:func:`rfrl.row_random.uniform`, seed ``seeds[b]``): ``u < ε_b`` explores, and the same
    ``u`` rescaled picks uniformly among the actions the ``action_mask`` allows (Eq. 5 of the
    paper). The greedy action written by the Q-value module is kept otherwise. ``draws`` (one
    counter per run) is a buffer, so ``state_dict()`` continues the streams exactly.

    Args:
        spec: the env's (categorical) action spec.
        eps_init: ``[B]`` or float initial ε.
        eps_end: final ε (default: ``eps_init``, a constant rate as in the paper).
        annealing_num_steps: :meth:`step` calls from ``eps_init`` to ``eps_end``.

    Keyword Args:
        seeds: ``[B]`` run seeds.
        action_key: default ``"action"``.
        action_mask_key: the mask key (``None``: every action allowed).

    Example:
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Categorical
        >>> m = RowEGreedy(Categorical(3, shape=(2,)), 1.0, seeds=torch.tensor([0, 1]), action_mask_key="mask")
        >>> td = TensorDict(action=torch.tensor([0, 0]), mask=torch.tensor([[False, False, True]] * 2), batch_size=[2])
        >>> m(td)["action"].tolist()  # ε = 1: a random allowed action, here the only one
        [2, 2]
    """

    seeds: torch.Tensor
    draws: torch.Tensor

    def __init__(
        self,
        spec: TensorSpec,
        eps_init: float | torch.Tensor = 0.1,
        eps_end: float | torch.Tensor | None = None,
        annealing_num_steps: int = 1,
        *,
        seeds: torch.Tensor,
        action_key: NestedKey = "action",
        action_mask_key: NestedKey | None = None,
    ) -> None:
        seeds = torch.as_tensor(seeds, dtype=torch.int64).reshape(-1)
        b = seeds.numel()
        start = torch.as_tensor(eps_init, dtype=torch.float32).expand(b).clone()
        end = start.clone() if eps_end is None else torch.as_tensor(eps_end, dtype=torch.float32).expand(b).clone()
        for name, value in (("eps_init", start), ("eps_end", end)):
            if torch.isnan(value).any() or ((value < 0) | (value > 1)).any():
                raise ValueError(f"{name} must lie in [0, 1], got {value.tolist()}")
        if (end > start).any():
            raise ValueError(f"ε must not grow: eps_end {end.tolist()} > eps_init {start.tolist()}")
        if annealing_num_steps < 1:
            raise ValueError(f"annealing_num_steps must be >= 1, got {annealing_num_steps}")
        super().__init__(spec, 1.0, 1.0, annealing_num_steps, action_key=action_key, action_mask_key=action_mask_key)
        self.eps_init, self.eps_end, self.eps = start, end, start.clone()
        self.register_buffer("seeds", seeds.clone())
        self.register_buffer("draws", torch.zeros(b, dtype=torch.int64))

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if exploration_type() not in (ExplorationType.RANDOM, None):
            return tensordict
        action = tensordict.get(self.action_key)
        b = self.seeds.numel()
        if action.shape != (b,):
            raise ValueError(f"RowEGreedy acts on [{b}] categorical actions, got shape {tuple(action.shape)}")
        mask = None if self.action_mask_key is None else tensordict.get(self.action_mask_key, None)
        if mask is None:
            if self.action_mask_key is not None:
                raise KeyError(f"action mask key {self.action_mask_key!r} not found in the tensordict")
            n = self.spec[self.action_key].space.n
            mask = torch.ones(b, n, dtype=torch.bool)
        out = torch.empty_like(action)
        _explore(
            action.contiguous().numpy(), mask.contiguous().numpy(), self.eps.numpy(), self.seeds.numpy(),
            self.draws.numpy(), out.numpy(),
        )
        tensordict.set(self.action_key, out)
        return tensordict
