from __future__ import annotations

import pytest
import torch

from rfrl.perception.checkpoint import (
    DEFAULT_CHECKPOINT,
    load_checkpoint,
    read_metadata,
    save_checkpoint,
)
from rfrl.perception.relation_net import RelationNetwork


def test_the_shipped_checkpoint_loads_with_weights_only():
    assert DEFAULT_CHECKPOINT.is_file()
    torch.load(DEFAULT_CHECKPOINT, weights_only=True)
    net, config = load_checkpoint()
    assert not net.training
    assert 0.0 < config["threshold"] < 1.0
    meta = read_metadata()
    assert meta["config"]["image_size"] == net.image_size
    assert meta["metrics"]["test_episodes"] == 600


def test_round_trip(tmp_path):
    net = RelationNetwork(24)
    path = save_checkpoint(tmp_path / "w" / "net.pt", net, {"threshold": 0.4}, {"test_accuracy": 0.5})
    back, config = load_checkpoint(path)
    assert config["threshold"] == 0.4 and config["image_size"] == 24
    for a, b in zip(net.state_dict().values(), back.state_dict().values()):
        torch.testing.assert_close(a, b)
    assert read_metadata(path)["metrics"] == {"test_accuracy": 0.5}


def test_missing_or_foreign_checkpoints_are_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="train_relation_net"):
        load_checkpoint(tmp_path / "none.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not a readable torch checkpoint"):
        load_checkpoint(tmp_path / "junk.pt")
    torch.save({"weights": torch.zeros(1)}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="state_dict"):
        load_checkpoint(tmp_path / "other.pt")
