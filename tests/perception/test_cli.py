from __future__ import annotations

import json
import subprocess
import sys

from rfrl.cli import COMMAND_NAMES
from rfrl.perception.dataset import DATA_VERSION


def _rfrl(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rfrl.cli", *args], check=False, capture_output=True, text=True, timeout=300)


def test_perception_is_a_subcommand():
    assert "perception" in COMMAND_NAMES


def test_generate_writes_the_three_splits(tmp_path):
    r = _rfrl("perception", "generate", "--cache-dir", str(tmp_path), "--image-size", "24", "--instances", "5", "--negatives", "2")
    assert r.returncode == 0, r.stderr
    for split in ("train", "val", "test"):
        assert f"{split}: " in r.stdout
        assert (tmp_path / f"v{DATA_VERSION}-24px-seed0" / f"{split}.npz").is_file()


def test_eval_json(tmp_path):
    r = _rfrl("perception", "eval", "--cache-dir", str(tmp_path), "--episodes", "5", "--mazes", "maze-4x4", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["episodes"] == 5 and 0.0 <= out["accuracy"] <= 1.0 and out["ci95"] >= 0.0
    assert set(out["views"]) >= {"precision", "recall"} and set(out["mazes"]) == {"maze-4x4"}


def test_missing_checkpoint_is_a_clear_error(tmp_path):
    r = _rfrl("perception", "eval", "--checkpoint", str(tmp_path / "none.pt"), "--episodes", "2")
    assert r.returncode == 2
    assert "no relation-network checkpoint" in r.stderr
