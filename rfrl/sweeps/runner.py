"""Runs a sweep: :func:`run_sweep` computes the runs the results store lacks and records them.

The driver plans the batches, hands them to a backend (this process, or a Ray cluster),
commits each finished batch to the SQLite results store (one transaction, so a kill loses
only the batches in flight, and the driver is the store's only writer), queues its runs for
W&B, and shows runs done and the time left. A rerun skips every stored run.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

from tqdm.auto import tqdm

from rfrl.results_store import ResultsStore
from rfrl.sweeps.backends import Backend, LocalBackend
from rfrl.sweeps.config import SweepConfig
from rfrl.sweeps.plan import expand, plan_batches
from rfrl.sweeps.run_args import RunArgs
from rfrl.sweeps.tracking import SweepTracker

__all__ = ["SweepReport", "run_label", "run_sweep"]


@dataclass
class SweepReport:
    """What a sweep did.

    Attributes:
        name: the sweep's name.
        runs: the sweep's runs (each once).
        stored: runs already in the store before this call.
        computed: runs computed and committed now.
        batches: batches run now.
        retried: indices of batches whose worker died and that were run again.
        failed: ``(batch index, runs, why)`` of batches that did not finish.
        seconds: wall time.
    """

    name: str
    runs: int
    stored: int = 0
    computed: int = 0
    batches: int = 0
    retried: list[int] = field(default_factory=list)
    failed: list[tuple[int, int, str]] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """Whether every run of the sweep is in the store."""
        return not self.failed

    def summary(self) -> str:
        """One line for people."""
        rate = self.computed / self.seconds * 60 if self.seconds > 0 and self.computed else 0.0
        text = (
            f"sweep {self.name}: {self.computed} runs computed in {self.batches} batch(es), {self.stored} already "
            f"stored, {self.runs} in all; {self.seconds:.1f} s ({rate:.0f} runs/min)"
        )
        if self.retried:
            text += f"; batch(es) {', '.join(map(str, self.retried))} retried after their worker died"
        if self.failed:
            lost = sum(n for _, n, _ in self.failed)
            text += f"; {len(self.failed)} batch(es) ({lost} runs) FAILED, rerun to compute them"
        return text


def run_label(run: RunArgs, varying: list[str]) -> str:
    """A run's short name from the arguments its sweep varies, e.g. ``history_length=3,seed=7``."""
    config = run.config()
    return ",".join(f"{name}={config[name]}" for name in varying) or f"seed={run.seed}"


def run_sweep(
    sweep: SweepConfig,
    store: ResultsStore,
    *,
    backend: Backend | None = None,
    tracker: SweepTracker | None = None,
    chunk: int | None = 500,
    count: int | None = None,
    seed: int = 0,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> SweepReport:
    """Computes the sweep's runs that ``store`` lacks, batch by batch, and records them.

    Each finished run is stored under its configuration and seed (the key ``rfrl reproduce``
    uses too) and tagged ``sweep:<name>``; runs already stored are tagged and skipped.

    Args:
        sweep: the checked sweep.
        store: the results store (written by this process only).

    Keyword Args:
        backend: where batches run (default :class:`~rfrl.sweeps.LocalBackend`).
        tracker: logs each computed run to W&B (None: no tracking).
        chunk: at most this many runs a batch (None: every compatible run in one).
        count: runs of a random sweep (overrides ``run_cap``); a grid's cap.
        seed: the random search's seed.
        progress: show a progress bar (runs done, time left).
        log: where per-batch lines go.
    """
    start = time.perf_counter()
    backend = backend or LocalBackend()
    runs = expand(sweep, count=count, seed=seed)
    tag = f"sweep:{sweep.name}"
    configs = [run.store_config() for run in runs]
    items = [(config, run.seed) for config, run in zip(configs, runs)]
    missing = store.missing(items)
    report = SweepReport(sweep.name, len(runs), stored=len(runs) - len(missing))
    _tag_stored(store, tag, items, set(missing))
    varying = sorted(name for name, p in sweep.parameters.items() if p.distribution != "constant")
    jobs = plan_batches([runs[i] for i in missing], chunk=chunk)
    log(f"sweep {sweep.name}: {len(missing)} of {len(runs)} runs to compute in {len(jobs)} batch(es) ({backend.name})")
    bar = tqdm(total=len(missing), desc=f"sweep {sweep.name}", unit="run", disable=not progress or not missing, dynamic_ncols=True)
    try:
        for outcome in backend.map(jobs):
            job = outcome.job
            if outcome.attempts > 1:
                report.retried.append(job.index)
            if outcome.result is None:
                report.failed.append((job.index, len(job), outcome.error or "unknown"))
                continue
            result = outcome.result
            job_configs = [run.store_config() for run in job.runs]
            rows = [
                (config, run.seed, record, result.curves[i])
                for i, (config, run, record) in enumerate(zip(job_configs, job.runs, result.records))
            ]
            store.put_many(tag, rows)
            report.computed += len(job)
            report.batches += 1
            if tracker is not None:
                for config, run, record, curve in zip(job_configs, job.runs, result.records, result.curves):
                    tracker.submit(run_label(run, varying), run.config(), ResultsStore.config_hash(config), record, curve)
            bar.update(len(job))
            message = (
                f"  batch {job.index}: {len(job)} runs on {job.env}, {job.episodes} episodes each, "
                f"{result.seconds:.1f} s" + (f" (attempt {outcome.attempts})" if outcome.attempts > 1 else "")
            )
            with tqdm.external_write_mode():  # the line above the bar, not through it
                log(message)
    finally:
        bar.close()
        report.seconds = time.perf_counter() - start
    return report


def _tag_stored(store: ResultsStore, tag: str, items: list, missing: set[int]) -> None:
    """Tags the runs another experiment stored with this sweep too (their results are kept)."""
    tagged = {(ResultsStore.config_hash(c), s) for c, s, _ in store.experiment(tag)}
    rows = []
    for i, (config, seed) in enumerate(items):
        if i in missing or (ResultsStore.config_hash(config), seed) in tagged:
            continue
        stored = store.get(config, seed)
        if stored is not None:
            rows.append((config, seed, stored[0], stored[1]))
    if rows:
        store.put_many(tag, rows)
