"""When has a run converged? The greedy-policy check used by every method and table."""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import torch

from rfrl.danger_set import DangerSet

__all__ = ["VALUE_TOLERANCE", "GreedyPathCheck", "NominalModel"]

#: A stochastic run's greedy policy succeeds when its value at the start is within this much
#: of the optimal value (one step's reward in the mazes; see :class:`GreedyPathCheck`).
VALUE_TOLERANCE = 0.02


@dataclass(frozen=True)
class NominalModel:
    """An env's dynamics as tables, for evaluating greedy policies without stepping the env.

    Attributes:
        next_state: ``[S, A]`` the state each action leads to without slipping.
        failure: ``[S, A]`` whether that move fails.
        valid: ``[S, A]`` which actions are valid.
        start: the start state.
        goal: the goal state.
        shortest_path: moves on a shortest failure-free path from start to goal.
        slip_next_state: ``[S, A, 3]`` optional outcomes of a slipping env: the intended move
            and the two moves it slips into (each with probability ``slip / 2``).
        slip_failure: ``[S, A, 3]`` whether each of those outcomes fails.
        slip_reward: ``[S, A, 3]`` the reward of each outcome.
        slip: the slip probability built into the env's dynamics (FrozenLake's slippery ice
            is 2/3); :class:`GreedyPathCheck` uses it for runs that set none of their own.
        strict_ties: a greedy walk through a state whose allowed actions tie for the best
            Q-value fails (the learner's choice there is a coin toss), instead of taking the
            lowest tied action. For tasks whose lowest actions happen to be the solution (the
            block task: A, B, C, D are actions 0-3), where the lowest-action rule would call
            an untrained Q-table converged. Deterministic runs only.
    """

    next_state: torch.Tensor
    failure: torch.Tensor
    valid: torch.Tensor
    start: int
    goal: int
    shortest_path: int
    slip_next_state: torch.Tensor | None = None
    slip_failure: torch.Tensor | None = None
    slip_reward: torch.Tensor | None = None
    slip: float = 0.0
    strict_ties: bool = False


@numba.njit(cache=True)
def _refresh(q, states, valid, unsafe, masks, goal, strict, greedy, dirty):  # pragma: no cover - compiled
    num_actions = q.shape[2]
    for b in range(states.shape[0]):
        s = states[b]
        if s < 0 or s >= valid.shape[0]:
            raise ValueError("GreedyPathCheck: state out of range")
        if s == goal:
            continue
        masked = masks[b]
        if masked:  # the all-masked fallback of FailurePrevention: use the valid actions
            masked = False
            for a in range(num_actions):
                if valid[s, a] and not unsafe[b, s, a]:
                    masked = True
                    break
        best, choice, tied = -np.inf, 0, False
        for a in range(num_actions):
            if valid[s, a] and not (masked and unsafe[b, s, a]):
                if q[b, s, a] > best:
                    best, choice, tied = q[b, s, a], a, False
                elif q[b, s, a] == best:
                    tied = True
        if strict and tied:
            choice = -1  # the learner's choice here is a coin toss: no walk through it succeeds
        if greedy[b, s] != choice:
            greedy[b, s] = choice
            dirty[b] = True


@numba.njit(cache=True, inline="always")
def _walk_one(greedy_row, next_state, failure, start, goal, moves):  # pragma: no cover - compiled
    p = start
    for _ in range(moves):
        if p == goal:
            return True
        a = greedy_row[p]
        if a < 0 or failure[p, a]:
            return False
        p = next_state[p, a]
    return p == goal


@numba.njit(cache=True)
def _values(policy, valid, outcomes, outcome_failure, outcome_reward, goal, slip, gamma, optimal):  # pragma: no cover
    """Discounted values of every state: of the fixed ``policy``, or optimal (value iteration).

    A failure or reaching the goal ends the episode (no bootstrap), as in learning.
    """
    num_states, num_actions = valid.shape
    probs = (1.0 - slip, 0.5 * slip, 0.5 * slip)
    value = np.zeros(num_states)
    for _ in range(10_000):
        new = np.zeros(num_states)
        for s in range(num_states):
            if s == goal:
                continue
            best = -np.inf
            for a in range(num_actions):
                if optimal:
                    if not valid[s, a]:
                        continue
                elif a != policy[s]:
                    continue
                v = 0.0
                for k in range(3):
                    p = probs[k]
                    if p == 0.0:
                        continue
                    v += p * outcome_reward[s, a, k]
                    s2 = outcomes[s, a, k]
                    if not outcome_failure[s, a, k] and s2 != goal:
                        v += p * gamma * value[s2]
                best = max(best, v)
            new[s] = best
        change = np.max(np.abs(new - value))
        value = new
        if change < 1e-9:
            break
    return value


@numba.njit(cache=True)
def _walk(greedy, rows, dirty, success, next_state, failure, start, goal, moves, slip, gamma,
          valid, outcomes, outcome_failure, outcome_reward, threshold):  # pragma: no cover - compiled
    for b in range(rows.shape[0]):
        if not rows[b] or not dirty[b]:
            continue
        if slip[b] > 0.0:
            v = _values(greedy[b], valid, outcomes, outcome_failure, outcome_reward, goal, slip[b],
                        gamma[b], False)
            success[b] = v[start] >= threshold[b]
        else:
            success[b] = _walk_one(greedy[b], next_state, failure, start, goal, moves[b])
        dirty[b] = False


