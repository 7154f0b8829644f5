"""ObservationFeatures and the feature maps: one-hot, (row, col), stack order, poses."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs import Compose, TransformedEnv
from torchrl.envs.utils import check_env_specs

from rfrl.danger_set import DangerSet
from rfrl.envs import MazeEnv, block_rules
from rfrl.registry import make_env
from rfrl.transforms import MultiStateRecovery
from rfrl.transforms.feature_maps import (
    FEATURES,
    GridCoordinates,
    OneHot,
    Poses,
    StackOrder,
    make_features,
)
from rfrl.transforms.observation_features import ObservationFeatures


def test_feature_maps() -> None:
    assert OneHot(5)(torch.tensor([4])).tolist() == [[0.0, 0.0, 0.0, 0.0, 1.0]]
    grid = GridCoordinates(11, 11)
    assert torch.allclose(grid(torch.tensor([120, 11])), torch.tensor([[1.0, 1.0], [0.1, 0.0]]))
    order = StackOrder()(torch.tensor([block_rules.state_index("ABCD"), 0])).view(2, 4, 4)
    assert order[0].argmax(-1).tolist() == [0, 1, 2, 3] and not order[1].any()
    assert StackOrder().table().shape == (65, 16)
    assert Poses((4, 7))(torch.zeros(3, 4, 7)).shape == (3, 28)
    with pytest.raises(ValueError, match="0..4"):
        OneHot(5)(torch.tensor([5]))
    with pytest.raises(TypeError, match="integer"):
        OneHot(5)(torch.tensor([0.5]))
    with pytest.raises(ValueError, match="no state table"):
        Poses((2,)).table()


def test_make_features_by_name() -> None:
    maze = MazeEnv("maze-4x4")
    assert isinstance(make_features("one-hot", maze), OneHot)
    assert make_features("row-col", maze).size == 2
    assert make_features("stack-order", make_env("blocks")).size == 16
    with pytest.raises(ValueError, match="stack-order"):
        make_features("stack-order", maze)
    with pytest.raises(ValueError, match="choose from"):
        make_features("pixels", maze)
    assert set(FEATURES) == {"one-hot", "row-col", "stack-order", "poses"}


def test_transform_follows_recovery_and_passes_env_checks() -> None:
    ds = DangerSet(batch_size=2, num_states=16, num_actions=4)
    env = TransformedEnv(
        MazeEnv("maze-4x4", batch_size=2),
        Compose(MultiStateRecovery(ds, history_length=3), ObservationFeatures(OneHot(16))),
    )
    check_env_specs(env)
    td = env.reset()
    for a in ((2, 2), (1, 2)):  # east; then run 0 south into the obstacle at (1, 1): recovered
        td["action"] = torch.tensor(a)
        tr, td = env.step_and_maybe_reset(td)
        assert torch.equal(tr["next", "features"].argmax(-1), tr["next", "observation"])
    assert tr["next", "recovered"][0].item()


def test_no_env_forward_and_bad_input() -> None:
    t = ObservationFeatures(GridCoordinates(2, 2), out_key="xy")
    from tensordict import TensorDict

    td = TensorDict(observation=torch.tensor([3]), next=TensorDict(observation=torch.tensor([1]), batch_size=[1]), batch_size=[1])
    out = t(td)
    assert out["xy"].tolist() == [[1.0, 1.0]] and out["next", "xy"].tolist() == [[0.0, 1.0]]
    with pytest.raises(TypeError, match="FeatureMap"):
        ObservationFeatures("one-hot")  # type: ignore[arg-type]
