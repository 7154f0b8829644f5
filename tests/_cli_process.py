"""For tests that run the real ``rfrl`` console script: its path, an environment with W&B kept
to the test's folder, and kill -9 mid-run with a look at what the SQLite store kept."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

#: The console script of the Python running the tests.
RFRL = str(Path(sys.executable).parent / "rfrl")


def offline_env(tmp_path: Path) -> dict[str, str]:
    """The process environment with unbuffered output, no W&B key or mode from the user, and
    W&B's data, cache and config directories inside ``tmp_path``."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    env.pop("WANDB_API_KEY", None)
    env.pop("WANDB_MODE", None)
    for var in ("WANDB_DATA_DIR", "WANDB_CACHE_DIR", "WANDB_CONFIG_DIR"):
        env[var] = str(tmp_path / var.lower())
    return env


def kill_after(cmd: Sequence[str], *, env: dict[str, str], cwd: Path, marks: Callable[[str], bool], count: int) -> int:
    """Starts ``cmd``, SIGKILLs it once ``count`` stdout lines satisfied ``marks`` (or when
    it ends first), and returns how many did."""
    proc = subprocess.Popen(list(cmd), stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env, cwd=cwd)
    seen = 0
    assert proc.stdout is not None
    for line in proc.stdout:
        if marks(line):
            seen += 1
            if seen == count:
                break
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    return seen


def stored_runs(store: Path) -> int:
    """The number of runs in a results store, after checking the file is not corrupt."""
    with sqlite3.connect(store) as db:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        return int(db.execute("SELECT COUNT(*) FROM runs").fetchone()[0])
