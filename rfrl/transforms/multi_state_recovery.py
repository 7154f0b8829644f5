"""Multi-state recovery (paper section 3.1): after a failure, go back to the best recent state."""

from __future__ import annotations

import numba
import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Binary, Composite, Unbounded
from torchrl.envs import Transform

from rfrl.danger_set import DangerSet
from rfrl.keyed_danger_set import KeyedDangerSet
from rfrl.recovery_target import recover_in_place
from rfrl.state_history import KEY, VALID, StateHistory

__all__ = ["MultiStateRecovery"]


@numba.njit(cache=True)
def _copy_rows(dst, src, rows):  # pragma: no cover - compiled
    for b in range(rows.shape[0]):
        if rows[b]:
            for f in range(dst.shape[1]):
                dst[b, f] = src[b, f]


@numba.njit(cache=True)
def _clear_rows(dst, rows):  # pragma: no cover - compiled
    for b in range(rows.shape[0]):
        if rows[b]:
            dst[b] = False


_KEEP = frozenset({"reward", "done", "terminated", "truncated", "_reset"})


class MultiStateRecovery(Transform):
    """Turns a failure's ``done`` into a restore-state step, so the episode goes on.

    The transform keeps the history ``S_N`` of the last ``N`` visited states of every run
    (:class:`~rfrl.StateHistory`, the current state included). When a step fails it records
    the failing action in ``A_d`` (the shared :class:`~rfrl.DangerSet`), scores every state of
    the history by ``θ(s) = |valid(s) \\ A_d(s)|`` (Eq. 1-3), and picks ``S_r*``: the state of
    maximal θ, the nearest one on a tie (Eq. 4; ``d = 0``, stay and try another action, is
    allowed). It then restores the base env to ``S_r*`` with ``reset(td, set_state=True)`` for
    the failing rows, drops the ``d`` newer states from the history, and rewrites the step's
    output: the observation is the restored state's, ``done``/``terminated`` are cleared, and
    ``recovered`` / ``recovery_steps`` (= ``d``, the cost of reversing ``d`` moves) are set.
    ``failure`` and the failure reward stay, so learners treat the transition as terminal.

    With ``N = 0`` a run keeps no history and a failure ends its episode (a manual reset).
    ``N`` may differ per run. The env must support ``set_state`` (``_supports_set_state``,
    restorable keys in ``state_spec``); the transform should come first in the stack, since it
    restores the base env directly.

    With a :class:`~rfrl.keyed_danger_set.KeyedDangerSet` the history stores each state's key
    (:meth:`~rfrl.keyed_danger_set.KeyedDangerSet.key_of`) and θ reads ``A_d`` sparsely.

    Args:
        danger_set: the shared :class:`~rfrl.DangerSet` (or a
            :class:`~rfrl.keyed_danger_set.KeyedDangerSet`).

    Keyword Args:
        history_length: ``N >= 0``, one int or a ``[B]`` tensor. Default 3 (the paper's).
        observation_key: the tabular state key. Default ``"observation"``.
        action_key: default ``"action"``.
        mask_key: the env's valid-action mask (read before failure prevention narrows it).
        failure_key: boolean failure flag. Default ``"failure"``.

    Example:
        >>> from torchrl.envs import TransformedEnv
        >>> from rfrl.envs import MazeEnv
        >>> ds = DangerSet(batch_size=1, num_states=16, num_actions=4)
        >>> env = TransformedEnv(MazeEnv("maze-4x4"), MultiStateRecovery(ds, history_length=3))
        >>> td = env.reset()
        >>> for a in (2, 1):  # east, then south into the obstacle at (1, 1)
        ...     td["action"] = torch.tensor([a])
        ...     td = env.step(td)["next"]
        >>> td["failure"].item(), td["done"].item(), td["recovered"].item()
        (True, False, True)
        >>> # θ(cell 1) = 3 after the failure, θ(start) = 4: back one step to the start
        >>> td["observation"].item(), td["recovery_steps"].item()
        (0, 1)
    """

    def __init__(
        self,
        danger_set: DangerSet,
        *,
        history_length: int | torch.Tensor = 3,
        observation_key: NestedKey = "observation",
        action_key: NestedKey = "action",
        mask_key: NestedKey = "action_mask",
        failure_key: NestedKey = "failure",
    ) -> None:
        if not isinstance(danger_set, (DangerSet, KeyedDangerSet)):
            raise TypeError(f"danger_set must be a DangerSet or KeyedDangerSet, got {type(danger_set).__name__}")
        n = torch.as_tensor(history_length)
        if n.dtype.is_floating_point or n.dtype == torch.bool:
            raise TypeError(f"history_length N must be an integer, got {history_length!r}")
        if (n < 0).any():
            raise ValueError(f"history_length N must be >= 0, got {history_length!r}")
        super().__init__(in_keys=[observation_key, failure_key], out_keys=["recovered", "recovery_steps"])
        self.danger_set = danger_set
        self.history = StateHistory(n, batch_size=danger_set.batch_size)
        self.observation_key = observation_key
        self.action_key = action_key
        self.mask_key = mask_key
        self.failure_key = failure_key
        self._state_keys: list[NestedKey] | None = None
        self._any_enabled = bool(self.history.enabled.any())
        self._keyed = isinstance(danger_set, KeyedDangerSet)

    # -- helpers ------------------------------------------------------------------------
    @property
    def state_keys(self) -> list[NestedKey]:
        """The base env's restorable keys (its ``state_spec``)."""
        if self._state_keys is None:
            env = self._base_env()
            keys = list(env.state_spec.keys(True, True))
            if not keys:
                raise RuntimeError(
                    f"{type(env).__name__} declares no restorable state in state_spec; "
                    "multi-state recovery cannot restore it"
                )
            self._state_keys = keys
        return self._state_keys

    def _base_env(self):
        cached = getattr(self, "_cached_base", None)
        if cached is not None:
            return cached
        env = self.container
        if env is None:
            raise RuntimeError(
                "MultiStateRecovery restores states through its env: use it inside a TransformedEnv"
            )
        base = env.base_env
        if self._any_enabled and not base._supports_set_state:
            raise RuntimeError(
                f"{type(base).__name__} cannot restore states (_supports_set_state is False): "
                "multi-state recovery (N > 0) needs reset(td, set_state=True); use N = 0"
            )
        self._cached_base = base
        return base

    def _entry(self, tensordict: TensorDictBase) -> dict[NestedKey, torch.Tensor]:
        data = {key: tensordict.get(key) for key in self.state_keys}
        data[KEY] = self.danger_set.key_of(tensordict.get(self.observation_key))
        data[VALID] = tensordict.get(self.mask_key)
        return data

    def _zeros(self, tensordict: TensorDictBase) -> None:
        b = tensordict.batch_size
        tensordict.set("recovered", torch.zeros(*b, 1, dtype=torch.bool))
        tensordict.set("recovery_steps", torch.zeros(*b, 1, dtype=torch.int64))

    # -- TorchRL hooks ------------------------------------------------------------------
    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        failure = next_tensordict.get(self.failure_key).reshape(-1)
        self.danger_set.record(
            self.danger_set.key_of(tensordict.get(self.observation_key)), tensordict.get(self.action_key), failure
        )
        if not self._any_enabled:
            self._zeros(next_tensordict)
            return next_tensordict
        self.history.push(self._entry(next_tensordict), ~failure)
        if self._keyed and not bool(failure.any()):  # nothing to recover: skip the lookups
            self._zeros(next_tensordict)
            return next_tensordict
        b = failure.shape[0]
        recover = torch.empty(b, dtype=torch.bool)
        slot = torch.empty(b, dtype=torch.int64)
        k = torch.empty(b, dtype=torch.int64)
        recover_in_place(
            *self._unsafe_and_history(failure), recover.numpy(), slot.numpy(), k.numpy(),
        )
        next_tensordict.set("recovered", recover.unsqueeze(-1))
        next_tensordict.set("recovery_steps", k.unsqueeze(-1))
        if recover.any():
            self._restore(next_tensordict, recover, self.history.gather(slot, self.state_keys))
        return next_tensordict

    def _unsafe_and_history(self, failure: torch.Tensor) -> tuple:
        """The arguments of :func:`~rfrl.recovery_target.recover_in_place` up to ``valid``."""
        cursor, length, ring, keys, valid = self.history.arrays()
        unsafe = self.danger_set.unsafe_np if isinstance(self.danger_set, DangerSet) else None
        if unsafe is None:
            # a sparse set: look up the history's keys and index them by slot instead
            n, b = keys.shape
            unsafe = self.danger_set.lookup(torch.from_numpy(keys).T).numpy()  # [B, N, A]
            keys = np.ascontiguousarray(np.broadcast_to(np.arange(n, dtype=np.int64)[:, None], (n, b)))
        return unsafe, failure.numpy(), self.history.enabled.numpy(), cursor, length, ring, keys, valid

    def _restore(self, next_tensordict: TensorDictBase, recover: torch.Tensor, target: TensorDictBase) -> None:
        """Puts the failing runs back into ``target`` and rewrites their step output in place
        (the step's output tensors are fresh, so nothing else sees the change)."""
        base = self._base_env()
        target.set("_reset", recover.unsqueeze(-1))
        # the env's own set-state hook (what reset(td, set_state=True) calls), without the
        # done bookkeeping of a new episode: the episode goes on
        restored = base._reset(target, set_state=True)
        rows = recover.numpy()
        b = rows.shape[0]
        if getattr(self, "_copy_keys", None) is None:
            next_keys = set(next_tensordict.keys(True, True))
            self._copy_keys = [
                key for key in restored.keys(True, True)
                if key not in _KEEP and key != self.failure_key and key in next_keys
            ]
        for key in self._copy_keys:
            value = next_tensordict.get(key)
            if not value.is_contiguous():
                value = value.contiguous()
                next_tensordict.set(key, value)
            _copy_rows(value.view(b, -1).numpy(), restored.get(key).reshape(b, -1).numpy(), rows)
        for key in ("done", "terminated"):
            _clear_rows(next_tensordict.get(key).view(b).numpy(), rows)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        rows = None if tensordict is None else tensordict.get("_reset", None)
        rows = (
            torch.ones(self.history.batch_size, dtype=torch.bool) if rows is None else rows.reshape(-1)
        )
        if self._any_enabled:
            self.history.clear(rows)
            self.history.push(self._entry(tensordict_reset), rows)
        self._zeros(tensordict_reset)
        return tensordict_reset

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        raise RuntimeError(
            "MultiStateRecovery restores states through its env: use it inside a TransformedEnv "
            "(for the selection rule alone see rfrl.recovery_target.select_recovery)"
        )

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        if self.container is not None:
            self._base_env()  # fail now, not at the first failure, on an env that cannot restore
        for key in (self.observation_key, self.mask_key, self.failure_key):
            if key not in observation_spec.keys(True):
                raise KeyError(
                    f"MultiStateRecovery needs {key!r} in the observation spec; found "
                    f"{sorted(map(str, observation_spec.keys(True, True)))}"
                )
        shape = (*observation_spec.shape, 1)
        observation_spec["recovered"] = Binary(1, shape=shape, dtype=torch.bool)
        observation_spec["recovery_steps"] = Unbounded(shape=shape, dtype=torch.int64)
        return observation_spec

    def __repr__(self) -> str:
        n = self.history.capacity
        return f"{type(self).__name__}(N={n.unique().tolist() if n.numel() else []})"
