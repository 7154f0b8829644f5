"""Failure prevention (paper section 3.2): mask recorded and predicted unsafe actions."""

from __future__ import annotations

from collections.abc import Callable

import numba
import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite
from torchrl.envs import Transform

from rfrl.danger_set import DangerSet
from rfrl.keyed_danger_set import KeyedDangerSet

__all__ = ["FailurePrevention", "UnsafeActionPredictor"]

#: ``predictor(states_B, tensordict) -> [B, A]`` booleans, ``True`` where an action is
#: predicted to fail (the perception plugins implement this).
UnsafeActionPredictor = Callable[[torch.Tensor, TensorDictBase], torch.Tensor]


@numba.njit(cache=True)
def _narrow(unsafe, states, valid, masks, out_allowed, out_dead_end):  # pragma: no cover - compiled
    num_actions = valid.shape[1]
    for b in range(states.shape[0]):
        s = states[b]
        if s < 0 or s >= unsafe.shape[1]:
            raise ValueError("FailurePrevention: observation outside the DangerSet's states")
        out_dead_end[b] = False
        if masks[b]:
            found = False
            for a in range(num_actions):
                ok = valid[b, a] and not unsafe[b, s, a]
                out_allowed[b, a] = ok
                found = found or ok
            if found:
                continue
            out_dead_end[b] = True
        for a in range(num_actions):
            out_allowed[b, a] = valid[b, a]


