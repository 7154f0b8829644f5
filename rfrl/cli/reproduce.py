"""``rfrl reproduce NAME``: the paper's maze and block-stacking tables and figures, measured
here, into docs/results."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from rfrl.reproduce.experiments import EXPERIMENTS, get_experiment
from rfrl.reproduce.report import write_index, write_report
from rfrl.reproduce.runner import collect, run_missing
from rfrl.results_store import ResultsStore

__all__ = ["add_parser", "reproduce", "run"]


def add_parser(sub: Any) -> None:
    p = sub.add_parser("reproduce", help="reproduce a table or figure of the paper (or maze-all)")
    p.add_argument("name", choices=[*EXPERIMENTS, "table4"], help="what to reproduce")
    p.add_argument("--store", default="rfrl-results.sqlite", help="results database (default ./rfrl-results.sqlite)")
    p.add_argument("--out", default="docs/results", help="where the Markdown and PNG files go")
    p.add_argument("--seeds", type=int, default=None,
                   help="runs a cell (default the paper's: 50 for the mazes, 20 for block stacking)")
    p.add_argument("--chunk", type=int, default=None, help="at most this many runs a batch (default: all)")
    p.add_argument("--track", action="store_true", help="log the experiment to W&B (offline without an API key)")
    p.add_argument("--wandb-dir", default=".", help="where W&B writes its run directories")


def run(args: argparse.Namespace) -> int:
    if args.name == "table4":  # the perception table: computed directly, not through the store
        from rfrl.perception.table4 import write_table4

        if args.track or args.chunk is not None:
            raise ValueError("table4 runs without the results store: --track and --chunk do not apply to it")
        path, _ = write_table4(args.out, runs=args.seeds or 50, progress=sys.stderr.isatty())
        print(f"wrote {path}")
        return 0
    reproduce(
        args.name, store=args.store, out=args.out, seeds=args.seeds, chunk=args.chunk,
        track=args.track, wandb_dir=args.wandb_dir,
    )
    return 0


def reproduce(
    name: str,
    *,
    store: str | Path = "rfrl-results.sqlite",
    out: str | Path = "docs/results",
    seeds: int | None = None,
    chunk: int | None = None,
    track: bool = False,
    wandb_dir: str | Path = ".",
) -> dict[str, Path]:
    """Computes what the store lacks for experiment ``name`` and writes its reports.

    ``seeds`` defaults to the experiment's (the paper's run count). Returns the report of
    every part (``maze-all`` has six).
    """
    experiment = get_experiment(name)
    seeds = experiment.seeds if seeds is None else seeds
    if seeds < 2:
        raise ValueError(f"--seeds must be at least 2 (a confidence interval needs two runs), got {seeds}")
    if chunk is not None and chunk < 1:
        raise ValueError(f"--chunk must be >= 1, got {chunk}")
    parts = [get_experiment(p) for p in experiment.parts] if experiment.parts else [experiment]
    if track:  # fail before computing anything when W&B is missing
        from rfrl.tracking import Tracker

        Tracker(directory=wandb_dir)
    out = Path(out)
    start = time.perf_counter()
    with ResultsStore(store) as results_store:
        try:
            computed = run_missing(experiment, results_store, seeds=seeds, chunk=chunk)
        except KeyboardInterrupt:
            print(f"interrupted: {len(results_store)} finished runs are kept in {store}; rerun to resume")
            raise
        wall = time.perf_counter() - start
        reports = {}
        for part in parts:
            results = collect(part, results_store, seeds=seeds)
            reports[part.name] = write_report(part, results, out, wall_seconds=wall if computed else None)
            print(f"wrote {reports[part.name]}")
            if track:
                _track(part, results, reports[part.name], str(wandb_dir))
        index = write_index(out, reports, {n: e.title for n, e in EXPERIMENTS.items()})
    print(f"wrote {index}; {computed} runs computed, {time.perf_counter() - start:.1f} s in all")
    return reports


def _track(part: Any, results: Any, report: Path, directory: str) -> None:
    from rfrl.tracking import TrackedCell, Tracker
    from rfrl.training import CURVE_FIELDS

    cells = [
        TrackedCell(
            label=f"{cell.env}/{cell.label}" + ("" if part.metrics else f"/N{cell.spec.history_length}/steps{cell.spec.max_steps}"),
            config=cell.config(), records=res.records, curves=res.curves, curve_fields=CURVE_FIELDS,
        )
        for cell, res in results.items()
    ]
    lines = report.read_text().splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("|"))
    end = next((i for i in range(first, len(lines)) if not lines[i].startswith("|")), len(lines))
    table = "\n".join(lines[first:end])
    figures = {p.stem: p for p in report.parent.glob(f"{part.name}-*.png")}
    Tracker(directory=directory).log_experiment(part.name, cells, tables={part.name: table}, figures=figures)
