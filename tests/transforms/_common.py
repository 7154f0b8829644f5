"""The contract every rfrl transform's tests implement, and the helpers they share.

After TorchRL's ``test/transforms/_transforms_common.py:TransformBase``: each transform's
test class derives from :class:`TransformContract` and must implement the five contract
tests (no env, ``check_env_specs``, batched env, compose, state_dict); a class that leaves
one out cannot be instantiated, so pytest reports it as an error instead of silently
skipping it.

The helpers drive real envs only: :class:`~rfrl.envs.MazeEnv` and two small subclasses of
it (:class:`WalledMaze`, whose ``action_mask`` is not all ``True``, and :class:`NoRestoreMaze`,
which cannot restore states).
"""

from __future__ import annotations

import abc
from collections.abc import Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import EnvBase, TransformedEnv

from rfrl import DangerSet
from rfrl.envs import MazeEnv

__all__ = [
    "E",
    "N",
    "NoRestoreMaze",
    "S",
    "TransformContract",
    "W",
    "WalledMaze",
    "assert_td_equal",
    "danger_set_for",
    "drive",
    "place",
    "step",
]

#: maze actions
N, S, E, W = range(4)

# maze-4x4, cells numbered row-major:
#     S . . .      0  1  2  3
#     . # . #      4  5  6  7
#     . . . #      8  9 10 11
#     # . . G     12 13 14 15


class WalledMaze(MazeEnv):
    """A maze whose valid actions are the moves that stay on the grid (a real env whose
    ``action_mask`` differs from all-``True``, so "never widen" and θ = |valid \\ A_d| show)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        layout = self.layout
        self.valid_SA = torch.tensor(
            [[layout.neighbour(s, a) is not None for a in range(4)] for s in range(layout.num_cells)]
        )

    def _action_mask(self, position):
        return self.valid_SA[position].clone()


class NoRestoreMaze(MazeEnv):
    """A maze that does not support ``reset(td, set_state=True)``."""

    _supports_set_state = False


def danger_set_for(env: EnvBase) -> DangerSet:
    """A fresh :class:`DangerSet` sized for a (base) maze env."""
    base = env.base_env if isinstance(env, TransformedEnv) else env
    return DangerSet(batch_size=base.batch_size[0], num_states=base.num_states, num_actions=base.num_actions)


def step(env: EnvBase, td: TensorDictBase, actions: Sequence[int] | torch.Tensor) -> tuple[TensorDictBase, TensorDictBase]:
    """One ``step_and_maybe_reset`` with the given per-run actions: ``(transition, next root)``."""
    td["action"] = torch.as_tensor(actions, dtype=torch.int64).reshape(env.batch_size)
    return env.step_and_maybe_reset(td)


def drive(env: EnvBase, td: TensorDictBase, actions_TB) -> tuple[list[TensorDictBase], TensorDictBase]:
    """Steps through ``actions_TB`` (one row of per-run actions a step); the transitions and
    the final root tensordict."""
    transitions = []
    for actions in actions_TB:
        transition, td = step(env, td, actions)
        transitions.append(transition)
    return transitions, td


def place(env: TransformedEnv, positions: Sequence[int] | torch.Tensor) -> None:
    """Puts the base env's robots at ``positions`` without touching the transforms' state."""
    positions = torch.as_tensor(positions, dtype=torch.int64)
    (b,) = env.base_env.batch_size
    env.base_env.reset(
        TensorDict(position=positions, _reset=torch.ones(b, 1, dtype=torch.bool), batch_size=[b]),
        set_state=True,
    )


def assert_td_equal(a: TensorDictBase, b: TensorDictBase) -> None:
    """Same keys and bitwise-equal leaves."""
    keys_a = set(a.keys(True, True))
    keys_b = set(b.keys(True, True))
    assert keys_a == keys_b, (keys_a ^ keys_b)
    for key in keys_a:
        assert torch.equal(a.get(key), b.get(key)), key


class TransformContract(abc.ABC):
    """The five tests every rfrl transform's test class implements."""

    @abc.abstractmethod
    def test_no_env(self) -> None:
        """What the transform does outside an env (FailurePrevention works on a plain
        transition; the others raise a clear error)."""

    @abc.abstractmethod
    def test_check_env_specs(self, *args, **kwargs) -> None:
        """``torchrl.envs.utils.check_env_specs`` on a TransformedEnv of MazeEnv."""

    @abc.abstractmethod
    def test_batched_env(self) -> None:
        """A batch of runs with per-run parameters behaves row by row."""

    @abc.abstractmethod
    def test_compose(self) -> None:
        """Inside a Compose with the other rfrl transforms and a TorchRL transform."""

    @abc.abstractmethod
    def test_state_dict(self) -> None:
        """A state_dict round trip into a fresh instance restores the learned state, and
        the restored instance behaves identically afterwards."""
