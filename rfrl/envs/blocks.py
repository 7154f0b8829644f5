"""Block stacking (paper section 4.3, Tables 6-7) as a symbolic, batched TorchRL env."""

from __future__ import annotations

from collections.abc import Sequence

import numba
import torch
from tensordict import TensorDictBase

from rfrl.envs import block_rules
from rfrl.envs.tabular_env import TabularEnv
from rfrl.training.convergence import NominalModel

__all__ = ["BlocksEnv", "block_tables"]

#: The empty target (state 0) and the goal A-B-C-D.
START = block_rules.state_index(())
GOAL = block_rules.state_index(block_rules.GOAL)


def block_tables() -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """The task as ``[S, A]`` tables over :data:`~rfrl.envs.block_rules.STACKS`.

    Returns:
        ``(valid, failure, next_state, standing)``: which blocks are unplaced (the valid
        actions), whether placing one makes the stack fall, the state it leads to (the state
        itself when it falls or when the action is invalid), and ``[S]`` which stacks stand.

    Example:
        >>> valid, failure, next_state, standing = block_tables()
        >>> a = block_rules.state_index("A")
        >>> valid[a].tolist(), failure[a].tolist()  # on A: B and C stand, D falls
        ([False, True, True, True], [False, False, False, True])
        >>> block_rules.stack_name(int(next_state[a, 1])), int(standing.sum())
        ('AB', 7)
    """
    s, n = block_rules.NUM_STATES, block_rules.NUM_ACTIONS
    valid = torch.zeros(s, n, dtype=torch.bool)
    failure = torch.zeros(s, n, dtype=torch.bool)
    next_state = torch.arange(s).unsqueeze(-1).repeat(1, n)
    standing = torch.tensor([not block_rules.falls(stack) for stack in block_rules.STACKS])
    for i, stack in enumerate(block_rules.STACKS):
        for a in range(n):
            if a in stack:
                continue
            valid[i, a] = True
            new = (*stack, a)
            if block_rules.falls(new):
                failure[i, a] = True
            else:
                next_state[i, a] = block_rules.state_index(new)
    return valid, failure, next_state, standing


@numba.njit(cache=True)
def _blocks_step(state, action, valid, failure, next_state, goal,
                 out_state, out_reward, out_failure, out_terminated):  # pragma: no cover - compiled
    num_actions = valid.shape[1]
    for b in range(state.shape[0]):  # check every row before changing any
        a = action[b]
        if a < 0 or a >= num_actions:
            raise ValueError("BlocksEnv: action outside 0..3 (place A, B, C or D)")
        if not valid[state[b], a]:
            raise ValueError("BlocksEnv: invalid action, that block is already on the stack")
    for b in range(state.shape[0]):
        s, a = state[b], action[b]
        fail = failure[s, a]
        p = next_state[s, a]
        state[b] = p
        out_state[b] = p
        out_failure[b] = fail
        at_goal = p == goal
        out_terminated[b] = fail or at_goal
        out_reward[b] = -1.0 if fail else (1.0 if at_goal else 0.0)


@numba.njit(cache=True)
def _blocks_reset(state, rows, new, restore, start, standing, out_state):  # pragma: no cover - compiled
    if restore:  # check every row before changing any
        for b in range(state.shape[0]):
            if rows[b]:
                p = new[b]
                if p < 0 or p >= standing.shape[0]:
                    raise ValueError("BlocksEnv: state to restore lies outside 0..64")
                if not standing[p]:
                    raise ValueError("BlocksEnv: cannot restore a stack that falls over")
    for b in range(state.shape[0]):
        if rows[b]:
            state[b] = new[b] if restore else start
        out_state[b] = state[b]


