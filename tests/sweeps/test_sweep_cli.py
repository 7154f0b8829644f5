"""`rfrl sweep` end to end, in real subprocesses: store, W&B offline runs, resume after kill -9."""

from __future__ import annotations

import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from rfrl.cli import main
from tests._cli_process import RFRL, kill_after, offline_env, stored_runs

SWEEP = """\
name: cli
method: grid
program: recipes/train_run.py
parameters:
  env: {value: maze-4x4}
  method: {values: [msr, rfrl]}
  history_length: {values: [1, 3]}
  episodes: {value: 10}
  seed: {min: 0, max: 1}
"""


def _sweep(tmp_path: Path, *args: str, text: str = SWEEP) -> subprocess.CompletedProcess:
    (tmp_path / "sweep.yaml").write_text(text)
    return subprocess.run(
        [RFRL, "sweep", str(tmp_path / "sweep.yaml"), "--store", str(tmp_path / "s.sqlite"), *args],
        check=False, capture_output=True, text=True, timeout=300, env=offline_env(tmp_path), cwd=tmp_path,
    )


@pytest.fixture(scope="module")
def tracked(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, subprocess.CompletedProcess]:
    tmp = tmp_path_factory.mktemp("cli")
    return tmp, _sweep(tmp, "--chunk", "3", "--wandb-dir", str(tmp / "wb"))


def test_runs_are_stored_and_tracked_offline(tracked) -> None:
    tmp, first = tracked
    assert first.returncode == 0, first.stderr[-2000:]
    assert "sweep cli: 8 of 8 runs to compute in 3 batch(es) (local)" in first.stdout
    assert "W&B: 8 runs logged (offline)" in first.stdout
    assert "sweep cli: 8 runs computed in 3 batch(es), 0 already stored, 8 in all" in first.stdout
    with sqlite3.connect(tmp / "s.sqlite") as db:
        assert db.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 8
        assert db.execute("SELECT COUNT(*) FROM members WHERE experiment = 'sweep:cli'").fetchone()[0] == 8
    assert len(list((tmp / "wb" / "wandb").glob("offline-run-*"))) == 8


def test_rerun_computes_and_tracks_nothing(tracked, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    tmp, _ = tracked
    for name, value in offline_env(tmp).items():
        if name.startswith("WANDB_"):
            monkeypatch.setenv(name, value)
    monkeypatch.delenv("WANDB_MODE", raising=False)
    argv = ["sweep", str(tmp / "sweep.yaml"), "--store", str(tmp / "s.sqlite"), "--chunk", "3", "--wandb-dir", str(tmp / "wb")]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "0 of 8 runs to compute" in out and "W&B: 0 runs logged" in out and "8 already stored" in out
    assert len(list((tmp / "wb" / "wandb").glob("offline-run-*"))) == 8


@pytest.mark.slow
def test_killed_sweep_resumes_without_loss_or_duplicates(tmp_path: Path) -> None:
    text = SWEEP.replace("seed: {min: 0, max: 1}", "seed: {min: 0, max: 3}").replace("value: 10", "value: 40")
    (tmp_path / "sweep.yaml").write_text(text)
    store = tmp_path / "s.sqlite"
    cmd = [RFRL, "sweep", str(tmp_path / "sweep.yaml"), "--store", str(store), "--chunk", "2", "--no-track"]
    # 8 batches of 2 runs: kill it after the third
    batches = kill_after(cmd, env=offline_env(tmp_path), cwd=tmp_path, count=3, marks=lambda line: line.startswith("  batch "))
    assert batches == 3, "the sweep ended before it could be killed"
    stored = stored_runs(store)
    assert 6 <= stored < 16  # 3 committed batches (a 4th may have committed), never all
    resumed = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=300, env=offline_env(tmp_path), cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert f"{16 - stored} of 16 runs to compute" in resumed.stdout
    with sqlite3.connect(store) as db:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        assert db.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 16
        assert db.execute("SELECT COUNT(*) FROM members WHERE experiment = 'sweep:cli'").fetchone()[0] == 16


def test_malformed_file_is_a_clear_error_before_any_work(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(SWEEP.replace("history_length: {values: [1, 3]}", "history_length: {vals: [1, 3]}"))
    code = main(["sweep", str(bad), "--store", str(tmp_path / "s.sqlite"), "--no-track"])
    err = capsys.readouterr().err
    assert code == 2
    assert f"rfrl sweep: error: {bad}:7: parameters.history_length.vals: not a key of a W&B parameter" in err
    assert not (tmp_path / "s.sqlite").exists()


def test_dry_run_prints_the_plan(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "sweep.yaml").write_text(SWEEP)
    assert main(["sweep", str(tmp_path / "sweep.yaml"), "--dry-run", "--chunk", "5", "--store", str(tmp_path / "s.sqlite")]) == 0
    out = capsys.readouterr().out
    assert "sweep cli: 8 runs (grid) in 2 batch(es)" in out and "batch 1: 3 runs on maze-4x4" in out
    assert not (tmp_path / "s.sqlite").exists()


def test_bad_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "sweep.yaml").write_text(SWEEP)
    assert main(["sweep", str(tmp_path / "sweep.yaml"), "--address", "auto", "--no-track", "--store", str(tmp_path / "s.sqlite")]) == 2
    assert "--address is for --backend ray" in capsys.readouterr().err
    assert main(["sweep", str(tmp_path / "missing.yaml")]) == 2
    assert "no sweep file at" in capsys.readouterr().err


def test_without_wandb_a_clear_error_before_computing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "sweep.yaml").write_text(SWEEP)
    monkeypatch.setitem(sys.modules, "wandb", None)  # import wandb now fails as if it were not installed
    assert main(["sweep", str(tmp_path / "sweep.yaml"), "--store", str(tmp_path / "s.sqlite")]) == 2
    out, err = capsys.readouterr()
    assert "W&B tracking needs wandb: pip install 'rfrl[track]' (or pass --no-track)" in err
    assert "runs to compute" not in out and not (tmp_path / "s.sqlite").exists()


def test_ray_backend_without_ray_a_clear_error_before_computing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "sweep.yaml").write_text(SWEEP)
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now fails as if it were not installed
    assert main(["sweep", str(tmp_path / "sweep.yaml"), "--backend", "ray", "--no-track", "--store", str(tmp_path / "s.sqlite")]) == 2
    assert "the Ray backend needs ray: pip install 'rfrl[ray]'" in capsys.readouterr().err
    assert not (tmp_path / "s.sqlite").exists()
