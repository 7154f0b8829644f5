"""The Figure 6 sweep (recipes/sweeps/fig6.yaml, 3,500 runs) run locally and on a 2-worker Ray.

Prints wall time and runs per minute of each, side by side. Each backend writes a fresh
results store (so every run is computed); W&B tracking is off for the timings, and its cost
per run is measured on a few runs apart.

    python benchmarks/sweep_fig6.py [--chunk 500] [--ray-workers 2] [--count N] [--skip-local] [--skip-ray]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from rfrl.results_store import ResultsStore
from rfrl.sweeps import LocalBackend, SweepTracker, load_sweep, run_sweep

ROOT = Path(__file__).resolve().parents[1]


def timed(name: str, backend, sweep, tmp: Path, *, chunk: int, count: int | None) -> tuple[float, int]:
    with ResultsStore(tmp / f"{name}.sqlite") as store:
        report = run_sweep(sweep, store, backend=backend, chunk=chunk, count=count, progress=False,
                           log=lambda line: print(f"[{name}] {line}", flush=True))
    backend.close()
    assert report.ok, report.summary()
    return report.seconds, report.computed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--chunk", type=int, default=500)
    parser.add_argument("--ray-workers", type=int, default=2)
    parser.add_argument("--count", type=int, default=None, help="only the first N runs of the grid")
    parser.add_argument("--skip-local", action="store_true")
    parser.add_argument("--skip-ray", action="store_true")
    parser.add_argument("--track-runs", type=int, default=40, help="runs logged to offline W&B to time tracking")
    args = parser.parse_args()
    sweep = load_sweep(ROOT / "recipes" / "sweeps" / "fig6.yaml")
    rows = []
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        if not args.skip_local:
            seconds, runs = timed("local", LocalBackend(), sweep, tmp, chunk=args.chunk, count=args.count)
            rows.append(("local (1 process)", seconds, runs))
        if not args.skip_ray:
            import ray

            from rfrl.sweeps.ray_backend import RayBackend

            start = time.perf_counter()
            ray.init(num_cpus=args.ray_workers, include_dashboard=False, logging_level="WARNING")
            startup = time.perf_counter() - start
            seconds, runs = timed("ray", RayBackend(), sweep, tmp, chunk=args.chunk, count=args.count)
            ray.shutdown()
            rows.append((f"ray ({args.ray_workers} workers, +{startup:.1f} s start)", seconds, runs))
        tracking = None
        if args.track_runs:
            os.environ.setdefault("WANDB_SILENT", "true")
            with ResultsStore(tmp / "plain.sqlite") as store:  # the same runs untracked, for the difference
                plain = run_sweep(sweep, store, count=args.track_runs, chunk=args.chunk, progress=False, log=lambda _: None)
            tracker = SweepTracker(sweep="bench", directory=tmp / "wb", mode="offline")
            with ResultsStore(tmp / "track.sqlite") as store:
                start = time.perf_counter()
                run_sweep(sweep, store, tracker=tracker, count=args.track_runs, chunk=args.chunk, progress=False, log=lambda _: None)
                logged = tracker.close()
                tracked = time.perf_counter() - start
            tracking = (logged, plain.seconds, tracked)
    print(f"\nFigure 6 sweep (maze-11x11, {rows[0][2] if rows else 0} runs a backend), chunk {args.chunk}, {os.cpu_count()} CPUs (shared):")
    print(f"{'backend':<40} {'runs':>6} {'wall s':>8} {'runs/min':>9}")
    for name, seconds, runs in rows:
        print(f"{name:<40} {runs:>6} {seconds:>8.1f} {runs / seconds * 60:>9.0f}")
    if tracking:
        logged, plain, tracked = tracking
        print(f"W&B offline tracking: {logged} runs in {tracked:.1f} s against {plain:.1f} s untracked: "
              f"+{(tracked - plain) / logged:.2f} s a run")


if __name__ == "__main__":
    main()
