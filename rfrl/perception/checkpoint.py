"""Saving and loading relation-network checkpoints: weights (``.pt``) and a JSON of config and metrics.

A checkpoint is ``{"state_dict": ..., "config": {...}}`` saved with :func:`torch.save` and read
back with ``torch.load(weights_only=True)`` (plain tensors, numbers and strings only). The JSON
beside it (same name, ``.json``) repeats the config and adds the training and evaluation
metrics, for people and for ``rfrl perception eval``. rfrl ships one trained checkpoint,
:data:`DEFAULT_CHECKPOINT`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch

from rfrl.perception.relation_net import RelationNetwork

__all__ = ["DEFAULT_CHECKPOINT", "load_checkpoint", "read_metadata", "save_checkpoint"]

DEFAULT_CHECKPOINT = Path(__file__).parent / "weights" / "relation_net.pt"


def save_checkpoint(path: str | Path, net: RelationNetwork, config: dict[str, Any], metrics: dict[str, Any] | None = None) -> Path:
    """Writes ``path`` (weights and config) and ``path.with_suffix('.json')`` (config and metrics)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    config = {**config, "image_size": net.image_size, "hidden": net.hidden}
    torch.save({"state_dict": net.state_dict(), "config": config}, path)
    meta = {"config": config, "metrics": metrics or {}, "parameters": sum(p.numel() for p in net.parameters())}
    path.with_suffix(".json").write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    return path


def load_checkpoint(path: str | Path | None = None) -> tuple[RelationNetwork, dict[str, Any]]:
    """``(network in eval mode, config)`` from a checkpoint (default: the shipped one).

    Raises:
        FileNotFoundError: no checkpoint at ``path`` (with how to make one).
        ValueError: the file is not an rfrl relation-network checkpoint.
    """
    path = Path(path) if path is not None else DEFAULT_CHECKPOINT
    if not path.is_file():
        raise FileNotFoundError(
            f"no relation-network checkpoint at {str(path)!r}; train one with "
            "`python recipes/train_relation_net.py --out PATH`"
        )
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:
        raise ValueError(f"{path} is not a readable torch checkpoint: {type(err).__name__}: {err}") from err
    if not isinstance(data, dict) or "state_dict" not in data or "config" not in data:
        raise ValueError(f"{path} is not an rfrl relation-network checkpoint (needs 'state_dict' and 'config')")
    config = dict(data["config"])
    net = RelationNetwork(int(config["image_size"]), hidden=int(config.get("hidden", 8)))
    net.load_state_dict(data["state_dict"])
    net.eval()
    return net, config


def read_metadata(path: str | Path | None = None) -> dict[str, Any]:
    """The JSON beside a checkpoint (config and metrics)."""
    path = (Path(path) if path is not None else DEFAULT_CHECKPOINT).with_suffix(".json")
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint metadata at {str(path)!r}")
    return json.loads(path.read_text())
