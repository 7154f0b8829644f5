"""The block-stacking task on a simulated Kinova JACO2 arm (PyBullet), as a batched TorchRL env."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Unbounded

from rfrl.envs.block_rules import (
    BLOCKS,
    GOAL,
    NUM_ACTIONS,
    NUM_STATES,
    STACKS,
    falls,
    stack_name,
    state_index,
)
from rfrl.envs.jaco.layout import BlockLayout
from rfrl.envs.jaco.stacker import MODES, BlockStacker
from rfrl.envs.tabular_env import TabularEnv
from rfrl.training.convergence import NominalModel

__all__ = ["JacoBlocksEnv"]

_GOAL_STATE = state_index(GOAL)


class JacoBlocksEnv(TabularEnv):
    """A JACO2 arm stacks blocks A, B, C, D at a target; the order is what it must learn.

    ## Description
    The paper's block-stacking task (section 4.3) on a simulated Kinova JACO2 6-DOF arm with
    three fingers (the project's own URDF, :mod:`rfrl.envs.jaco.urdf`) in PyBullet. ``B``
    independent runs (batch size ``[B]``), each with its own physics client and world: a
    table, the arm, four blocks at fixed start positions and a fixed target. A stack that
    breaks a rule (:mod:`rfrl.envs.block_rules`) is pushed over and falls physically; the state
    is read from the simulated block poses.

    ## Action Space
    ``Categorical(4)``: pick and place block A, B, C or D on the target stack. Only the blocks
    not yet in the stack are valid (``action_mask``); a placed block is a ``ValueError``.

    ## Observation Space
    ``observation`` and ``stack``: the state number of the stack read from the poses (the
    numbering of :data:`~rfrl.envs.block_rules.STACKS`, 65 states, 0 the empty target);
    ``stack`` is the restorable state, also in ``state_spec``. ``action_mask``:
    ``[4]`` the unplaced blocks. ``failure``: ``[1]``, ``True`` on the step whose stack fell.
    ``block_poses``: ``[4, 7]`` float32 positions and quaternions (xyzw) of A-D.

    ## Rewards
    +1 for reaching the goal A-B-C-D, -1 for a failure (a stack that fell), 0 otherwise.

    ## Episode End
    ``terminated`` at the goal or at a failure. After a failure the env puts the stack back as
    it was before the failing action (the fallen block is picked up), so the observation is
    that stack and the next step starts from a standing stack. The env never truncates; the
    step budget belongs to :class:`~rfrl.transforms.ResetCounter`.

    ## Failure and Recovery
    ``reset(td, set_state=True)`` puts the runs whose ``"_reset"`` is set into the stack
    ``td["stack"]``, which is how :class:`~rfrl.transforms.MultiStateRecovery` moves back:
    in ``"full"`` mode the arm unstacks and restacks blocks, in ``"fast"`` mode the simulator
    restores the state saved when the run first stood that stack. A plain reset clears the
    target the same way. A stack that would fall cannot be restored (``ValueError``).

    ## Modes
    ``"fast"`` (default): the block is set kinematically on the stack top and the physics
    settles briefly (a few milliseconds a step). ``"full"``: the arm moves through its
    inverse-kinematics pick-and-place, physics stepped throughout
    (:data:`~rfrl.envs.jaco.timing.PICK_AND_PLACE_SECONDS` of simulated time a step).

    ## Randomness
    None: the physics is deterministic, so a run's numbers depend only on its actions. Seeds
    are kept (:meth:`set_seeds`) for the env contract.

    Args:
        layout: the table's :class:`~rfrl.envs.jaco.layout.BlockLayout` (default positions).

    Keyword Args:
        batch_size: number of independent runs ``B`` (an int or a one-element shape).
        mode: ``"fast"`` or ``"full"``.
        seed: seeds the runs with ``seed, seed + 1, ...``.
        device: only ``"cpu"`` is supported.

    Example:
        >>> env = JacoBlocksEnv(batch_size=2)
        >>> td = env.reset()
        >>> td["action"] = torch.tensor([0, 1])   # A on the empty target; B on the empty target
        >>> out = env.step(td)["next"]
        >>> out["observation"].tolist(), out["failure"].flatten().tolist(), out["reward"].flatten().tolist()
        ([1, 0], [False, True], [0.0, -1.0])
        >>> out["action_mask"].tolist()
        [[False, True, True, True], [True, True, True, True]]
        >>> env.close()
    """

    state_key = "stack"

    def __init__(
        self,
        layout: BlockLayout | None = None,
        *,
        batch_size: int | Sequence[int] = 1,
        mode: str = "fast",
        seed: int | None = None,
        device: str | torch.device = "cpu",
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        super().__init__(batch_size=batch_size, device=device)
        self.mode = mode
        self.layout = layout or BlockLayout()
        (b,) = self.batch_size
        self.robots: list[BlockStacker] = []
        try:
            for _ in range(b):
                self.robots.append(BlockStacker(self.layout, mode=mode))
        except BaseException:
            self._close_robots()
            raise
        self._make_tabular_spec(
            NUM_STATES, NUM_ACTIONS, block_poses=Unbounded(shape=(b, NUM_ACTIONS, 7), dtype=torch.float32),
        )
        self.set_seeds(torch.arange(b) + (0 if seed is None else int(seed)))

    @property
    def num_states(self) -> int:
        """Number of stacks (tabular state keys): 65."""
        return NUM_STATES

    @property
    def num_actions(self) -> int:
        return NUM_ACTIONS

    def nominal_model(self) -> NominalModel:
        """The rules' transition table (for the convergence check), the symbolic block env's:
        placing an unplaced block on the stack, a failure (staying put) when it falls."""
        next_state = torch.arange(NUM_STATES).unsqueeze(-1).repeat(1, NUM_ACTIONS)
        failure = torch.zeros(NUM_STATES, NUM_ACTIONS, dtype=torch.bool)
        valid = torch.zeros(NUM_STATES, NUM_ACTIONS, dtype=torch.bool)
        for s, stack in enumerate(STACKS):
            for a in range(NUM_ACTIONS):
                if a in stack:
                    continue
                valid[s, a] = True
                new = (*stack, a)
                if falls(new):
                    failure[s, a] = True
                else:
                    next_state[s, a] = state_index(new)
        # strict ties, as the symbolic env: with ties going to the lowest action an untrained
        # Q-table would already stack A, B, C, D
        return NominalModel(next_state=next_state, failure=failure, valid=valid, start=0,
                            goal=_GOAL_STATE, shortest_path=len(GOAL), strict_ties=True)

    def state_observations(self) -> dict[str, torch.Tensor]:
        """``{"block_poses": [65, 4, 7]}``: the poses the env shows in each symbolic state.

        A learner that reads the poses (and keys ``A_d`` on them) gets its convergence check
        from this table: the greedy action of stack ``s`` is the network's on these poses. Each
        standing stack is built once in a scratch simulation, as fast mode builds it (the
        same poses to about 1e-6); a stack that cannot stand is never a state the robot is in,
        and its row holds the empty table's poses. Fast mode only: in full mode the arm places
        the blocks itself, and the poses its placements reach are not tabulated.
        """
        if self.mode != "fast":
            raise NotImplementedError("state_observations: the poses of every stack are known in fast mode only")
        scratch = BlockStacker(self.layout, mode="fast")
        try:
            poses = np.empty((NUM_STATES, NUM_ACTIONS, 7), dtype=np.float32)
            for s, stack in enumerate(STACKS):
                standing = not any(falls(stack[:n]) for n in range(1, len(stack) + 1))
                scratch.restore(stack if standing else ())
                poses[s] = scratch.block_poses()
        finally:
            scratch.close()
        return {"block_poses": torch.from_numpy(poses)}

    # -- dynamics -----------------------------------------------------------------------
    def _observe(self, failure: torch.Tensor, terminated: torch.Tensor, reward: torch.Tensor | None) -> TensorDictBase:
        (b,) = self.batch_size
        state = torch.empty(b, dtype=torch.int64)
        mask = torch.empty(b, NUM_ACTIONS, dtype=torch.bool)
        poses = np.empty((b, NUM_ACTIONS, 7), dtype=np.float32)
        for i, robot in enumerate(self.robots):
            poses[i] = robot.block_poses()
            stack = robot.world.read().stack
            if stack != robot.stack:  # the poses are the truth; a mismatch is a simulator fault
                raise RuntimeError(
                    f"run {i}: the block poses show {stack_name(stack)} but the robot stacked {stack_name(robot.stack)}"
                )
            state[i] = state_index(stack)
            mask[i] = torch.tensor(robot.unplaced())
        self.action_spec.update_mask(mask.clone())  # so rand_action picks unplaced blocks only
        return self._tabular_output(state, mask, failure, terminated, reward, block_poses=torch.from_numpy(poses))

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        (b,) = self.batch_size
        actions = tensordict.get("action").reshape(b).tolist()
        for i, a in enumerate(actions):
            if not 0 <= a < NUM_ACTIONS:
                raise ValueError(f"JacoBlocksEnv: action {a} of run {i} is not a block 0..3 ({', '.join(BLOCKS)})")
        failure = torch.zeros(b, 1, dtype=torch.bool)
        goal = torch.zeros(b, 1, dtype=torch.bool)
        for i, (robot, a) in enumerate(zip(self.robots, actions)):
            outcome = robot.place(a)
            failure[i, 0] = outcome.failure
            goal[i, 0] = outcome.stack == GOAL
        reward = torch.where(failure, -1.0, torch.where(goal, 1.0, 0.0)).to(torch.float32)
        return self._observe(failure, failure | goal, reward)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        (b,) = self.batch_size
        rows, restore = self._reset_request(tensordict, bool(kwargs.get("set_state")))
        if restore is not None:
            wanted = restore.tolist()
            for i in rows.nonzero().flatten().tolist():  # check every row before changing any
                if not 0 <= wanted[i] < NUM_STATES:
                    raise ValueError(f"JacoBlocksEnv: stack state {wanted[i]} of run {i} is not in 0..{NUM_STATES - 1}")
                if any(falls(STACKS[wanted[i]][:n]) for n in range(1, len(STACKS[wanted[i]]) + 1)):
                    raise ValueError(f"JacoBlocksEnv: run {i} cannot stand the stack {stack_name(wanted[i])}: it falls over")
            targets = {i: STACKS[wanted[i]] for i in rows.nonzero().flatten().tolist()}
        else:
            targets = {i: () for i in rows.nonzero().flatten().tolist()}
        for i, stack in targets.items():
            self.robots[i].restore(stack)
        false = torch.zeros(b, 1, dtype=torch.bool)
        return self._observe(false, false.clone(), None)

    # -- lifetime -----------------------------------------------------------------------
    def _close_robots(self) -> None:
        for robot in self.robots:
            robot.close()

    def close(self, *, raise_if_closed: bool = True) -> None:
        """Frees every run's physics client."""
        self._close_robots()
        super().close(raise_if_closed=raise_if_closed)

    def extra_repr(self) -> str:
        return f"mode={self.mode!r}, batch_size={tuple(self.batch_size)}"
