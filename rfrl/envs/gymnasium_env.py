"""Any discrete Gymnasium env as a batched TorchRL env for reset-free training.

:class:`GymnasiumEnv` is TorchRL's own :class:`~torchrl.envs.GymWrapper` over a Gymnasium
``SyncVectorEnv`` of ``B`` independent copies (one per run), each wrapped in
:class:`~rfrl.envs.gym_tabular.TabularFailureWrapper`; the vector env runs with Gymnasium's
``AutoresetMode.DISABLED``, which TorchRL maps onto its own partial resets (``"_reset"``).
What rfrl adds is restoring: ``reset(td, set_state=True)`` puts the chosen runs into the
``gym_state`` vectors of ``td`` through the env's :class:`~rfrl.envs.gym_state.StateProtocol`.
"""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Composite
from torchrl.envs import GymWrapper

from rfrl.envs.gym_model import probe_model
from rfrl.envs.gym_state import state_protocol_for
from rfrl.envs.gym_tabular import FailureRule, TabularFailureWrapper
from rfrl.training.convergence import NominalModel

__all__ = ["GymnasiumEnv", "gym_env_factory", "make_wrapped"]

GYM_PREFIX = "gym:"


def make_wrapped(env_id: str, rule: FailureRule, env_kwargs: dict[str, Any] | None = None,
                 layout_seed: int | None = None) -> TabularFailureWrapper:
    """One Gymnasium env, made without its ``TimeLimit`` (rfrl owns the step budget) and
    wrapped for rfrl. MiniGrid envs are reseeded with ``layout_seed`` (default 0) at every
    reset so that they keep one layout."""
    try:
        spec = gym.spec(env_id)
    except gym.error.Error as err:
        if env_id.startswith("MiniGrid"):
            raise ImportError(f"{env_id} needs MiniGrid: pip install minigrid ({err})") from None
        close = difflib.get_close_matches(env_id, list(gym.registry), n=3)
        hint = f"; did you mean {', '.join(map(repr, close))}?" if close else ""
        raise LookupError(f"unknown Gymnasium env {env_id!r}{hint} ({err})") from None
    try:
        env = gym.make(dataclasses.replace(spec, max_episode_steps=None), **(env_kwargs or {}))
    except TypeError as err:
        raise ValueError(f"bad --env-kwargs for {env_id}: {err}") from None
    protocol = state_protocol_for(env)
    if protocol is not None and protocol.name == "minigrid" and layout_seed is None:
        layout_seed = 0
    return TabularFailureWrapper(env, rule, protocol=protocol, reset_seed=layout_seed)


def _import_env_module(env_id: str) -> None:
    if env_id.startswith("MiniGrid"):
        try:
            import minigrid  # noqa: F401  (registers the MiniGrid ids)
        except ImportError as err:
            raise ImportError(f"{env_id} needs MiniGrid: pip install minigrid ({err})") from None