class GreedyPathCheck:
    """Decides after every episode whether each run's greedy policy is good enough.

    The greedy policy is the argmax of the run's Q-values among the actions its method
    allows (masked by ``A_d`` for *fp* and *rfrl*, with the same all-masked fallback as
    :class:`~rfrl.transforms.FailurePrevention`; ties go to the lowest action index, no
    exploration). It is evaluated on the env's model, never by stepping the env:

    - deterministic runs succeed when the greedy walk from the start reaches the goal in
      exactly the shortest-path number of moves;
    - stochastic runs (``slip > 0``) succeed when the greedy policy's expected discounted
      return from the start, computed exactly from the model (a failure and the goal end the
      episode, as in learning), is within :data:`VALUE_TOLERANCE` of the optimal value. Under
      slips the best policy may take a longer, safer route, rely on slipping, or (when every
      route is too risky for the discount) keep away from the obstacles; a value criterion
      recognises all of these, a path criterion would never fire.

    A run has **converged at episode e** when episodes ``e, ..., e + K - 1`` all end with a
    successful check; its episodes and steps to converge are counted up to the end of ``e``.

    The check keeps each run's greedy action table ``[B, S]`` and refreshes the one state a
    step can change (the Q-values and ``A_d`` of ``s_t``); a run is evaluated again only when
    its table changed.

    Args:
        model: the env's :class:`NominalModel`.

    Keyword Args:
        batch_size: number of runs ``B``.
        danger_set: the shared ``A_d``.
        masks: ``[B]`` which runs mask with ``A_d``.
        slip: ``[B]`` each run's slip probability (0 for deterministic runs).
        gamma: ``[B]`` each run's discount (for the stochastic value criterion).
    """

    def __init__(
        self,
        model: NominalModel,
        *,
        batch_size: int,
        danger_set: DangerSet,
        masks: torch.Tensor,
        slip: torch.Tensor,
        gamma: float | torch.Tensor = 0.9,
    ) -> None:
        self.model = model
        self.batch_size = batch_size
        self.danger_set = danger_set
        self.masks = masks.clone()
        s, a = model.next_state.shape
        self.num_states, self.num_actions = s, a
        slip = torch.as_tensor(slip, dtype=torch.float64).expand(batch_size).clone()
        if model.strict_ties and (model.slip > 0 or bool((slip > 0).any())):
            raise ValueError("strict ties in the greedy check apply to deterministic runs only")
        if model.slip > 0:  # the env's own slips
            slip = torch.where(slip > 0, slip, torch.tensor(model.slip, dtype=torch.float64))
        if (slip > 0).any() and (model.slip_next_state is None or model.slip_reward is None):
            raise ValueError("this env's model has no slip outcomes: it cannot check stochastic runs")
        gamma = torch.as_tensor(gamma, dtype=torch.float64).expand(batch_size).clone()
        self._gamma_np = gamma.numpy()
        self._slip_np = slip.numpy()
        self._next_np = model.next_state.numpy()
        self._failure_np = model.failure.numpy()
        self._valid_np = model.valid.numpy()
        if model.slip_next_state is None or model.slip_reward is None:
            self._outcomes_np = np.zeros((s, a, 3), np.int64)
            self._outcome_failure_np = np.zeros((s, a, 3), np.bool_)
            self._outcome_reward_np = np.zeros((s, a, 3))
        else:
            self._outcomes_np = model.slip_next_state.numpy()
            self._outcome_failure_np = model.slip_failure.numpy()
            self._outcome_reward_np = model.slip_reward.double().numpy()
        self._moves_np = np.full(batch_size, model.shortest_path, np.int64)
        no_policy = np.zeros(s, np.int64)
        optimal = {
            (p, g): _values(
                no_policy, self._valid_np, self._outcomes_np, self._outcome_failure_np,
                self._outcome_reward_np, model.goal, p, g, True,
            )[model.start]
            for p, g in set(zip(self._slip_np.tolist(), self._gamma_np.tolist())) if p > 0
        }
        #: ``[B]`` the optimal value at the start of each stochastic run (NaN for the others)
        self.optimal_value = torch.tensor(
            [optimal.get((p, g), float("nan")) for p, g in zip(self._slip_np.tolist(), self._gamma_np.tolist())],
            dtype=torch.float64,
        )
        self._threshold_np = (self.optimal_value - VALUE_TOLERANCE).numpy()
        # an all-zero Q table: the first valid action everywhere
        first = model.valid.float().argmax(-1)
        if model.strict_ties:  # ... unless the first is one of several tied ones
            first = torch.where(model.valid.sum(-1) > 1, -1, first)
        self.greedy = first.to(torch.int8).unsqueeze(0).repeat(batch_size, 1)  # small: stays in cache
        self.dirty = torch.ones(batch_size, dtype=torch.bool)
        self.success = torch.zeros(batch_size, dtype=torch.bool)

    def refresh(self, q_values_BSA: torch.Tensor, states: torch.Tensor) -> None:
        """Recomputes the greedy action of ``states[b]`` from the Q-table ``q_values_BSA``."""
        _refresh(
            q_values_BSA.numpy(), states.numpy(), self._valid_np, self.danger_set.unsafe_np,
            self.masks.numpy(), self.model.goal, self.model.strict_ties, self.greedy.numpy(), self.dirty.numpy(),
        )

    def walk(self, rows: torch.Tensor | None = None) -> torch.Tensor:
        """``[B]`` whether each run's greedy policy succeeds, re-evaluated for ``rows`` (default
        all) whose greedy table changed since their last evaluation."""
        if rows is None:
            rows = torch.ones(self.batch_size, dtype=torch.bool)
        _walk(
            self.greedy.numpy(), rows.numpy(), self.dirty.numpy(), self.success.numpy(),
            self._next_np, self._failure_np, self.model.start, self.model.goal, self._moves_np,
            self._slip_np, self._gamma_np, self._valid_np, self._outcomes_np,
            self._outcome_failure_np, self._outcome_reward_np, self._threshold_np,
        )
        return self.success
