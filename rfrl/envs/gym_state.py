"""Restoring a Gymnasium env's state: the small protocol multi-state recovery needs, with built-ins.

Multi-state recovery puts a robot back into an earlier state, so an env must be able to say
what its state is and take it back. :class:`StateProtocol` is that contract, for one
(unbatched) Gymnasium env; the state is a flat ``int64`` vector, so TorchRL's replay-buffer
storage can keep it in the recovery history. The protocol also names the env's *tabular key*
(the state index a tabular learner and :class:`~rfrl.DangerSet` use) and its valid actions.

Built-ins, tried in order by :func:`state_protocol_for`:

- :class:`MethodState`: the env (unwrapped) has its own ``get_state()`` / ``set_state(state)``
  (rfrl's :class:`~rfrl.envs.MazeGymEnv` does);
- :class:`ToyTextState`: Gymnasium's toy-text envs (FrozenLake, CliffWalking, Taxi), whose
  whole state is the integer ``unwrapped.s``;
- :class:`MiniGridState`: MiniGrid envs: the grid (its encoding), the agent's position and
  direction, the carried object and the step count.

An env none of them fits can still train with failure prevention alone (it needs only a
discrete observation as its key); asking it for multi-state recovery is a clear error.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np

__all__ = ["MethodState", "MiniGridState", "StateProtocol", "ToyTextState", "state_protocol_for"]


@runtime_checkable
class StateProtocol(Protocol):
    """How rfrl reads and restores one Gymnasium env's state.

    ``env`` is the raw (unwrapped) env in every method.
    """

    #: a short name, shown in errors and ``rfrl train``'s output
    name: str

    def state_size(self, env: Any) -> int:
        """Length of the state vector."""
        ...

    def get_state(self, env: Any) -> np.ndarray:
        """The env's whole restorable state as a flat ``int64`` vector."""
        ...

    def set_state(self, env: Any, state: np.ndarray) -> Any:
        """Puts the env into ``state`` (from :meth:`get_state`) and returns its observation."""
        ...

    def num_keys(self, env: Any) -> int | None:
        """Number of tabular keys, or ``None`` to use the (discrete) observation as the key."""
        ...

    def key(self, env: Any, observation: Any) -> int:
        """The tabular key of the current state."""
        ...

    def valid_actions(self, env: Any, num_actions: int) -> np.ndarray:
        """``[num_actions]`` booleans: the actions that do something in the current state."""
        ...


class _DiscreteKey:
    """Keys from a ``Discrete`` observation; every action valid."""

    def num_keys(self, env: Any) -> int | None:
        return None

    def key(self, env: Any, observation: Any) -> int:
        return int(observation)

    def valid_actions(self, env: Any, num_actions: int) -> np.ndarray:
        return np.ones(num_actions, dtype=bool)


class MethodState(_DiscreteKey):
    """An env that restores itself: ``get_state()`` returns an int (or int vector),
    ``set_state(state)`` takes it back and returns the observation (or ``None``)."""

    name = "get_state/set_state"

    def __init__(self, env: Any) -> None:
        self._size = int(np.asarray(env.get_state()).size)

    def state_size(self, env: Any) -> int:
        return self._size

    def get_state(self, env: Any) -> np.ndarray:
        return np.asarray(env.get_state(), dtype=np.int64).reshape(-1)

    def set_state(self, env: Any, state: np.ndarray) -> Any:
        value = int(state[0]) if self._size == 1 else np.asarray(state, dtype=np.int64)
        observation = env.set_state(value)
        return value if observation is None else observation


class ToyTextState(_DiscreteKey):
    """Gymnasium's toy-text envs: the state is ``unwrapped.s`` (also the observation)."""

    name = "toy-text"

    def state_size(self, env: Any) -> int:
        return 1

    def get_state(self, env: Any) -> np.ndarray:
        return np.array([int(env.s)], dtype=np.int64)

    def set_state(self, env: Any, state: np.ndarray) -> Any:
        env.s = int(state[0])
        if hasattr(env, "lastaction"):
            env.lastaction = None
        return env.s


class MiniGridState:
    """MiniGrid envs: grid encoding, agent position and direction, carried object, step count.

    The tabular key is the agent's pose, ``(y * width + x) * 4 + direction``; it ignores the
    carried object and changed cells, which is exact for layouts without objects to move
    (LavaGap, Empty, SimpleCrossing, DistShift) and coarser for the others. The valid actions
    are those that do something: turning and moving forward always, ``pickup`` facing a
    pickable object with empty hands, ``drop`` when carrying and facing an empty cell,
    ``toggle`` facing a door or box; ``done`` never (a no-op in every MiniGrid task).
    """

    name = "minigrid"

    def __init__(self) -> None:
        from minigrid.core.grid import Grid
        from minigrid.core.world_object import WorldObj

        self._grid_cls, self._obj_cls = Grid, WorldObj

    def state_size(self, env: Any) -> int:
        return env.width * env.height * 3 + 2 + 1 + 3 + 1

    def get_state(self, env: Any) -> np.ndarray:
        carried = env.carrying.encode() if env.carrying is not None else (0, 0, 0)
        x, y = env.agent_pos
        return np.concatenate([
            env.grid.encode().reshape(-1).astype(np.int64),
            [int(x), int(y), int(env.agent_dir)],
            np.asarray(carried, dtype=np.int64),
            [int(env.step_count)],
        ])

    def set_state(self, env: Any, state: np.ndarray) -> Any:
        w, h = env.width, env.height
        n = w * h * 3
        state = np.asarray(state, dtype=np.int64)
        grid, _ = self._grid_cls.decode(state[:n].reshape(w, h, 3).astype(np.uint8))
        env.grid = grid
        env.agent_pos = (int(state[n]), int(state[n + 1]))
        env.agent_dir = int(state[n + 2])
        kind, color, obj_state = (int(v) for v in state[n + 3 : n + 6])
        env.carrying = None if kind == 0 else self._obj_cls.decode(kind, color, obj_state)
        env.step_count = int(state[n + 6])
        return env.gen_obs()

    def num_keys(self, env: Any) -> int | None:
        return env.width * env.height * 4

    def key(self, env: Any, observation: Any) -> int:
        x, y = env.agent_pos
        return (int(y) * env.width + int(x)) * 4 + int(env.agent_dir)

    def valid_actions(self, env: Any, num_actions: int) -> np.ndarray:
        valid = np.zeros(num_actions, dtype=bool)
        valid[: min(3, num_actions)] = True  # left, right, forward
        front = env.grid.get(*env.front_pos) if _inside(env, env.front_pos) else None
        if num_actions > 3:
            valid[3] = env.carrying is None and front is not None and front.can_pickup()
        if num_actions > 4:
            valid[4] = env.carrying is not None and front is None
        if num_actions > 5:
            valid[5] = front is not None and front.type in ("door", "box")
        return valid


def _inside(env: Any, pos: Any) -> bool:
    return 0 <= pos[0] < env.width and 0 <= pos[1] < env.height


def state_protocol_for(env: gym.Env) -> StateProtocol | None:
    """The built-in protocol that fits ``env`` (wrapped or not), or ``None``."""
    raw = env.unwrapped
    if callable(getattr(raw, "get_state", None)) and callable(getattr(raw, "set_state", None)):
        return MethodState(raw)
    if raw.__class__.__module__.startswith("minigrid."):
        return MiniGridState()
    toy_text = raw.__class__.__module__.startswith("gymnasium.envs.toy_text")
    if toy_text and isinstance(raw.observation_space, gym.spaces.Discrete):  # (``s`` exists after reset)
        return ToyTextState()
    return None
