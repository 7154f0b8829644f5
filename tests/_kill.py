"""Kill -9 a real rfrl subprocess mid-run, then read what its SQLite store kept (for the resume tests)."""

from __future__ import annotations

import signal
import sqlite3
import subprocess
from collections.abc import Callable, Sequence
from pathlib import Path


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
