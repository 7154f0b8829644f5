"""From a sweep to batches: :func:`expand` (the runs) and :func:`plan_batches` (how they are batched).

Runs that share an env and a budget (:meth:`~rfrl.sweeps.RunArgs.batch_key`) go into one
vectorised env, whatever else differs (seeds, method, N, step limit, ε, α, γ, slip): a
:class:`BatchJob` is one call of :func:`rfrl.experiment.run_batch`, and :func:`run_job` runs
it anywhere (in this process, or in a Ray worker).
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rfrl.experiment import run_batch
from rfrl.sweeps.config import SweepConfig
from rfrl.sweeps.parameters import SweepConfigError
from rfrl.sweeps.run_args import RunArgs

__all__ = ["BatchJob", "BatchResult", "expand", "plan_batches", "run_job"]


def expand(sweep: SweepConfig, *, count: int | None = None, seed: int = 0) -> list[RunArgs]:
    """The sweep's runs, each once, in W&B's order.

    A grid enumerates the product of the parameters' values, parameters sorted by name, the
    last varying fastest (as W&B's grid does), capped at ``count`` (else ``run_cap``). A
    random search draws ``count`` (else ``run_cap``) runs, every parameter drawn in name
    order from ``numpy.random.default_rng(seed)``, so the same file and seed give the same
    runs. Unset arguments keep :class:`~rfrl.sweeps.RunArgs`' defaults; repeated runs are
    dropped.

    Args:
        sweep: the checked sweep.

    Keyword Args:
        count: how many runs (grid: at most); overrides ``run_cap``.
        seed: the random search's seed.

    Raises:
        SweepConfigError: a random sweep without ``run_cap`` or ``count``, or a drawn value
            that is not a valid argument (naming it).
    """
    if count is not None and count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    cap = count if count is not None else sweep.run_cap
    names = sorted(sweep.parameters)
    if sweep.method == "grid":
        axes = [sweep.parameters[name].grid() for name in names]
        combos = itertools.product(*axes)
        values = list(itertools.islice(combos, cap)) if cap is not None else list(combos)
    else:
        if cap is None:
            raise SweepConfigError(f"{sweep.source}: a random sweep needs run_cap: in the file, or --count")
        rng = np.random.default_rng(seed)
        values = [tuple(sweep.parameters[name].sample(rng) for name in names) for _ in range(cap)]
    runs: dict[tuple, RunArgs] = {}
    for row in values:
        chosen = dict(zip(names, row))
        try:
            run = RunArgs(**chosen)
        except (TypeError, ValueError) as exc:
            raise SweepConfigError(f"{sweep.source}: the run {chosen} is not valid: {exc}") from None
        runs.setdefault(tuple(sorted(run.config().items())), run)
    return list(runs.values())


@dataclass(frozen=True)
class BatchJob:
    """One batch: runs that share an env and budget, trained in one vectorised env.

    Attributes:
        index: the batch's number in its sweep (from 0).
        env: the env name.
        episodes: the episode budget of every run.
        total_steps: the step budget of every run (or None).
        runs: the runs.
    """

    index: int
    env: str
    episodes: int
    total_steps: int | None
    runs: tuple[RunArgs, ...]

    def __len__(self) -> int:
        return len(self.runs)


@dataclass
class BatchResult:
    """What a batch produced: a record and curves (``[episodes, fields]``) a run, in order."""

    records: list[dict]
    curves: np.ndarray  # [runs, episodes, fields]
    seconds: float


def plan_batches(runs: Sequence[RunArgs], *, chunk: int | None = None) -> list[BatchJob]:
    """Groups runs by env and budget into batches of at most ``chunk`` runs.

    Within a group, runs are ordered by step limit, so a batch holds runs of similar length
    (a batch lasts as long as its longest run; results do not depend on the batching).

    Example:
        >>> runs = [RunArgs(seed=s, max_steps=m) for s in range(3) for m in (100, 200)]
        >>> [(len(job), job.runs[0].max_steps) for job in plan_batches(runs, chunk=4)]
        [(4, 100), (2, 200)]
    """
    if chunk is not None and chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    groups: dict[tuple, list[RunArgs]] = {}
    for run in runs:
        groups.setdefault(run.batch_key(), []).append(run)
    jobs: list[BatchJob] = []
    for (env, episodes, total_steps), members in groups.items():
        members = sorted(members, key=lambda r: r.max_steps)
        size = chunk or len(members)
        for start in range(0, len(members), size):
            jobs.append(BatchJob(len(jobs), env, episodes, total_steps, tuple(members[start : start + size])))
    return jobs


def run_job(job: BatchJob) -> BatchResult:
    """Trains a batch's runs in one vectorised env (:func:`rfrl.experiment.run_batch`)."""
    start = time.perf_counter()
    result = run_batch(
        job.env, [run.spec() for run in job.runs], episodes=job.episodes, max_total_steps=job.total_steps,
    )
    return BatchResult(result.records, result.curves.numpy(), time.perf_counter() - start)
