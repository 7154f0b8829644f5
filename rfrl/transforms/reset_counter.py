"""Step budget and reset accounting: what the paper's tables count."""

from __future__ import annotations

import numba
import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite, Unbounded
from torchrl.envs import Transform

__all__ = ["COUNTER_NAMES", "ResetCounter"]

#: Per-run counters kept by :class:`ResetCounter`, in the order of :meth:`ResetCounter.counters`.
COUNTER_NAMES: tuple[str, ...] = (
    "resets",
    "failures",
    "recoveries",
    "recovery_steps",
    "episodes",
    "goals",
    "total_steps",
)


@numba.njit(cache=True)
def _count(failure, recovered, extra, terminated, done, truncated, step_count, max_steps,
           counters, out_step_count):  # pragma: no cover - compiled
    # counters rows follow COUNTER_NAMES
    for b in range(failure.shape[0]):
        cost = extra[b] + 1
        step_count[b] += cost
        counters[6, b] += cost
        # the budget ran out, or the env truncated the episode itself (MiniGrid's max_steps)
        timeout = (step_count[b] >= max_steps[b] or truncated[b]) and not terminated[b]
        if timeout:
            truncated[b] = True
            done[b] = True
        if (failure[b] and not recovered[b]) or timeout:
            counters[0, b] += 1
        if failure[b]:
            counters[1, b] += 1
        if recovered[b]:
            counters[2, b] += 1
        counters[3, b] += extra[b]
        if done[b]:
            counters[4, b] += 1
        if terminated[b] and not failure[b]:
            counters[5, b] += 1
        out_step_count[b] = step_count[b]


class ResetCounter(Transform):
    """Charges steps to each episode's budget, ends episodes at the limit, and counts resets.

    Every step costs 1 plus its ``recovery_steps`` (moving back ``d`` states costs ``d``
    steps). When an episode's steps reach ``max_steps`` without reaching the goal it is
    truncated (``truncated`` and ``done`` set, like TorchRL's ``StepCounter``).

    Manual resets are counted as the paper does: a failure that was not recovered, or an
    episode that ends at the step limit without reaching the goal, costs one reset; reaching
    the goal and starting the next episode does not. So ``resets = unrecovered failures +
    timeouts``. The per-run counters (:data:`COUNTER_NAMES`) are buffers, so they survive
    resets and go into ``state_dict()``; ``episode_steps`` (this episode's charged steps, recovery moves included; TorchRL's ``StepCounter`` writes ``step_count``, the actions) is written to
    every output.

    Keyword Args:
        max_steps: the step budget of an episode, one int or a ``[B]`` tensor (each >= 1).
        batch_size: number of runs ``B``.
        failure_key: default ``"failure"``.

    Example:
        >>> from torchrl.envs import TransformedEnv
        >>> from rfrl.envs import MazeEnv
        >>> env = TransformedEnv(MazeEnv("maze-4x4"), ResetCounter(max_steps=2, batch_size=1))
        >>> td = env.reset()
        >>> for _ in range(2):
        ...     td["action"] = torch.tensor([3])  # west: bump into the wall, stay
        ...     td = env.step(td)["next"]
        >>> td["truncated"].item(), env.transform.counters()["resets"].tolist()
        (True, [1])
    """

    def __init__(
        self,
        *,
        max_steps: int | torch.Tensor,
        batch_size: int,
        failure_key: NestedKey = "failure",
    ) -> None:
        limit = torch.as_tensor(max_steps)
        if limit.dtype.is_floating_point or limit.dtype == torch.bool:
            raise TypeError(f"max_steps must be an integer, got {max_steps!r}")
        if (limit < 1).any():
            raise ValueError(f"max_steps must be >= 1, got {max_steps!r}")
        super().__init__(in_keys=[failure_key], out_keys=["episode_steps"])
        self.failure_key = failure_key
        self.register_buffer("max_steps", limit.to(torch.int64).expand(batch_size).clone())
        self.register_buffer("episode_steps", torch.zeros(batch_size, dtype=torch.int64))
        self.register_buffer("_counters", torch.zeros(len(COUNTER_NAMES), batch_size, dtype=torch.int64))

    def __getattr__(self, name: str):
        if name in COUNTER_NAMES:
            return self._counters[COUNTER_NAMES.index(name)]
        return super().__getattr__(name)

    def counters(self) -> dict[str, torch.Tensor]:
        """The per-run counters, ``{name: [B] int64}`` (copies)."""
        return {name: getattr(self, name).clone() for name in COUNTER_NAMES}

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        b = self.episode_steps.shape[0]
        failure = next_tensordict.get(self.failure_key).reshape(-1)
        recovered = next_tensordict.get("recovered", None)
        if recovered is None:
            recovered = torch.zeros_like(failure)
            extra = torch.zeros(b, dtype=torch.int64)
        else:
            recovered = recovered.reshape(-1)
            extra = next_tensordict.get("recovery_steps").reshape(-1)
        done = next_tensordict.get("done").clone()
        truncated = next_tensordict.get("truncated", None)
        truncated = torch.zeros_like(done) if truncated is None else truncated.clone()
        step_count = torch.empty(b, 1, dtype=torch.int64)
        _count(
            failure.numpy(), recovered.numpy(), extra.numpy(),
            next_tensordict.get("terminated").reshape(-1).numpy(), done.numpy()[:, 0],
            truncated.numpy()[:, 0], self.episode_steps.numpy(), self.max_steps.numpy(),
            self._counters.numpy(), step_count.numpy()[:, 0],
        )
        next_tensordict.set("done", done)
        next_tensordict.set("truncated", truncated)
        next_tensordict.set("episode_steps", step_count)
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        rows = None if tensordict is None else tensordict.get("_reset", None)
        if rows is None:
            self.episode_steps.zero_()
        else:
            self.episode_steps.masked_fill_(rows.reshape(-1), 0)
        tensordict_reset.set("episode_steps", self.episode_steps.clone().unsqueeze(-1))
        if "truncated" not in tensordict_reset.keys():
            tensordict_reset.set("truncated", torch.zeros_like(tensordict_reset.get("done")))
        return tensordict_reset

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        raise RuntimeError("ResetCounter counts an env's steps: use it inside a TransformedEnv")

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        observation_spec["episode_steps"] = Unbounded(
            shape=(*observation_spec.shape, 1), dtype=torch.int64
        )
        return observation_spec

    def transform_output_spec(self, output_spec: Composite) -> Composite:
        output_spec = super().transform_output_spec(output_spec)
        done_spec = output_spec["full_done_spec"]
        if "truncated" not in done_spec.keys():
            done_spec["truncated"] = done_spec["done"].clone()
        return output_spec

    def __repr__(self) -> str:
        return f"{type(self).__name__}(max_steps={self.max_steps.unique().tolist()})"