class BlocksEnv(TabularEnv):
    """A robot arm stacks four blocks at a target in an order it has to learn.

    ## Description
    The paper's real-world task (section 4.3) without the arm: four blocks, A (purple), B
    (green), C (orange) and D (blue), are placed one at a time on a target stack. The rules
    (:mod:`rfrl.envs.block_rules`): A must be at the bottom; D must be above C; D must be
    above B but not directly on B. So A-B-C-D is the only full stack that stands. ``B``
    independent runs share the rules (batch size ``[B]``); the dynamics are deterministic.

    ## Action Space
    ``Categorical(4)``: pick and place block A (0), B (1), C (2) or D (3) on top of the
    stack. Only the unplaced blocks are valid (``action_mask``); an invalid action or one
    outside 0..3 is a ``ValueError``.

    ## Observation Space
    ``observation`` and ``stack``: the state number of the stack (bottom first, numbered as
    :data:`~rfrl.envs.block_rules.STACKS`, 65 states; ``stack`` is the restorable state, also
    declared in ``state_spec``); ``action_mask``: ``[4]`` the unplaced blocks; ``failure``:
    ``[1]``, ``True`` on the step whose block made the stack fall.

    ## Rewards
    +1 for completing A-B-C-D, -1 for a stack that falls (a failure), 0 for any other placement.

    ## Episode End
    ``terminated`` at the goal or at a failure. On a failure the state stays the stack before
    the failing block (the fallen block is not part of it; as the maze robot stays in its
    cell). The env never truncates; the step budget belongs to
    :class:`~rfrl.transforms.ResetCounter`.

    ## Failure and Recovery
    ``reset(td, set_state=True)`` puts the runs whose ``"_reset"`` is set at ``td["stack"]``
    (any stack that stands: restoring a stack that falls, or a number outside 0..64, is a
    ``ValueError``), which is how :class:`~rfrl.transforms.MultiStateRecovery` unstacks the
    blocks back to an earlier state. A-C-B stands but is a dead end: its one valid action (D)
    always fails.

    Keyword Args:
        batch_size: number of independent runs ``B`` (an int or a one-element shape).
        seed: seeds the runs with ``seed, seed + 1, ...`` (kept for the env protocol: the
            dynamics draw no random numbers).
        device: only ``"cpu"`` is supported.

    Example:
        >>> env = BlocksEnv(batch_size=2)
        >>> td = env.reset()
        >>> td["observation"].tolist(), td["action_mask"][0].tolist()
        ([0, 0], [True, True, True, True])
        >>> td["action"] = torch.tensor([0, 3])  # A on the empty target; D on it (falls)
        >>> out = env.step(td)["next"]
        >>> [block_rules.stack_name(s) for s in out["observation"].tolist()]
        ['A', '-']
        >>> out["failure"].squeeze(-1).tolist(), out["reward"].squeeze(-1).tolist()
        ([False, True], [0.0, -1.0])
    """

    state_key = "stack"

    def __init__(
        self,
        *,
        batch_size: int | Sequence[int] = 1,
        seed: int | None = None,
        device: str | torch.device = "cpu",
    ) -> None:
        super().__init__(batch_size=batch_size, device=device)
        (b,) = self.batch_size
        self.valid_SA, self.failure_SA, self.next_state_SA, self.standing_S = block_tables()
        self._valid_np = self.valid_SA.numpy()
        self._failure_np = self.failure_SA.numpy()
        self._next_np = self.next_state_SA.numpy()
        self._standing_np = self.standing_S.numpy()
        self._state = torch.full((b,), START, dtype=torch.int64)
        self._make_tabular_spec(block_rules.NUM_STATES, block_rules.NUM_ACTIONS)
        self.set_seeds(torch.arange(b) + (0 if seed is None else int(seed)))

    @property
    def num_states(self) -> int:
        """Number of stacks (tabular state keys), reachable or not: 65."""
        return block_rules.NUM_STATES

    @property
    def num_actions(self) -> int:
        """Number of blocks: 4."""
        return block_rules.NUM_ACTIONS

    def nominal_model(self) -> NominalModel:
        """The dynamics as tables (for the convergence check): from the empty target, the goal
        A-B-C-D is 4 placements away. Ties are strict: A, B, C, D are actions 0-3, so with
        ties going to the lowest action an untrained Q-table would already stack the goal."""
        return NominalModel(
            next_state=self.next_state_SA.clone(),
            failure=self.failure_SA.clone(),
            valid=self.valid_SA.clone(),
            start=START,
            goal=GOAL,
            shortest_path=block_rules.NUM_ACTIONS,
            strict_ties=True,
        )

    # -- dynamics -----------------------------------------------------------------------
    def _output(self, state: torch.Tensor, failure: torch.Tensor, terminated: torch.Tensor,
                reward: torch.Tensor | None) -> TensorDictBase:
        mask = self.valid_SA[state]
        # like TorchRL's ActionMask: rand_action() then only places unplaced blocks
        self.action_spec.update_mask(mask.clone())
        return self._tabular_output(state, mask, failure, terminated, reward)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        (b,) = self.batch_size
        action = tensordict.get("action").reshape(b).to(torch.int64)
        state = torch.empty(b, dtype=torch.int64)
        reward = torch.empty(b, 1, dtype=torch.float32)
        failure = torch.empty(b, 1, dtype=torch.bool)
        terminated = torch.empty(b, 1, dtype=torch.bool)
        _blocks_step(
            self._state.numpy(), action.numpy(), self._valid_np, self._failure_np, self._next_np,
            GOAL, state.numpy(), reward.numpy()[:, 0], failure.numpy()[:, 0], terminated.numpy()[:, 0],
        )
        return self._output(state, failure, terminated, reward)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        (b,) = self.batch_size
        rows, new = self._reset_request(tensordict, bool(kwargs.get("set_state")))
        restore = new is not None
        new = self._state if new is None else new  # (unused without a restore)
        out = torch.empty(b, dtype=torch.int64)  # a copy: _step updates the state in place
        _blocks_reset(self._state.numpy(), rows.numpy(), new.numpy(), restore, START, self._standing_np, out.numpy())
        false = torch.zeros(b, 1, dtype=torch.bool)
        return self._output(out, false, false.clone(), None)

    def extra_repr(self) -> str:
        return f"blocks={''.join(block_rules.BLOCKS)}, goal={block_rules.stack_name(GOAL)}, batch_size={tuple(self.batch_size)}"
