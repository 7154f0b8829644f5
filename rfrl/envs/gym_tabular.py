"""A Gymnasium wrapper that gives any discrete env rfrl's keys: state key, mask, failure, state.

:class:`TabularFailureWrapper` turns one Gymnasium env into what rfrl's transforms read, as a
``Dict`` observation that TorchRL's ``GymWrapper`` converts into tensordict entries:

- ``observation``: the tabular key (the discrete observation, or the state protocol's key);
  a successful end (the goal) maps to one extra key, ``num_states - 1``, so that every env
  has a single goal state whatever the agent's pose there;
- ``action_mask``: the valid actions (the protocol's, else all);
- ``failure``: the paper's Eq. 2, by one of two rules (:class:`FailureRule`): the step's
  reward equals a failure reward, or the episode terminates without a positive reward;
- ``gym_state``: the restorable state vector (only with a :class:`~rfrl.envs.gym_state.
  StateProtocol`).

A failure always ends the episode here (``terminated``), even where the env itself goes on
(CliffWalking sends the agent back to the start and carries on): what follows a failure is
rfrl's to decide, a manual reset or a recovery that restores an earlier state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rfrl.envs.gym_state import StateProtocol

__all__ = ["FailureRule", "TabularFailureWrapper"]

_BIG = 2**62


@dataclass(frozen=True)
class FailureRule:
    """Which transitions are failures.

    Attributes:
        reward: a step whose reward equals this is a failure (Eq. 2: ``r(s, a) = r(failure)``).
        on_terminate: a step that terminates the episode without a positive reward is a
            failure (the goal is a termination with a positive reward).
    """

    reward: float | None = None
    on_terminate: bool = False

    def __post_init__(self) -> None:
        if (self.reward is None) == (not self.on_terminate):
            raise ValueError(
                "define failures by exactly one rule: a failure reward (--failure-reward R) "
                "or termination outside the goal (--failure-on-terminate)"
            )
        if self.reward is not None and not np.isfinite(self.reward):
            raise ValueError(f"the failure reward must be a finite number, got {self.reward}")

    def is_failure(self, reward: float, terminated: bool) -> bool:
        """Whether a step with this reward and termination fails."""
        if self.reward is not None:
            return bool(np.isclose(reward, self.reward))
        return bool(terminated) and reward <= 0.0

    def describe(self) -> str:
        if self.reward is not None:
            return f"reward == {self.reward:g}"
        return "termination without a positive reward"


class TabularFailureWrapper(gym.Wrapper):
    """Gives a discrete Gymnasium env the tensordict keys of rfrl's pipeline (see the module).

    Args:
        env: a Gymnasium env with a ``Discrete`` action space, and a ``Discrete``
            observation space unless ``protocol`` provides the tabular key.
        rule: the :class:`FailureRule`.

    Keyword Args:
        protocol: how to read and restore the state (``None``: failure prevention only).
        reset_seed: reseed the env with this at every reset, so layout-drawing envs
            (MiniGrid) keep one layout; ``None`` keeps the env's own random stream.
    """

    def __init__(
        self,
        env: gym.Env,
        rule: FailureRule,
        *,
        protocol: StateProtocol | None = None,
        reset_seed: int | None = None,
    ) -> None:
        super().__init__(env)
        if not isinstance(env.action_space, spaces.Discrete):
            raise ValueError(
                f"rfrl needs a discrete action space (a Discrete space), got {env.action_space}"
            )
        self.rule = rule
        self.protocol = protocol
        self.reset_seed = reset_seed
        raw = env.unwrapped
        keys = protocol.num_keys(raw) if protocol is not None else None
        if keys is None:
            if not isinstance(env.observation_space, spaces.Discrete):
                raise ValueError(
                    f"a tabular learner needs a discrete state: the observation space "
                    f"{env.observation_space} is not Discrete and rfrl knows no state key for "
                    f"{type(raw).__name__}"
                )
            keys = int(env.observation_space.n)
            self._offset = int(env.observation_space.start)
        else:
            self._offset = 0
        self.num_actions = int(env.action_space.n)
        self._action_start = int(env.action_space.start)
        #: tabular states: the env's keys and the goal
        self.num_states = keys + 1
        self.goal = keys
        fields: dict[str, spaces.Space] = {
            "observation": spaces.Discrete(self.num_states),
            "action_mask": spaces.MultiBinary(self.num_actions),
            "failure": spaces.MultiBinary(1),
        }
        if protocol is not None:
            size = protocol.state_size(raw)
            fields["gym_state"] = spaces.Box(-_BIG, _BIG, (size,), np.int64)
        self.observation_space = spaces.Dict(fields)
        self._last: dict[str, Any] | None = None

    # -- observation -------------------------------------------------------------------
    def _observe(self, observation: Any, *, failure: bool = False, goal: bool = False) -> dict[str, Any]:
        raw = self.env.unwrapped
        if goal:
            key = self.goal
            valid = np.ones(self.num_actions, dtype=np.int8)
        else:
            key = self.protocol.key(raw, observation) if self.protocol is not None else int(observation)
            key -= self._offset
            if not 0 <= key < self.goal:
                raise ValueError(f"state key {key} outside 0..{self.goal - 1} for {type(raw).__name__}")
            valid = (
                self.protocol.valid_actions(raw, self.num_actions)
                if self.protocol is not None
                else np.ones(self.num_actions, dtype=bool)
            ).astype(np.int8)
        out: dict[str, Any] = {
            "observation": key,
            "action_mask": valid,
            "failure": np.array([failure], dtype=np.int8),
        }
        if self.protocol is not None:
            out["gym_state"] = self.protocol.get_state(raw)
        self._last = out
        return out

    def current_observation(self) -> dict[str, Any]:
        """The observation of the current state (as the last reset, step or restore gave it)."""
        if self._last is None:
            raise RuntimeError("call reset() before reading the observation")
        return self._last

    # -- gymnasium API -----------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
        if self.reset_seed is not None:
            seed = self.reset_seed
        observation, info = self.env.reset(seed=seed, options=options)
        return self._observe(observation), info

    def step(self, action: Any) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        observation, reward, terminated, truncated, info = self.env.step(int(action) + self._action_start)
        reward = float(reward)
        failure = self.rule.is_failure(reward, terminated)
        goal = bool(terminated) and not failure
        return self._observe(observation, failure=failure, goal=goal), reward, bool(terminated or failure), bool(truncated), info

    def set_state(self, state: np.ndarray) -> dict[str, Any]:
        """Restores ``state`` (a ``gym_state`` vector) and returns the new observation."""
        if self.protocol is None:
            raise RuntimeError(f"{type(self.env.unwrapped).__name__} has no state protocol: it cannot be restored")
        observation = self.protocol.set_state(self.env.unwrapped, np.asarray(state, dtype=np.int64))
        return self._observe(observation)
