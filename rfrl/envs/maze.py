"""Grid maze navigation: the paper's 4x4 and 11x11 mazes as a batched TorchRL env."""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np
import torch
from tensordict import TensorDictBase

from rfrl.envs.maze_layout import ACTION_NAMES, MazeLayout
from rfrl.envs.tabular_env import TabularEnv
from rfrl.row_random import STREAMS, uniform
from rfrl.training.convergence import NominalModel

__all__ = ["MazeEnv"]

_SLIP_STREAM = STREAMS["maze-slip"]


@numba.njit(cache=True)
def _maze_step(position, action, slip, seeds, draws, target, blocked, goal, perpendicular,
               out_position, out_reward, out_failure, out_terminated):  # pragma: no cover - compiled
    num_actions = perpendicular.shape[0]
    for b in range(position.shape[0]):
        a = action[b]
        if a < 0 or a >= num_actions:
            raise ValueError("MazeEnv: action outside 0..3 (N, S, E, W)")
        if slip[b] > 0.0:
            u = uniform(seeds[b], _SLIP_STREAM, draws[b])
            draws[b] += 1
            if u >= 1.0 - slip[b]:
                a = perpendicular[a, 1 if u >= 1.0 - 0.5 * slip[b] else 0]
        i = position[b] * num_actions + a
        fail = blocked[i]
        p = position[b] if fail else target[i]
        position[b] = p
        out_position[b] = p
        out_failure[b] = fail
        at_goal = p == goal
        out_terminated[b] = fail or at_goal
        out_reward[b] = -5.0 if fail else (1.0 if at_goal else -0.02)


@numba.njit(cache=True)
def _maze_reset(position, rows, new, restore, start, obstacles, out_position):  # pragma: no cover - compiled
    num_cells = obstacles.shape[0]
    if restore:  # check every row before changing any
        for b in range(position.shape[0]):
            if rows[b]:
                p = new[b]
                if p < 0 or p >= num_cells:
                    raise ValueError("MazeEnv: position to restore lies outside the maze")
                if obstacles[p]:
                    raise ValueError("MazeEnv: cannot restore a robot into an obstacle cell")
    for b in range(position.shape[0]):
        if rows[b]:
            position[b] = new[b] if restore else start
        out_position[b] = position[b]


