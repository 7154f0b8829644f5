from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

from rfrl.perception.checkpoint import load_checkpoint
from rfrl.perception.dataset import generate

RECIPE = Path(__file__).resolve().parents[2] / "recipes" / "train_relation_net.py"


def test_the_recipe_trains_calibrates_evaluates_and_continues(tmp_path):
    small = {"train": (7, 8), "val": (7, 8), "test": (7, 8)}
    generate(tmp_path / "cache", image_size=24, sizes=small)
    out = tmp_path / "net.pt"
    common = ["--image-size", "24", "--cache-dir", str(tmp_path / "cache"), "--eval-episodes", "3", "--eval-queries", "2",
              "--calibration-episodes", "3",
              "--n-query", "2", "--n-negative", "2"]
    r = subprocess.run([sys.executable, str(RECIPE), "--out", str(out), "--episodes", "3", *common],
                       check=False, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["metrics"]["episodes"] == 3 and meta["metrics"]["test_episodes"] == 3
    net, config = load_checkpoint(out)
    assert net.image_size == 24 and 0.0 <= config["threshold"] <= 1.0
    # continuing from the checkpoint, in this process
    spec = importlib.util.spec_from_file_location("train_relation_net", RECIPE)
    recipe = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = recipe  # dataclasses look their module up
    spec.loader.exec_module(recipe)
    again = tmp_path / "more.pt"
    metrics = recipe.main(["--out", str(again), "--episodes", "2", "--init", str(out), *common])
    assert metrics["episodes"] == 5 and metrics["loss_first_100"] == meta["metrics"]["loss_first_100"]
