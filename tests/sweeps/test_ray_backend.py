"""The Ray backend on a local Ray instance started here: same numbers as local, and worker faults.

A worker is killed for real (SIGKILL to the process running the task, found by the title
Ray gives it, ``ray::run_job``): its batch is retried once and reported; killed twice, the
batch is reported failed and a rerun computes it. The driver alone writes the store.
"""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from rfrl.results_store import ResultsStore
from rfrl.sweeps import SweepConfig, run_sweep
from rfrl.sweeps.yaml_lines import load_yaml

ray = pytest.importorskip("ray", reason="ray is not installed (pip install 'rfrl[ray]')")
from rfrl.sweeps.ray_backend import RayBackend

pytestmark = pytest.mark.slow

SMALL = """
name: small
method: grid
parameters:
  method: {values: [msr, rfrl]}
  history_length: {values: [1, 3]}
  episodes: {value: 10}
  seed: {min: 0, max: 2}
"""
# a batch that runs for seconds, so that a worker can be killed in the middle of it: the
# simulated arm (the mazes take the fused fast path and finish a batch in milliseconds)
LONG = """
name: long
method: grid
parameters:
  env: {value: jaco-blocks}
  method: {value: msr}
  max_steps: {value: 50}
  alpha: {value: 0.2}
  episodes: {value: 200}
  seed: {min: 0, max: SEEDS}
"""


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING")
    try:
        yield
    finally:
        ray.shutdown()


def _sweep(text: str) -> SweepConfig:
    return SweepConfig.from_dict(load_yaml(text), source="s.yaml")


def _stored(path: Path) -> dict[tuple[str, int], dict]:
    with ResultsStore(path) as store:
        return {(ResultsStore.config_hash(c), s): r for c, s, r in store.experiment("sweep:small")}


def test_same_runs_and_numbers_as_the_local_backend(local_ray: None, tmp_path: Path) -> None:
    with ResultsStore(tmp_path / "ray.sqlite") as store:
        backend = RayBackend()
        report = run_sweep(_sweep(SMALL), store, backend=backend, chunk=4, progress=False, log=lambda _: None)
        backend.close()
        assert ray.is_initialized()  # a Ray the caller started stays up
    assert (report.computed, report.batches, report.ok) == (12, 3, True)
    with ResultsStore(tmp_path / "local.sqlite") as store:
        run_sweep(_sweep(SMALL), store, chunk=5, progress=False, log=lambda _: None)
    assert _stored(tmp_path / "ray.sqlite") == _stored(tmp_path / "local.sqlite")


class _Killer(threading.Thread):
    """Kills, ``times`` times, the process running a ``run_job`` task."""

    def __init__(self, times: int) -> None:
        super().__init__(daemon=True)
        self.times, self.killed, self.stop = times, [], threading.Event()

    def run(self) -> None:
        while len(self.killed) < self.times and not self.stop.is_set():
            out = subprocess.run(["ps", "-eo", "pid,args"], check=False, capture_output=True, text=True).stdout
            for line in out.splitlines():
                pid, _, args = line.strip().partition(" ")
                if args.startswith("ray::run_job") and int(pid) not in self.killed:
                    time.sleep(0.5)  # let it get going
                    os.kill(int(pid), signal.SIGKILL)
                    self.killed.append(int(pid))
                    break
            time.sleep(0.2)


def test_a_killed_worker_has_its_batch_retried_once(local_ray: None, tmp_path: Path) -> None:
    lines: list[str] = []
    killer = _Killer(times=1)
    killer.start()
    with ResultsStore(tmp_path / "s.sqlite") as store:
        report = run_sweep(_sweep(LONG.replace("SEEDS", "3")), store, backend=RayBackend(log=lines.append),
                           chunk=2, progress=False, log=lines.append)
        killer.stop.set()
        assert len(killer.killed) == 1
        assert report.ok and report.computed == 4 and len(report.retried) == 1
        assert any("its worker died (WorkerCrashedError" in line and "retrying it" in line for line in lines)
        assert "retried after their worker died" in report.summary()
        assert len(store) == 4 and len(store.experiment("sweep:long")) == 4  # nothing lost, nothing twice


def test_a_batch_whose_worker_dies_twice_is_reported_and_rerun_later(local_ray: None, tmp_path: Path) -> None:
    lines: list[str] = []
    killer = _Killer(times=2)
    killer.start()
    sweep = _sweep(LONG.replace("SEEDS", "1"))
    with ResultsStore(tmp_path / "s.sqlite") as store:
        report = run_sweep(sweep, store, backend=RayBackend(log=lines.append), chunk=2, progress=False, log=lines.append)
        killer.join(timeout=5)
        assert len(killer.killed) == 2
        assert not report.ok and report.failed[0][:2] == (0, 2) and report.computed == 0
        assert any("died again" in line and "giving up" in line for line in lines)
        assert "1 batch(es) (2 runs) FAILED, rerun to compute them" in report.summary()
        assert len(store) == 0
        again = run_sweep(sweep, store, backend=RayBackend(), chunk=2, progress=False, log=lines.append)
        assert again.ok and again.computed == 2 and len(store) == 2


def test_errors_in_a_batch_stop_the_sweep_with_that_error(local_ray: None, tmp_path: Path) -> None:
    layout = tmp_path / "layout.txt"
    layout.write_text("S.\n.G\n")
    sweep = _sweep(f"method: grid\nparameters:\n  env: {{value: {layout}}}\n  episodes: {{value: 2}}\n")
    layout.write_text("S#\nXG\n")  # broken after the check, before the batch runs
    with ResultsStore(tmp_path / "s.sqlite") as store:
        with pytest.raises(ValueError, match="X"):
            run_sweep(sweep, store, backend=RayBackend(), progress=False, log=lambda _: None)
        assert len(store) == 0
