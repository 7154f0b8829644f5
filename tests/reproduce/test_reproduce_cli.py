"""`rfrl reproduce` end to end, in real subprocesses: reports, resume after kill -9, W&B."""

from __future__ import annotations

import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from tests._cli_process import RFRL, kill_after, offline_env, stored_runs


def _reproduce(tmp_path: Path, *args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [RFRL, "reproduce", *args, "--store", str(tmp_path / "store.sqlite"), "--out", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=timeout, env=offline_env(tmp_path), cwd=tmp_path, check=False,
    )


@pytest.fixture(scope="module")
def table1(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, subprocess.CompletedProcess, subprocess.CompletedProcess]:
    tmp = tmp_path_factory.mktemp("table1")
    first = _reproduce(tmp, "table1", "--seeds", "3", "--track", "--wandb-dir", str(tmp / "wb"))
    again = _reproduce(tmp, "table1", "--seeds", "3")
    return tmp, first, again


def test_report_has_measured_and_paper_values(table1) -> None:
    tmp, first, _ = table1
    assert first.returncode == 0, first.stderr[-2000:]
    report = (tmp / "out" / "table1.md").read_text()
    assert "| maze-4x4 | reset-policy |" in report
    assert "(55)" in report and "(6200)" in report  # the paper's reset-policy row beside ours
    assert "(1694)" in report  # the paper's RFRL total steps
    assert "holds: MSR and RFRL need no resets on maze-4x4" in report
    assert "## Choices where the paper is silent" in report
    index = (tmp / "out" / "README.md").read_text()
    assert "(table1.md)" in index


def test_rerun_computes_nothing(table1) -> None:
    _tmp, first, again = table1
    assert "12 of 12 runs to compute" in first.stdout
    assert again.returncode == 0, again.stderr[-2000:]
    assert "all 12 runs already in" in again.stdout
    assert "0 runs computed" in again.stdout


def test_track_writes_offline_wandb_runs(table1) -> None:
    tmp, _first, _ = table1
    runs = sorted((tmp / "wb" / "wandb").glob("offline-run-*"))
    assert len(runs) == 5  # 4 cells + the summary run
    blobs = b"".join(p.read_bytes() for run in runs for p in run.glob("run-*.wandb"))
    assert b"table1" in blobs and b"episode/resets" in blobs and b"final/resets" in blobs


def test_killed_reproduction_resumes_without_loss_or_corruption(tmp_path: Path) -> None:
    store = tmp_path / "store.sqlite"
    cmd = [RFRL, "reproduce", "table2", "--seeds", "2", "--chunk", "2", "--store", str(store), "--out", str(tmp_path / "out")]
    # 4 batches of maze-4x4, then 4 of maze-11x11: kill it in the fifth
    batches = kill_after(cmd, env=offline_env(tmp_path), cwd=tmp_path, count=5,
                         marks=lambda line: " runs, " in line and "episodes each" in line)
    assert batches == 5, "the reproduction ended before it could be killed"
    stored = stored_runs(store)
    assert 10 <= stored < 16  # 5 finished batches of 2 runs (a 6th may have committed), never all
    resumed = _reproduce(tmp_path, "table2", "--seeds", "2", "--chunk", "2")
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert f"{16 - stored} of 16 runs to compute" in resumed.stdout
    with sqlite3.connect(store) as db:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        assert db.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 16
        assert db.execute("SELECT COUNT(DISTINCT config_hash || '-' || seed) FROM runs").fetchone()[0] == 16
    assert (tmp_path / "out" / "table2.md").is_file()


def test_bad_arguments_are_clear_errors(tmp_path: Path) -> None:
    bad = _reproduce(tmp_path, "table9")
    assert bad.returncode != 0 and "invalid choice: 'table9'" in bad.stderr
    (tmp_path / "notadb.sqlite").write_text("hello")
    proc = subprocess.run(
        [RFRL, "reproduce", "table1", "--seeds", "2", "--store", str(tmp_path / "notadb.sqlite")],
        capture_output=True, text=True, env=offline_env(tmp_path), cwd=tmp_path, timeout=120, check=False,
    )
    assert proc.returncode == 2 and "not an rfrl results store" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert (tmp_path / "notadb.sqlite").read_text() == "hello"
    one = _reproduce(tmp_path, "table1", "--seeds", "1")
    assert one.returncode == 2 and "--seeds must be at least 2" in one.stderr


def test_track_without_wandb_is_a_clear_error_before_any_work(tmp_path: Path) -> None:
    code = (
        "import sys; sys.modules['wandb'] = None; from rfrl.cli import main; "
        f"sys.exit(main(['reproduce', 'table1', '--seeds', '2', '--track', '--store', {str(tmp_path / 's.sqlite')!r}]))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=tmp_path,
                          check=False)
    assert proc.returncode == 2
    assert "W&B tracking needs wandb: pip install 'rfrl[track]'" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "s.sqlite").exists() or "runs to compute" not in proc.stdout
