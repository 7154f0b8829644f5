"""``rfrl sweep FILE.yaml``: a W&B sweep file, run here (batched, resumable) or on a Ray cluster."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from rfrl.cli.train import _positive

__all__ = ["add_parser", "run", "sweep"]


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "sweep", help="run a W&B sweep file (grid or random) locally or on Ray, into the results store",
        description="Runs the sweep's runs that the results store lacks, batched into vectorised envs; "
        "each run is logged as a W&B run (offline unless --wandb-mode online), grouped by sweep.",
    )
    p.add_argument("file", help="a W&B sweep configuration (YAML)")
    p.add_argument("--store", default="rfrl-results.sqlite", help="results database (default ./rfrl-results.sqlite)")
    p.add_argument("--backend", choices=("local", "ray"), default="local", help="where batches run (default local)")
    p.add_argument("--address", default=None, help="Ray cluster address (ray backend; default: start Ray here)")
    p.add_argument("--ray-cpus", type=_positive, default=None, help="CPUs of a Ray started here (default: all)")
    p.add_argument("--chunk", type=_positive, default=500, help="at most this many runs a batch (default 500)")
    p.add_argument("--count", type=_positive, default=None, help="runs of a random sweep (overrides run_cap); a grid's cap")
    p.add_argument("--sweep-seed", type=int, default=0, help="seed of the random search (default 0)")
    p.add_argument("--no-track", action="store_true", help="do not log runs to W&B")
    p.add_argument("--wandb-mode", choices=("offline", "online", "disabled"), default=None,
                   help="W&B mode (default: $WANDB_MODE, else offline)")
    p.add_argument("--wandb-dir", default=".", help="where W&B writes its run directories (default .)")
    p.add_argument("--project", default=None, help="W&B project (default: the file's project:, else rfrl)")
    p.add_argument("--dry-run", action="store_true", help="print the runs and batches, compute nothing")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def run(args: argparse.Namespace) -> int:
    report = sweep(
        args.file, store=args.store, backend=args.backend, address=args.address, ray_cpus=args.ray_cpus,
        chunk=args.chunk, count=args.count, sweep_seed=args.sweep_seed, track=not args.no_track,
        wandb_mode=args.wandb_mode, wandb_dir=args.wandb_dir, project=args.project, dry_run=args.dry_run,
        progress=not args.no_progress,
    )
    return 0 if report is None or report.ok else 1


def sweep(
    file: str | Path,
    *,
    store: str | Path = "rfrl-results.sqlite",
    backend: str = "local",
    address: str | None = None,
    ray_cpus: int | None = None,
    chunk: int | None = 500,
    count: int | None = None,
    sweep_seed: int = 0,
    track: bool = True,
    wandb_mode: str | None = None,
    wandb_dir: str | Path = ".",
    project: str | None = None,
    dry_run: bool = False,
    progress: bool = True,
) -> Any:
    """Runs the sweep file ``file``; returns its :class:`~rfrl.sweeps.SweepReport` (None for a dry run).

    Everything that can fail before computing does (the file, wandb, ray, the store).
    """
    from rfrl.results_store import ResultsStore
    from rfrl.sweeps import (
        LocalBackend,
        SweepTracker,
        expand,
        load_sweep,
        plan_batches,
        run_sweep,
    )

    config = load_sweep(file)
    if dry_run:
        runs = expand(config, count=count, seed=sweep_seed)
        jobs = plan_batches(runs, chunk=chunk)
        print(f"sweep {config.name}: {len(runs)} runs ({config.method}) in {len(jobs)} batch(es)")
        for job in jobs:
            print(f"  batch {job.index}: {len(job)} runs on {job.env}, {job.episodes} episodes, step budget {job.total_steps}")
        return None
    tracker = None
    if track:
        tracker = SweepTracker(sweep=config.name, project=project or config.project, directory=wandb_dir, mode=wandb_mode)
    if backend == "ray":
        from rfrl.sweeps.ray_backend import RayBackend

        runner: Any = RayBackend(address=address, num_cpus=ray_cpus)
    elif backend == "local":
        if address is not None:
            raise ValueError("--address is for --backend ray")
        runner = LocalBackend()
    else:
        raise ValueError(f"unknown backend {backend!r}: choose local or ray")
    interrupted = False
    try:
        with ResultsStore(store) as results:
            try:
                report = run_sweep(
                    config, results, backend=runner, tracker=tracker, chunk=chunk, count=count,
                    seed=sweep_seed, progress=progress and sys.stderr.isatty(),
                )
            except KeyboardInterrupt:
                interrupted = True
                print(f"interrupted: {len(results)} finished runs are kept in {store}; rerun to resume")
                raise
    finally:
        runner.close()
        if tracker is not None:
            logged = tracker.close(cancel=interrupted)
            if not interrupted:
                print(f"W&B: {logged} runs logged ({tracker.mode}) under {Path(wandb_dir) / 'wandb'}")
    print(report.summary())
    return report
