"""The dynamics of a Gymnasium env as tables, for the convergence check (:class:`~rfrl.training.
NominalModel`).

rfrl decides convergence on a model of the env, never by stepping the training env
(:class:`~rfrl.training.GreedyPathCheck`). For a Gymnasium env the model comes from:

- the env's own transition table ``unwrapped.P`` (toy-text envs): exact, also for slippery
  dynamics made of an intended move and two equally likely slips (FrozenLake's
  ``is_slippery`` is the slip probability 2/3);
- otherwise a breadth-first exploration of a separate copy of the env, restoring states
  through the state protocol, or (without one) replaying the action sequence from a seeded
  reset. The dynamics must then be deterministic; a transition that gives two different
  outcomes is a clear error.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
import torch

from rfrl.envs.gym_tabular import TabularFailureWrapper
from rfrl.training.convergence import NominalModel

__all__ = ["probe_model"]


def _shortest_path(next_state: np.ndarray, failure: np.ndarray, valid: np.ndarray, start: int, goal: int) -> int:
    depth = {start: 0}
    queue = deque([start])
    while queue:
        s = queue.popleft()
        if s == goal:
            return depth[s]
        for a in range(next_state.shape[1]):
            if valid[s, a] and not failure[s, a]:
                s2 = int(next_state[s, a])
                if s2 not in depth:
                    depth[s2] = depth[s] + 1
                    queue.append(s2)
    return 0  # unreachable: no greedy walk succeeds


def _from_table(wrapper: TabularFailureWrapper, start: int) -> NominalModel:
    raw = wrapper.env.unwrapped
    table: dict[int, dict[int, list[tuple[float, int, float, bool]]]] = raw.P
    n, a_n, goal = wrapper.num_states, wrapper.num_actions, wrapper.goal
    outcomes = np.tile(np.arange(n)[:, None, None], (1, a_n, 3))
    out_failure = np.zeros((n, a_n, 3), dtype=bool)
    out_reward = np.zeros((n, a_n, 3))
    slips = set()
    for s in range(goal):
        if all(all(term and s2 == s for _, s2, _, term in table[s][a]) for a in range(a_n)):
            continue  # an absorbing end (FrozenLake's holes and goal): never acted in
        for a in range(a_n):
            entries = table[s][a]
            probs = np.array([p for p, *_ in entries])
            if len(entries) == 1 and np.isclose(probs[0], 1.0):
                order, slip = [0, 0, 0], 0.0
            elif len(entries) == 3 and np.isclose(probs.sum(), 1.0):
                top = int(np.argmax(probs)) if not np.allclose(probs, probs[0]) else 1
                rest = [k for k in range(3) if k != top]
                if not np.isclose(probs[rest[0]], probs[rest[1]]) or probs[top] < probs[rest[0]] - 1e-12:
                    raise ValueError(_UNSUPPORTED.format(s=s, a=a, probs=probs.tolist()))
                order, slip = [top, *rest], 1.0 - float(probs[top])
            else:
                raise ValueError(_UNSUPPORTED.format(s=s, a=a, probs=probs.tolist()))
            slips.add(round(slip, 12))
            for k, j in enumerate(order):
                _, s2, r, term = entries[j]
                fail = wrapper.rule.is_failure(float(r), bool(term))
                out_failure[s, a, k] = fail
                out_reward[s, a, k] = float(r)
                outcomes[s, a, k] = s if fail else (goal if term else int(s2))
    if len(slips) != 1:
        raise ValueError(f"{type(raw).__name__}: the slip probability differs between transitions ({sorted(slips)})")
    (slip,) = slips
    next_state, failure = outcomes[:, :, 0], out_failure[:, :, 0]
    valid = np.ones((n, a_n), dtype=bool)
    return NominalModel(
        next_state=torch.from_numpy(next_state.astype(np.int64)),
        failure=torch.from_numpy(failure),
        valid=torch.from_numpy(valid),
        start=start,
        goal=goal,
        shortest_path=_shortest_path(next_state, failure, valid, start, goal),
        slip_next_state=torch.from_numpy(outcomes.astype(np.int64)),
        slip_failure=torch.from_numpy(out_failure),
        slip_reward=torch.from_numpy(out_reward),
        slip=slip,
    )


_UNSUPPORTED = (
    "the convergence check supports deterministic moves or an intended move with two equally "
    "likely slips; state {s}, action {a} has outcome probabilities {probs}"
)


class _Explorer:
    """Puts a probe env into a discovered state: by its protocol, or by replaying actions."""

    def __init__(self, wrapper: TabularFailureWrapper, seed: int) -> None:
        self.wrapper, self.seed = wrapper, seed

    def reach(self, how: Any, reseed: int = 0) -> dict[str, Any]:
        """Restores ``how`` (a state vector), or replays it (actions) after a reset seeded
        ``seed + reseed``: a replay under another seed shows whether the moves are random."""
        if self.wrapper.protocol is not None:
            return self.wrapper.set_state(how)
        observation, _ = self.wrapper.reset(seed=self.seed + reseed)
        for action in how:
            observation, *_ = self.wrapper.step(action)
        return observation

    def step(self, how: Any, action: int, reseed: int = 0) -> tuple[dict[str, Any], float, Any]:
        self.reach(how, reseed)
        observation, reward, *_ = self.wrapper.step(action)
        follow = observation["gym_state"].copy() if self.wrapper.protocol is not None else (*how, action)
        return observation, reward, follow


def _explore(wrapper: TabularFailureWrapper, start_obs: dict[str, Any], seed: int) -> NominalModel:
    n, a_n, goal = wrapper.num_states, wrapper.num_actions, wrapper.goal
    next_state = np.tile(np.arange(n)[:, None], (1, a_n))
    failure = np.zeros((n, a_n), dtype=bool)
    valid = np.ones((n, a_n), dtype=bool)
    explorer = _Explorer(wrapper, seed)
    start = int(start_obs["observation"])
    first = start_obs["gym_state"].copy() if wrapper.protocol is not None else ()
    seen = {start: first}
    queue = deque([start])
    while queue:
        s = queue.popleft()
        how = seen[s]
        mask = explorer.reach(how)["action_mask"].astype(bool)
        valid[s] = mask
        for a in np.flatnonzero(mask).tolist():
            obs, reward, follow = explorer.step(how, a)
            again, reward_again, _ = explorer.step(how, a, reseed=1)
            if (obs["observation"], bool(obs["failure"][0]), reward) != (
                again["observation"], bool(again["failure"][0]), reward_again
            ):
                raise ValueError(
                    f"{type(wrapper.env.unwrapped).__name__} is stochastic and has no transition "
                    "table (unwrapped.P): rfrl's convergence check cannot model it"
                )
            s2, fail = int(obs["observation"]), bool(obs["failure"][0])
            failure[s, a] = fail
            next_state[s, a] = s if fail else s2
            if not fail and s2 != goal and s2 not in seen:
                seen[s2] = follow
                queue.append(s2)
    return NominalModel(
        next_state=torch.from_numpy(next_state.astype(np.int64)),
        failure=torch.from_numpy(failure),
        valid=torch.from_numpy(valid),
        start=start,
        goal=goal,
        shortest_path=_shortest_path(next_state, failure, valid, start, goal),
    )


def probe_model(wrapper: TabularFailureWrapper, *, seed: int = 0) -> NominalModel:
    """The :class:`~rfrl.training.NominalModel` of a wrapped env (a copy used only for this).

    The start state is the one a reset with ``seed`` gives.
    """
    start_obs, _ = wrapper.reset(seed=seed)
    if isinstance(getattr(wrapper.env.unwrapped, "P", None), dict):
        return _from_table(wrapper, int(start_obs["observation"]))
    return _explore(wrapper, start_obs, seed)
