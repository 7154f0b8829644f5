"""The Ray backend: :class:`RayBackend` fans a sweep's batches out over a Ray cluster.

Each batch is one Ray task (one CPU); results come back to the driver, which alone writes
the results store. A task whose worker process dies (killed, out of memory, node lost) is
retried once, and reported; a batch that raises an error stops the sweep with that error.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from rfrl.sweeps.backends import Outcome
from rfrl.sweeps.plan import BatchJob, run_job

__all__ = ["RAY_INSTALL_HINT", "RayBackend"]

RAY_INSTALL_HINT = "the Ray backend needs ray: pip install 'rfrl[ray]'"
#: Ray's errors for a task whose worker (or node) went away, rather than a task that raised.
_WORKER_LOST = ("WorkerCrashedError", "NodeDiedError", "LocalRayletDiedError", "OutOfMemoryError", "ObjectLostError")


class RayBackend:
    """Runs batches as Ray tasks, on a cluster (``address``) or a Ray started here.

    Keyword Args:
        address: the cluster (``"auto"``, ``"ray://host:10001"``, ``"host:6379"``); None
            uses the Ray this process already initialised, else starts a local one.
        num_cpus: CPUs of a local Ray started here (None: all of this machine's).
        retries: how many times a batch whose worker died is started again (>= 0).
        log: where retries and failures are reported.

    Raises:
        ImportError: when ray is not installed (:data:`RAY_INSTALL_HINT`).

    Example:
        >>> RayBackend.available() in (True, False)
        True
    """

    name = "ray"

    def __init__(
        self,
        *,
        address: str | None = None,
        num_cpus: int | None = None,
        retries: int = 1,
        log: Callable[[str], None] = print,
    ) -> None:
        if retries < 0:
            raise ValueError(f"retries must be >= 0, got {retries}")
        try:
            self._ray: Any = importlib.import_module("ray")
        except ImportError as exc:
            raise ImportError(RAY_INSTALL_HINT) from exc
        self._retries = retries
        self._log = log
        self._owns = False
        if not self._ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "logging_level": "WARNING"}
            if address is None:
                kwargs["num_cpus"] = num_cpus
            self._ray.init(address=address, **kwargs)
            self._owns = True
        exceptions = importlib.import_module("ray.exceptions")
        self._lost = tuple(getattr(exceptions, n) for n in _WORKER_LOST if hasattr(exceptions, n))
        self._task_error = exceptions.RayTaskError
        self._remote = self._ray.remote(num_cpus=1, max_retries=0)(run_job)

    @staticmethod
    def available() -> bool:
        """Whether ray can be imported here."""
        return importlib.util.find_spec("ray") is not None

    def map(self, jobs: Iterable[BatchJob]) -> Iterator[Outcome]:
        """Submits every batch, then yields each outcome as its task ends."""
        ray = self._ray
        pending: dict[Any, tuple[BatchJob, int]] = {self._remote.remote(job): (job, 1) for job in jobs}
        try:
            while pending:
                (ref,), _ = ray.wait(list(pending), num_returns=1)
                job, attempt = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except self._lost as exc:
                    why = f"{type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else ''}"
                    if attempt <= self._retries:
                        self._log(f"batch {job.index} ({len(job)} runs on {job.env}): its worker died ({why}); retrying it")
                        pending[self._remote.remote(job)] = (job, attempt + 1)
                    else:
                        self._log(f"batch {job.index} ({len(job)} runs on {job.env}): its worker died again ({why}); giving up")
                        yield Outcome(job, None, error=why, attempts=attempt)
                    continue
                except self._task_error as exc:
                    cause = exc.as_instanceof_cause() if hasattr(exc, "as_instanceof_cause") else exc
                    raise cause from None
                yield Outcome(job, result, attempts=attempt)
        finally:
            for ref in pending:  # an interrupted or failed sweep leaves no work behind
                ray.cancel(ref, force=True)

    def close(self) -> None:
        """Shuts down the Ray this backend started (a Ray the caller started stays up)."""
        if self._owns and self._ray.is_initialized():
            self._ray.shutdown()
        self._owns = False