class GymnasiumEnv(GymWrapper):
    """``B`` independent copies of a discrete Gymnasium env, with failures and restorable state.

    ## Description
    TorchRL's ``GymWrapper`` around a Gymnasium ``SyncVectorEnv`` (autoreset disabled), one
    copy per run, each with rfrl's :class:`~rfrl.envs.gym_tabular.TabularFailureWrapper`.
    The env's ``TimeLimit`` is removed: the step budget belongs to
    :class:`~rfrl.transforms.ResetCounter` (an env that truncates by itself, as MiniGrid does
    at ``max_steps``, ends the episode like the budget does).

    ## Action Space
    The env's ``Discrete(n)``, as ``Categorical(n)`` (shifted to start at 0).

    ## Observation Space
    ``observation``: the tabular key ``[B]`` (``num_states - 1`` is the goal);
    ``action_mask`` ``[B, n]``; ``failure`` ``[B, 1]``; ``gym_state`` ``[B, D]`` (with a state
    protocol; also declared in ``state_spec``).

    ## Rewards
    The env's own.

    ## Episode End
    The env's termination, and every failure (even one the env carries on after).

    ## Failure and Recovery
    Failures follow the :class:`~rfrl.envs.gym_tabular.FailureRule`. With a state protocol,
    ``reset(td, set_state=True)`` restores the rows whose ``"_reset"`` is set to
    ``td["gym_state"]``, whatever the env did after the failure; without one the env trains
    with failure prevention only.

    Args:
        env_id: a registered Gymnasium id (for example ``"FrozenLake-v1"``).

    Keyword Args:
        batch_size: number of runs ``B``.
        failure_reward: a step with this reward is a failure.
        failure_on_terminate: a termination without a positive reward is a failure.
        env_kwargs: keyword arguments of ``gymnasium.make``.
        layout_seed: reseed every reset with this (MiniGrid: default 0, one fixed layout).
        seed: seeds the runs ``seed, seed + 1, ...`` (see :meth:`set_seeds`).

    Example:
        >>> env = GymnasiumEnv("FrozenLake-v1", batch_size=2, failure_on_terminate=True,
        ...                    env_kwargs={"is_slippery": False})
        >>> td = env.reset()
        >>> td["action"] = torch.tensor([2, 1])  # right, down
        >>> out = env.step(td)["next"]
        >>> out["observation"].tolist(), out["failure"].flatten().tolist()
        ([1, 4], [False, False])
    """

    def __init__(
        self,
        env_id: str,
        *,
        batch_size: int | Sequence[int] = 1,
        failure_reward: float | None = None,
        failure_on_terminate: bool = False,
        env_kwargs: dict[str, Any] | None = None,
        layout_seed: int | None = None,
        seed: int | None = None,
        **wrapper_kwargs: Any,
    ) -> None:
        if not isinstance(batch_size, int):
            (batch_size,) = tuple(batch_size)
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        _import_env_module(env_id)
        rule = FailureRule(failure_reward, failure_on_terminate)
        make = partial(make_wrapped, env_id, rule, env_kwargs, layout_seed)
        probe = make()
        vec = gym.vector.SyncVectorEnv(
            [make for _ in range(batch_size)], autoreset_mode=gym.vector.AutoresetMode.DISABLED
        )
        super().__init__(env=vec, categorical_action_encoding=True, **wrapper_kwargs)
        self.env_id = env_id
        self.rule = rule
        self._probe = probe
        self._model: NominalModel | None = None
        self._num_states, self._num_actions = probe.num_states, probe.num_actions
        self.protocol = probe.protocol
        self._supports_set_state = probe.protocol is not None
        self._pending_seeds: list[int] | None = None
        self._fix_specs()
        self.set_seeds(torch.arange(batch_size) + (0 if seed is None else int(seed)))

    def _fix_specs(self) -> None:
        (b,) = self.batch_size
        spec = self.observation_spec
        spec["action_mask"] = Binary(self._num_actions, shape=(b, self._num_actions), dtype=torch.bool)
        spec["failure"] = Binary(1, shape=(b, 1), dtype=torch.bool)
        if self.protocol is not None:
            self.state_spec = Composite(gym_state=spec["gym_state"].clone(), shape=(b,))

    # -- rfrl's env protocol -------------------------------------------------------------
    @property
    def num_states(self) -> int:
        """Tabular states: the env's keys and the goal (the last)."""
        return self._num_states

    @property
    def num_actions(self) -> int:
        return self._num_actions

    def nominal_model(self) -> NominalModel:
        """The env's dynamics as tables (see :mod:`rfrl.envs.gym_model`), computed once."""
        if self._model is None:
            self._model = probe_model(self._probe, seed=0)
        return self._model

    def set_seeds(self, seeds: torch.Tensor) -> None:
        """Seeds run ``b``'s copy with ``seeds[b]`` at the next full reset."""
        seeds = torch.as_tensor(seeds, dtype=torch.int64).reshape(-1)
        if seeds.numel() != self.batch_size[0]:
            raise ValueError(f"need {self.batch_size[0]} seeds, got {seeds.numel()}")
        self.seeds = seeds.clone()
        self._pending_seeds = [int(s) for s in seeds.tolist()]

    def _set_seed(self, seed: int | None) -> None:
        self.set_seeds(torch.arange(self.batch_size[0]) + (0 if seed is None else int(seed)))

    # -- TorchRL hooks -------------------------------------------------------------------
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        if kwargs.pop("set_state", None):
            return self._restore(tensordict)
        rows = None if tensordict is None else tensordict.get("_reset", None)
        if self._pending_seeds is not None and (rows is None or bool(rows.all())):
            kwargs["seed"], self._pending_seeds = self._pending_seeds, None
            tensordict = None if tensordict is None else tensordict.exclude("_reset")
        return super()._reset(tensordict, **kwargs)

    def _restore(self, tensordict: TensorDictBase | None) -> TensorDictBase:
        if tensordict is None or "gym_state" not in tensordict:
            raise KeyError("reset(set_state=True) needs a 'gym_state' entry to restore")
        (b,) = self.batch_size
        rows = tensordict.get("_reset", None)
        rows = torch.ones(b, dtype=torch.bool) if rows is None else rows.reshape(b)
        states = tensordict.get("gym_state").reshape(b, -1).numpy()
        envs: list[TabularFailureWrapper] = self._env.envs
        pending = getattr(self._env, "_autoreset_envs", None)
        for r in rows.nonzero().flatten().tolist():
            envs[r].set_state(states[r])
            if pending is not None:  # the vector env awaits a reset of an ended copy: the restore is it
                pending[r] = False
        current = [e.current_observation() for e in envs]
        stacked = {k: np.stack([np.asarray(o[k]) for o in current]) for k in current[0]}
        out = TensorDict(self.read_obs(stacked), batch_size=self.batch_size)
        false = torch.zeros(b, 1, dtype=torch.bool)
        out.update({"done": false, "terminated": false.clone(), "truncated": false.clone()})
        return out


