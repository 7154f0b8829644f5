"""W&B tracking of sweep runs: :class:`SweepTracker`, one W&B run per sweep run, grouped by sweep.

A run's W&B id is derived from the sweep's name, the run's configuration and its seed, so a
run logged twice (a sweep killed between committing a batch and logging it, then resumed by
hand) is one run once synced. Runs are logged by a few threads while the next batch
computes; :meth:`SweepTracker.close` waits for them.
"""

from __future__ import annotations

import hashlib
import importlib
import os
from collections.abc import Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from rfrl.training.loop import CURVE_FIELDS

__all__ = ["WANDB_INSTALL_HINT", "SweepTracker", "log_run"]

WANDB_INSTALL_HINT = "W&B tracking needs wandb: pip install 'rfrl[track]' (or pass --no-track)"
_MODES = ("online", "offline", "disabled")
_SETTINGS: dict[str, Any] = {"silent": True, "console": "off", "x_disable_stats": True}


def log_run(run: Any, record: Mapping[str, Any], curve: np.ndarray) -> None:
    """Logs one finished run to an open W&B ``run``: ``episode/<field>`` at each episode,
    ``final/<field>`` (the record's numbers) in its summary."""
    keys = [f"episode/{name}" for name in CURVE_FIELDS]
    for step, row in enumerate(np.asarray(curve).tolist()):
        run.log(dict(zip(keys, row)), step=step)
    run.summary.update(
        {f"final/{k}": (float(v) if isinstance(v, bool) else v) for k, v in record.items() if v is not None}
    )


def resolve_mode(mode: str | None) -> str:
    """``mode``, else ``WANDB_MODE``, else ``"offline"`` (sweeps never go online unasked)."""
    resolved = mode or os.environ.get("WANDB_MODE") or "offline"
    if resolved not in _MODES:
        raise ValueError(f"the W&B mode must be one of {', '.join(_MODES)}, got {resolved!r}")
    return resolved


class SweepTracker:
    """Logs each finished sweep run as a W&B run, ``group=<sweep>``, ``job_type="sweep-run"``.

    Keyword Args:
        sweep: the sweep's name (the runs' group).
        project: the W&B project.
        directory: where runs are written (``<directory>/wandb/``).
        mode: ``"offline"`` (the default, unless ``WANDB_MODE`` says otherwise),
            ``"online"`` or ``"disabled"``.
        threads: runs logged at once.

    Raises:
        ImportError: when wandb is not installed (:data:`WANDB_INSTALL_HINT`), before any work.
        PermissionError: when ``directory`` cannot be written.

    Example:
        >>> tracker = SweepTracker(sweep="demo", mode="disabled")
        >>> tracker.mode, SweepTracker.run_id("demo", "abc", 3) == SweepTracker.run_id("demo", "abc", 3)
        ('disabled', True)
        >>> tracker.close()
        0
    """

    def __init__(
        self,
        *,
        sweep: str,
        project: str = "rfrl",
        directory: str | os.PathLike[str] = ".",
        mode: str | None = None,
        threads: int = 4,
    ) -> None:
        self.mode = resolve_mode(mode)
        self._sweep = sweep
        self._project = project
        self._directory = Path(directory)
        self._wandb: ModuleType | None = None
        self._futures: list[Future[str]] = []
        self._pool: ThreadPoolExecutor | None = None
        if self.mode == "disabled":
            return
        try:
            self._wandb = importlib.import_module("wandb")
        except ImportError as exc:
            raise ImportError(WANDB_INSTALL_HINT) from exc
        self._directory.mkdir(parents=True, exist_ok=True)
        if not os.access(self._directory, os.W_OK):
            raise PermissionError(f"cannot write W&B runs to {str(self._directory)!r}")
        self._pool = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="rfrl-wandb")

    @staticmethod
    def run_id(sweep: str, config_hash: str, seed: int) -> str:
        """The W&B id of a sweep run (16 hex characters)."""
        return hashlib.sha256(f"{sweep}\0{config_hash}\0{seed}".encode()).hexdigest()[:16]

    def submit(self, label: str, config: Mapping[str, Any], config_hash: str, record: Mapping[str, Any], curve: np.ndarray) -> None:
        """Queues one finished run (``label`` names it ``"<sweep>/<label>"``)."""
        if self._pool is None:
            return
        self._futures.append(self._pool.submit(self._log, label, dict(config), config_hash, dict(record), np.asarray(curve)))

    def _log(self, label: str, config: dict[str, Any], config_hash: str, record: dict[str, Any], curve: np.ndarray) -> str:
        assert self._wandb is not None
        run = self._wandb.init(
            project=self._project, dir=str(self._directory), mode=self.mode, group=self._sweep,
            name=f"{self._sweep}/{label}", job_type="sweep-run",
            id=self.run_id(self._sweep, config_hash, int(config["seed"])),
            config={**config, "sweep": self._sweep, "config_hash": config_hash},
            reinit="create_new", settings=dict(_SETTINGS),
        )
        ok = False
        try:
            log_run(run, record, curve)
            ok = True
        finally:
            run.finish(exit_code=0 if ok else 1)
        return str(run.settings.sync_dir)

    def close(self, *, cancel: bool = False) -> int:
        """Waits for every queued run and for W&B to write them; returns how many were logged.

        Keyword Args:
            cancel: drop the queued runs not started yet (an interrupted sweep).

        Raises:
            Exception: the first error a run's logging raised (the others are still waited for).
        """
        if self._pool is None:
            return 0
        self._pool.shutdown(wait=True, cancel_futures=cancel)
        self._pool = None
        finished = [f for f in self._futures if not f.cancelled()]
        errors = [f.exception() for f in finished if f.exception() is not None]
        logged = len(finished) - len(errors)
        assert self._wandb is not None
        if self._wandb.setup().most_recent_active_run is None:
            try:
                self._wandb.teardown()  # waits until wandb-core has written every run out
            except SystemExit as exc:
                raise RuntimeError(f"wandb-core exited with code {exc.code} while writing the runs") from exc
        if errors:
            raise errors[0]
        return logged

    @property
    def pending(self) -> int:
        """Runs queued and not logged yet."""
        return sum(not f.done() for f in self._futures)