class MazeEnv(TabularEnv):
    """A robot navigates a grid maze from the start (upper left) to the goal (lower right).

    ## Description
    ``B`` independent runs share one layout (batch size ``[B]``); each run has its own seed
    and slip probability, so one env can hold a whole sweep.

    ## Action Space
    ``Categorical(4)``: 0 north, 1 south, 2 east, 3 west. Every action is valid in every cell
    (``action_mask`` is all ``True``).

    ## Observation Space
    ``observation`` and ``position``: the cell index ``row * width + col`` (``position`` is
    the restorable state, also declared in ``state_spec``); ``action_mask``: ``[4]`` valid
    actions; ``failure``: ``[1]``, ``True`` on the step that hit an obstacle.

    ## Rewards
    +1 for reaching the goal, -5 for moving into an obstacle (a failure), -0.02 for any other
    move. A move off the grid leaves the robot in place with the step reward (as FrozenLake).

    ## Episode End
    ``terminated`` at the goal or at a failure (the robot stays in the cell it moved from).
    The env never truncates; the step budget belongs to :class:`~rfrl.transforms.ResetCounter`.

    ## Failure and Recovery
    ``reset(td, set_state=True)`` puts the runs whose ``"_reset"`` is set at ``td["position"]``,
    which is how :class:`~rfrl.transforms.MultiStateRecovery` moves a robot back.

    ## Stochastic dynamics
    With probability ``1 - slip`` the intended move happens, otherwise one of the two
    perpendicular moves, each with ``slip / 2`` (``slip=0.2`` is the paper's 0.8 / 0.1 / 0.1).
    A slip into an obstacle is a failure.

    Args:
        layout: a :class:`~rfrl.envs.MazeLayout`, a built-in name (``"maze-4x4"``,
            ``"maze-11x11"``) or a path to a layout file.

    Keyword Args:
        batch_size: number of independent runs ``B`` (an int or a one-element shape).
        slip: slip probability in ``[0, 1]``, a float or a ``[B]`` tensor.
        seed: seeds the runs with ``seed, seed + 1, ...`` (see :meth:`set_seeds` for explicit
            per-run seeds).
        device: only ``"cpu"`` is supported.

    Example:
        >>> env = MazeEnv("maze-4x4", batch_size=2)
        >>> td = env.reset()
        >>> td["observation"].tolist()
        [0, 0]
        >>> td["action"] = torch.tensor([2, 1])  # east, south
        >>> env.step(td)["next", "observation"].tolist()
        [1, 4]
    """

    state_key = "position"

    def __init__(
        self,
        layout: MazeLayout | str = "maze-11x11",
        *,
        batch_size: int | Sequence[int] = 1,
        slip: float | torch.Tensor = 0.0,
        seed: int | None = None,
        device: str | torch.device = "cpu",
    ) -> None:
        super().__init__(batch_size=batch_size, device=device)
        self.layout = layout if isinstance(layout, MazeLayout) else MazeLayout.from_name(layout)
        (b,) = self.batch_size
        slip_t = torch.as_tensor(slip, dtype=torch.float32)
        if slip_t.dim() > 1 or (slip_t.dim() == 1 and slip_t.numel() != b):
            raise ValueError(f"slip must be a float or a [{b}] tensor, got shape {tuple(slip_t.shape)}")
        slip_t = slip_t.expand(b).clone()
        if ((slip_t < 0) | (slip_t > 1)).any() or torch.isnan(slip_t).any():
            raise ValueError(f"slip must be a probability in [0, 1], got {slip}")
        self.slip = slip_t
        target, blocked = self.layout.transition_tables()
        self.target_SA, self.blocked_SA = target, blocked
        # perpendicular actions of N, S, E, W: (left turn, right turn)
        self._perpendicular_np = np.array([[3, 2], [2, 3], [0, 1], [1, 0]], dtype=np.int64)
        self._target_np = target.reshape(-1).numpy()
        self._blocked_np = blocked.reshape(-1).numpy()
        self._slip_np = self.slip.numpy()
        self._obstacles_np = self.layout.obstacle_mask().numpy()
        self._num_actions = len(ACTION_NAMES)
        self._position = torch.full((b,), self.layout.start, dtype=torch.int64)
        self._make_tabular_spec(self.layout.num_cells, self._num_actions)
        self.set_seeds(torch.arange(b) + (0 if seed is None else int(seed)))

    @property
    def num_states(self) -> int:
        """Number of cells (tabular state keys)."""
        return self.layout.num_cells

    @property
    def num_actions(self) -> int:
        return self._num_actions

    def nominal_model(self) -> NominalModel:
        """The dynamics as tables (for the convergence check and rendering): the intended
        moves, and the three outcomes (intended, slip left, slip right) of every action."""
        stay = torch.arange(self.num_states).unsqueeze(-1)
        next_state = torch.where(self.blocked_SA, stay, self.target_SA)
        perpendicular = torch.from_numpy(self._perpendicular_np)
        moves = torch.stack([torch.arange(4), perpendicular[:, 0], perpendicular[:, 1]], -1)  # [A, 3]
        return NominalModel(
            next_state=next_state,
            failure=self.blocked_SA.clone(),
            valid=torch.ones_like(self.blocked_SA),
            start=self.layout.start,
            goal=self.layout.goal,
            shortest_path=int(self.layout.shortest_path_length or 0),
            slip_next_state=next_state[:, moves],
            slip_failure=self.blocked_SA[:, moves],
            slip_reward=torch.where(
                self.blocked_SA[:, moves], -5.0,
                torch.where(next_state[:, moves] == self.layout.goal, 1.0, -0.02),
            ),
        )

    # -- seeding ------------------------------------------------------------------------
    def set_seeds(self, seeds: torch.Tensor) -> None:
        """Seeds run ``b`` with ``seeds[b]`` (its slips depend on nothing else) and restarts
        its random stream."""
        super().set_seeds(seeds)
        self.draws = torch.zeros_like(self.seeds)

    # -- dynamics -----------------------------------------------------------------------
    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        (b,) = self.batch_size
        position = torch.empty(b, dtype=torch.int64)
        reward = torch.empty(b, 1, dtype=torch.float32)
        failure = torch.empty(b, 1, dtype=torch.bool)
        terminated = torch.empty(b, 1, dtype=torch.bool)
        _maze_step(
            self._position.numpy(), tensordict.get("action").numpy(), self._slip_np,
            self.seeds.numpy(), self.draws.numpy(), self._target_np, self._blocked_np,
            self.layout.goal, self._perpendicular_np, position.numpy(), reward.numpy()[:, 0],
            failure.numpy()[:, 0], terminated.numpy()[:, 0],
        )
        return self._tabular_output(position, self._action_mask(position), failure, terminated, reward)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        (b,) = self.batch_size
        rows, new = self._reset_request(tensordict, bool(kwargs.get("set_state")))
        restore = new is not None
        new = self._position if new is None else new  # (unused without a restore)
        # a copy is handed out: _step updates the internal position in place
        out = torch.empty(b, dtype=torch.int64)
        _maze_reset(
            self._position.numpy(), rows.numpy(), new.numpy(), restore, self.layout.start,
            self._obstacles_np, out.numpy(),
        )
        false = torch.zeros(b, 1, dtype=torch.bool)
        return self._tabular_output(out, self._action_mask(out), false, false.clone(), None)

    def _action_mask(self, position: torch.Tensor) -> torch.Tensor:
        """``[B, A]`` the valid moves in each run's cell: all of them (a bump into the border
        leaves the robot in place). A subclass with walls may narrow it."""
        return torch.ones(position.shape[0], self._num_actions, dtype=torch.bool)

    def extra_repr(self) -> str:
        return f"layout={self.layout.name!r}, batch_size={tuple(self.batch_size)}"
