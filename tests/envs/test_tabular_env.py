"""TabularEnv: the env contract as a base class, shown on a third-party env with its own dynamics."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from rfrl.danger_set import DangerSet
from rfrl.envs import TabularEnv
from rfrl.transforms import FailurePrevention, MultiStateRecovery


class Corridor(TabularEnv):
    """Cells 0..4; action 1 moves right, action 0 stays; moving right from cell 3 is a failure
    (the robot stays put), so 4 is unreachable and action 1 in cell 3 is the one unsafe pair."""

    state_key = "cell"

    def __init__(self, *, batch_size: int = 1) -> None:
        super().__init__(batch_size=batch_size)
        self._cell = torch.zeros(self.batch_size[0], dtype=torch.int64)
        self._make_tabular_spec(5, 2)
        self.set_seeds(torch.arange(self.batch_size[0]))

    num_states, num_actions = 5, 2

    def _step(self, td):
        action = td["action"].reshape(-1)
        fail = (self._cell == 3) & (action == 1)
        self._cell = torch.where(fail, self._cell, self._cell + action)
        zero = torch.zeros(self.batch_size[0], 1, dtype=torch.bool)
        reward = torch.where(fail, -1.0, 0.0).unsqueeze(-1)
        return self._tabular_output(self._cell.clone(), torch.ones(self.batch_size[0], 2, dtype=torch.bool),
                                    fail.unsqueeze(-1), fail.unsqueeze(-1) | zero, reward)

    def _reset(self, td=None, **kwargs):
        rows, restore = self._reset_request(td, bool(kwargs.get("set_state")))
        self._cell = torch.where(rows, torch.zeros_like(self._cell) if restore is None else restore, self._cell)
        false = torch.zeros(self.batch_size[0], 1, dtype=torch.bool)
        return self._tabular_output(self._cell.clone(), torch.ones(self.batch_size[0], 2, dtype=torch.bool),
                                    false, false.clone(), None)


def test_a_subclass_meets_torchrl_spec_checks_and_restores() -> None:
    env = Corridor(batch_size=3)
    check_env_specs(env)
    assert set(env.state_spec.keys()) == {"cell"} and env._supports_set_state
    before = env._cell.clone()
    td = env.reset(TensorDict(cell=torch.tensor([1, 3, 2]), _reset=torch.tensor([[True], [True], [False]]), batch_size=[3]),
                   set_state=True)
    assert td["observation"][:2].tolist() == [1, 3] and td["cell"][:2].tolist() == [1, 3]  # the rows reset
    assert env._cell.tolist() == [1, 3, int(before[2])]  # the third run was not touched
    with pytest.raises(KeyError, match="'cell'"):
        env.reset(TensorDict(batch_size=[3]), set_state=True)


def test_the_rfrl_transforms_run_on_it() -> None:
    danger = DangerSet(batch_size=1, num_states=5, num_actions=2)
    env = TransformedEnv(Corridor(batch_size=1), MultiStateRecovery(danger, history_length=3))
    env.append_transform(FailurePrevention(danger, update_action_spec=False))
    td = env.reset()
    for _ in range(4):  # right, right, right, right: the last one fails in cell 3 and recovers
        td["action"] = torch.tensor([1])
        td = env.step(td)["next"]
    assert bool(td["failure"]) and danger.unsafe[0, 3].tolist() == [False, True]
    assert int(td["observation"]) in (1, 2, 3)  # recovered into the history, not reset to 0
    assert td["action_mask"][0].tolist() == ([True, False] if int(td["observation"]) == 3 else [True, True])


def test_bad_batch_size_and_device_name_the_env() -> None:
    with pytest.raises(ValueError, match="Corridor batch_size must be one positive int"):
        Corridor(batch_size=0)
    with pytest.raises(ValueError, match="Corridor runs on the CPU only"):
        TabularEnv.__init__(Corridor.__new__(Corridor), batch_size=1, device="meta")