class FailurePrevention(Transform):
    """Records failing actions in ``A_d(s)`` and masks them out of exploration and greedy choice.

    After every step and reset the transform writes
    ``action_mask = valid(s) & ~A_d(s) & ~predicted(s)`` (Eq. 5 of the paper), where
    ``valid(s)`` is the env's own ``action_mask`` (the mask is only ever narrowed, never
    widened), ``A_d`` is the shared :class:`~rfrl.DangerSet` and ``predicted(s)`` comes from an
    optional predictor of unsafe actions (added to ``A_d`` too, as the paper's prior
    knowledge). A failing step (``failure`` set) adds ``(s_t, a_t)`` to ``A_d``.

    **All-masked states.** When every valid action of a state is in ``A_d`` the mask falls
    back to ``valid(s)``: the learner explores among all valid actions rather than crash
    (TorchRL's masked sampling raises on an all-``False`` row). ``dead_end`` reports those rows.

    The ``mask`` flag switches masking per run: with ``mask=False`` the set is still recorded
    (the *standard* and *msr* methods report it and recovery ranks states by it) but the
    ``action_mask`` stays ``valid(s)``. Like TorchRL's ``ActionMask`` the action spec's mask is
    kept in sync, so ``env.rand_action()`` respects it.

    With a :class:`~rfrl.keyed_danger_set.KeyedDangerSet` the observation is first turned into its key
    (:meth:`~rfrl.keyed_danger_set.KeyedDangerSet.key_of`: exact for integers, a grid cell for continuous
    observations) and ``A_d`` is looked up sparsely; the rule is the same.

    Args:
        danger_set: the shared :class:`~rfrl.DangerSet` (dense) or
            :class:`~rfrl.keyed_danger_set.KeyedDangerSet` (sparse, keyed on observations).

    Keyword Args:
        mask: mask unsafe actions (``True``) or only record them, one bool or ``[B]`` bools.
        predictor: optional :data:`UnsafeActionPredictor` consulted on every new state.
        observation_key: the tabular state key (an integer per run). Default ``"observation"``.
        action_key: default ``"action"``.
        mask_key: the env's valid-action mask, narrowed in place. Default ``"action_mask"``.
        failure_key: boolean failure flag of a step. Default ``"failure"``.
        update_action_spec: keep the action spec's mask in sync (like ``ActionMask``).

    Example:
        >>> from torchrl.envs import TransformedEnv
        >>> from rfrl.envs import MazeEnv
        >>> env = MazeEnv("maze-4x4", batch_size=1)
        >>> ds = DangerSet(batch_size=1, num_states=16, num_actions=4)
        >>> env = TransformedEnv(env, FailurePrevention(ds))
        >>> td = env.reset()
        >>> td["action"] = torch.tensor([2])  # east, onto free floor
        >>> td = env.step(td)["next"]
        >>> td["action"] = torch.tensor([1])  # south, into the obstacle at (1, 1)
        >>> env.step(td)["next", "failure"].item(), env.reset()["action_mask"].tolist()
        (True, [[True, True, True, True]])
        >>> ds.lookup(torch.tensor([1])).tolist()
        [[False, True, False, False]]
    """

    def __init__(
        self,
        danger_set: DangerSet,
        *,
        mask: bool | torch.Tensor = True,
        predictor: UnsafeActionPredictor | None = None,
        observation_key: NestedKey = "observation",
        action_key: NestedKey = "action",
        mask_key: NestedKey = "action_mask",
        failure_key: NestedKey = "failure",
        update_action_spec: bool = True,
    ) -> None:
        if not isinstance(danger_set, (DangerSet, KeyedDangerSet)):
            raise TypeError(f"danger_set must be a DangerSet or KeyedDangerSet, got {type(danger_set).__name__}")
        if predictor is not None and not callable(predictor):
            raise TypeError(f"predictor must be callable, got {type(predictor).__name__}")
        super().__init__(in_keys=[observation_key, mask_key], out_keys=[mask_key, "dead_end"])
        self.danger_set = danger_set
        flags = torch.as_tensor(mask, dtype=torch.bool).expand(danger_set.batch_size).clone()
        self.register_buffer("mask", flags)
        self._mask_none = not bool(flags.any())
        self.register_load_state_dict_post_hook(FailurePrevention._after_load)
        self.predictor = predictor
        self.observation_key = observation_key
        self.action_key = action_key
        self.mask_key = mask_key
        self.failure_key = failure_key
        self.update_action_spec = update_action_spec

    @staticmethod
    def _after_load(module: FailurePrevention, incompatible_keys: object) -> None:
        module._mask_none = not bool(module.mask.any())

    # -- the mask -----------------------------------------------------------------------
    def narrow(self, states: torch.Tensor, valid: torch.Tensor, tensordict: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """``(action_mask, dead_end)`` for ``[B]`` states whose valid actions are ``valid``."""
        if self.predictor is not None:
            predicted = self.predictor(states, tensordict)
            self.danger_set.add(states, predicted & valid)
        if self._mask_none:
            return valid, torch.zeros(valid.shape[:-1], dtype=torch.bool)
        allowed = torch.empty_like(valid)
        dead_end = torch.empty(valid.shape[:-1], dtype=torch.bool)
        if isinstance(self.danger_set, KeyedDangerSet):
            # the looked-up rows as a one-state table per run: the same kernel, the same rule
            unsafe = self.danger_set.lookup(states).unsqueeze(1).numpy()
            states = torch.zeros(states.shape[0], dtype=torch.int64)
        else:
            unsafe = self.danger_set.unsafe_np
        _narrow(unsafe, states.numpy(), valid.numpy(), self.mask.numpy(), allowed.numpy(), dead_end.numpy())
        return allowed, dead_end

    def _write_mask(self, tensordict: TensorDictBase) -> TensorDictBase:
        states = self.danger_set.key_of(tensordict.get(self.observation_key))
        valid = tensordict.get(self.mask_key)
        allowed, dead_end = self.narrow(states, valid, tensordict)
        tensordict.set(self.mask_key, allowed)
        tensordict.set("dead_end", dead_end.unsqueeze(-1))
        if self.update_action_spec and self.parent is not None:
            self.container.full_action_spec[self.action_key].update_mask(allowed)
        return tensordict

    def record(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> None:
        """Adds the failing ``(s_t, a_t)`` pairs of a transition to ``A_d``."""
        failure = next_tensordict.get(self.failure_key).reshape(-1)
        self.danger_set.record(
            self.danger_set.key_of(tensordict.get(self.observation_key)), tensordict.get(self.action_key), failure
        )

    # -- TorchRL hooks ------------------------------------------------------------------
    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        self.record(tensordict, next_tensordict)
        return self._write_mask(next_tensordict)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._write_mask(tensordict_reset)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Without an env: records the transition's failures (if it has a ``"next"``) and masks."""
        if "next" in tensordict.keys():
            next_td = tensordict.get("next")
            if self.failure_key in next_td.keys(True):
                self.record(tensordict, next_td)
            if self.observation_key in next_td.keys(True):
                self._write_mask(next_td)
        return self._write_mask(tensordict)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        for key in (self.observation_key, self.mask_key):
            if key not in observation_spec.keys(True):
                raise KeyError(
                    f"FailurePrevention needs {key!r} in the observation spec; found "
                    f"{sorted(map(str, observation_spec.keys(True, True)))}"
                )
        mask_spec = observation_spec[self.mask_key]
        observation_spec["dead_end"] = mask_spec.__class__(
            1, shape=(*mask_spec.shape[:-1], 1), dtype=torch.bool, device=mask_spec.device
        )
        return observation_spec

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(masking={int(self.mask.sum())}/{self.mask.numel()} runs, "
            f"predictor={self.predictor is not None})"
        )
