"""Where a sweep's batches run: :class:`LocalBackend` (this process) and :class:`Outcome`.

A backend's ``map(jobs)`` yields one :class:`Outcome` a batch as batches finish; the driver
(:func:`rfrl.sweeps.run_sweep`) alone writes them to the results store. The Ray backend is
:class:`rfrl.sweeps.ray_backend.RayBackend`.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Protocol

from rfrl.sweeps.plan import BatchJob, BatchResult, run_job

__all__ = ["Backend", "LocalBackend", "Outcome"]


@dataclass
class Outcome:
    """A batch's end: its result, or why it failed.

    Attributes:
        job: the batch.
        result: what it produced (None when it failed).
        error: why it failed (None when it finished).
        attempts: how many times it was started (2: its first worker died, it was retried).
    """

    job: BatchJob
    result: BatchResult | None
    error: str | None = None
    attempts: int = 1


class Backend(Protocol):
    """Runs batches and yields their outcomes as they finish."""

    name: str

    def map(self, jobs: Iterable[BatchJob]) -> Iterator[Outcome]: ...

    def close(self) -> None: ...


class LocalBackend:
    """Runs the batches one after another in this process, each in one vectorised env.

    An exception in a batch propagates (batches already yielded stay committed); a
    killed process loses only the batch in flight, which a rerun computes.

    Example:
        >>> from rfrl.sweeps.plan import plan_batches
        >>> from rfrl.sweeps.run_args import RunArgs
        >>> jobs = plan_batches([RunArgs(method="msr", seed=s, episodes=2) for s in range(2)])
        >>> [(len(o.job), o.result.curves.shape) for o in LocalBackend().map(jobs)]
        [(2, (2, 2, 6))]
    """

    name = "local"

    def map(self, jobs: Iterable[BatchJob]) -> Iterator[Outcome]:
        for job in jobs:
            yield Outcome(job, run_job(job))

    def close(self) -> None:
        """Nothing to release."""