def gym_env_factory(
    env_id: str,
    *,
    failure_reward: float | None = None,
    failure_on_terminate: bool = False,
    env_kwargs: dict[str, Any] | None = None,
    layout_seed: int | None = None,
) -> Callable[..., GymnasiumEnv]:
    """An env factory (``factory(*, batch_size) -> GymnasiumEnv``) for the registry, with the
    attributes ``rfrl train`` reads: ``default_max_steps`` (the env's own step limit, else
    200) and ``supports_recovery`` (whether a state protocol restores it).

    The env is made once here, so a bad id, kwargs or failure rule fail now.
    """
    _import_env_module(env_id)
    rule = FailureRule(failure_reward, failure_on_terminate)
    probe = make_wrapped(env_id, rule, env_kwargs, layout_seed)
    spec = gym.spec(env_id)
    raw = probe.env.unwrapped
    limit = spec.max_episode_steps or getattr(raw, "max_steps", None) or 200

    def factory(*, batch_size: int = 1, **kwargs: Any) -> GymnasiumEnv:
        if kwargs.pop("slip", None) is not None:
            raise ValueError(f"{env_id} has its own dynamics: --slip applies to rfrl's mazes only")
        return GymnasiumEnv(
            env_id, batch_size=batch_size, failure_reward=failure_reward,
            failure_on_terminate=failure_on_terminate, env_kwargs=env_kwargs,
            layout_seed=layout_seed, **kwargs,
        )

    factory.default_max_steps = int(limit)  # type: ignore[attr-defined]
    factory.supports_recovery = probe.protocol is not None  # type: ignore[attr-defined]
    factory.protocol_name = probe.protocol.name if probe.protocol is not None else None  # type: ignore[attr-defined]
    factory.failure_rule = rule.describe()  # type: ignore[attr-defined]
    factory.__doc__ = f"Gymnasium's {env_id} ({rule.describe()} is a failure)"
    return factory
