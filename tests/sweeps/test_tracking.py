"""SweepTracker: one real offline W&B run per sweep run, grouped by sweep, with stable ids."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from rfrl.results_store import ResultsStore
from rfrl.sweeps import SweepConfig, run_sweep
from rfrl.sweeps.tracking import SweepTracker, resolve_mode
from rfrl.sweeps.yaml_lines import load_yaml

pytest.importorskip("wandb")


@pytest.fixture(autouse=True)
def _quiet_wandb(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("WANDB_MODE", raising=False)
    monkeypatch.delenv("WANDB_API_KEY", raising=False)
    for var in ("WANDB_DATA_DIR", "WANDB_CACHE_DIR", "WANDB_CONFIG_DIR"):
        monkeypatch.setenv(var, str(tmp_path / var.lower()))


def test_each_run_is_an_offline_wandb_run_of_the_sweeps_group(tmp_path: Path) -> None:
    sweep = SweepConfig.from_dict(load_yaml(
        "name: tracked\nmethod: grid\nparameters:\n  method: {values: [msr, rfrl]}\n  episodes: {value: 8}\n"
        "  seed: {min: 0, max: 1}\n"
    ))
    tracker = SweepTracker(sweep="tracked", directory=tmp_path / "wb")
    assert tracker.mode == "offline"
    with ResultsStore(tmp_path / "s.sqlite") as store:
        run_sweep(sweep, store, tracker=tracker, progress=False, log=lambda _: None)
        configs = store.experiment("sweep:tracked")
    assert tracker.close() == 4
    runs = sorted((tmp_path / "wb" / "wandb").glob("offline-run-*"))
    assert len(runs) == 4
    ids = {run.name.rsplit("-", 1)[-1] for run in runs}
    expected = {SweepTracker.run_id("tracked", ResultsStore.config_hash(c), s) for c, s, _ in configs}
    assert ids == expected
    blobs = b"".join(p.read_bytes() for run in runs for p in run.glob("run-*.wandb"))
    assert b"tracked/method=rfrl,seed=1" in blobs and b"episode/resets" in blobs and b"final/resets" in blobs


def test_disabled_and_modes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    tracker = SweepTracker(sweep="x", mode="disabled", directory=tmp_path / "none")
    tracker.submit("a", {"seed": 0}, "h", {"resets": 1}, np.zeros((2, 6)))
    assert tracker.close() == 0 and not (tmp_path / "none").exists()
    assert resolve_mode(None) == "offline"  # never online unasked, API key or not
    monkeypatch.setenv("WANDB_MODE", "disabled")
    assert resolve_mode(None) == "disabled"
    with pytest.raises(ValueError, match="W&B mode must be one of"):
        resolve_mode("cloud")


def test_missing_wandb_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "wandb", None)  # import wandb now fails as if it were not installed
    with pytest.raises(ImportError, match=r"W&B tracking needs wandb: pip install 'rfrl\[track\]' \(or pass --no-track\)"):
        SweepTracker(sweep="x")
