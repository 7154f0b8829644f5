"""Sweeps: W&B sweep files run locally (batched, resumable) or on a Ray cluster.

``rfrl sweep FILE.yaml`` reads W&B's sweep format (:func:`load_sweep`), expands it into runs
(:func:`expand`), batches compatible runs into one vectorised env (:func:`plan_batches`),
runs the batches on a backend (:class:`LocalBackend`, or
:class:`~rfrl.sweeps.ray_backend.RayBackend`), and records each finished run in the results
store and on W&B (:func:`run_sweep`, :class:`SweepTracker`).
"""

from rfrl.sweeps.backends import LocalBackend, Outcome
from rfrl.sweeps.config import SweepConfig, load_sweep
from rfrl.sweeps.parameters import Parameter, SweepConfigError
from rfrl.sweeps.plan import BatchJob, BatchResult, expand, plan_batches, run_job
from rfrl.sweeps.run_args import RunArgs, parse_args
from rfrl.sweeps.runner import SweepReport, run_sweep
from rfrl.sweeps.tracking import SweepTracker

__all__ = [
    "BatchJob",
    "BatchResult",
    "LocalBackend",
    "Outcome",
    "Parameter",
    "RunArgs",
    "SweepConfig",
    "SweepConfigError",
    "SweepReport",
    "SweepTracker",
    "expand",
    "load_sweep",
    "parse_args",
    "plan_batches",
    "run_job",
    "run_sweep",
]
