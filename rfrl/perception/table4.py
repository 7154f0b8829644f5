"""Table 4: failure prevention with the few-shot predictor (fp and rfrl on both known mazes).

:func:`build_batch_with_predictor` assembles the same pipeline as
:func:`rfrl.experiment.build_batch` (MultiStateRecovery, FailurePrevention, ResetCounter over
one DangerSet, tabular Q-learning, the greedy-path convergence check), with the known-maze
predictor passed to FailurePrevention. :func:`run_table4` trains 50 runs of each cell with the
maze tables' budgets (N 3; 200 steps an episode and 300 episodes on maze-4x4, 1000 and 600 on
maze-11x11) and reports the means beside the paper's.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rfrl.experiment import Batch, RunSpec, build_batch
from rfrl.perception.known_maze import maze_metrics, predictor_for
from rfrl.stats import summarize
from rfrl.training.loop import train

__all__ = ["METRICS", "PAPER_TABLE4", "build_batch_with_predictor", "format_table4", "run_table4"]

METRICS = ("resets", "failures", "episodes", "total_steps")
#: the paper's Table 4 (means of 50 runs)
PAPER_TABLE4: dict[tuple[str, str], dict[str, float]] = {
    ("maze-4x4", "fp"): {"resets": 0.0, "failures": 0.0, "episodes": 208.5, "total_steps": 1650},
    ("maze-4x4", "rfrl"): {"resets": 0.0, "failures": 0.0, "episodes": 200.7, "total_steps": 1624},
    ("maze-11x11", "fp"): {"resets": 48.5, "failures": 48.5, "episodes": 207.3, "total_steps": 5527},
    ("maze-11x11", "rfrl"): {"resets": 0.0, "failures": 56.9, "episodes": 150.7, "total_steps": 5122},
}
_MAX_STEPS = {"maze-4x4": 200, "maze-11x11": 1000}  # as rfrl.reproduce.experiments
_EPISODES = {"maze-4x4": 300, "maze-11x11": 600}


def build_batch_with_predictor(env_name: str, specs: Sequence[RunSpec], *, checkpoint: str | Path | None = None, learner: str = "tabular-q") -> Batch:
    """:func:`rfrl.experiment.build_batch` with the known-maze predictor in FailurePrevention."""
    if any(s.slip > 0 for s in specs):
        raise ValueError("Table 4 uses deterministic mazes (slip 0)")
    if not specs:
        raise ValueError("a batch needs at least one RunSpec")
    return build_batch(env_name, specs, learner=learner, predictor=predictor_for(env_name, len(specs), checkpoint=checkpoint))


def run_table4(
    *, runs: int = 50, mazes: Sequence[str] = ("maze-4x4", "maze-11x11"), methods: Sequence[str] = ("fp", "rfrl"),
    checkpoint: str | Path | None = None, episodes: dict[str, int] | None = None, progress: bool = False,
) -> dict[str, Any]:
    """Trains ``runs`` seeds of every (maze, method) cell, all cells of a maze in one batch.

    Returns:
        ``{"cells": {"maze/method": {metric: mean, ...}}, "records": {...}, "predictor": {maze: precision/recall}}``.
    """
    out: dict[str, Any] = {"cells": {}, "records": {}, "predictor": {}}
    for maze in mazes:
        specs = [RunSpec(m, seed=s, history_length=3, max_steps=_MAX_STEPS.get(maze, 1000)) for m in methods for s in range(runs)]
        batch = build_batch_with_predictor(maze, specs, checkpoint=checkpoint)
        result = train(
            batch.env, batch.learner, counter=batch.counter, convergence=batch.convergence,
            episodes=(episodes or _EPISODES).get(maze, 600), progress=progress, description=f"table4 {maze}",
        )
        out["predictor"][maze] = maze_metrics(maze, checkpoint=checkpoint)
        for k, method in enumerate(methods):
            recs = result.records[k * runs : (k + 1) * runs]
            key = f"{maze}/{method}"
            out["records"][key] = recs
            out["cells"][key] = {
                **{m: summarize([float(r[m]) for r in recs]).mean for m in METRICS},
                "converged": sum(bool(r["converged"]) for r in recs), "runs": runs,
            }
    return out


def _cell(values: list[float], paper: float | None = None) -> str:
    st = summarize(values)
    ref = f" ({paper:g})" if paper is not None else ""
    return f"{st.mean:.1f} ± {st.std:.1f} [{st.low:.1f}, {st.high:.1f}]{ref}"


def format_table4(result: dict[str, Any]) -> str:
    """Markdown tables: means ± std [95% CI] to convergence with the paper's value in
    parentheses, the counts at the fixed budget, and the predictor's precision and recall."""
    lines = ["| maze | method | resets | failures | episodes | total steps | converged |", "|---|---|---|---|---|---|---|"]
    for key, recs in result["records"].items():
        maze, method = key.split("/")
        paper = PAPER_TABLE4.get((maze, method), {})
        cells = " | ".join(_cell([float(r[m]) for r in recs], paper.get(m)) for m in METRICS)
        lines.append(f"| {maze} | {method} | {cells} | {sum(bool(r['converged']) for r in recs)}/{len(recs)} |")
    lines += ["", "Counts at the fixed budget (every run plays it whole):", "",
              "| maze | method | episodes | resets | failures | total steps |", "|---|---|---|---|---|---|"]
    for key, recs in result["records"].items():
        maze, method = key.split("/")
        cells = " | ".join(_cell([float(r[f"budget_{m}"]) for r in recs]) for m in ("resets", "failures", "total_steps"))
        lines.append(f"| {maze} | {method} | {recs[0]['budget_episodes']} | {cells} |")
    lines.append("")
    for maze, m in result["predictor"].items():
        lines.append(f"- predictor on {maze}: precision {m['precision']:.3f}, recall {m['recall']:.3f} of the unsafe "
                     f"(s, a) pairs ({m['true_positives']} TP, {m['false_positives']} FP, {m['false_negatives']} FN)")
    return "\n".join(lines)


def write_table4(
    out: str | Path, *, runs: int = 50, mazes: Sequence[str] = ("maze-4x4", "maze-11x11"),
    checkpoint: str | Path | None = None, progress: bool = False, command: str | None = None,
) -> tuple[Path, dict[str, Any]]:
    """Runs Table 4 (:func:`run_table4`) and writes its Markdown report to ``out`` (a file, or
    a directory that gets ``table4.md``). Returns the path and the result."""
    import time

    out = Path(out)
    if out.suffix != ".md":
        out = out / "table4.md"
    start = time.perf_counter()
    result = run_table4(runs=runs, mazes=mazes, checkpoint=checkpoint, progress=progress)
    seconds = time.perf_counter() - start
    command = command or f"rfrl reproduce table4 --seeds {runs}"
    header = (
        "# Table 4: failure prevention with the few-shot predictor\n\n"
        f"Measured by `{command}` in {seconds:.0f}s; cells are mean ± std [95% CI] "
        f"over {runs} runs to convergence, the paper's value in parentheses. N 3; 200 steps an episode and "
        "300 episodes on maze-4x4, 1000 steps and 600 episodes on maze-11x11 (the maze tables' budgets); "
        "convergence as in the other maze tables (docs/semantics.md). The predictor is the shipped relation "
        "network (rfrl/perception/weights/relation_net.json) on the known mazes (rfrl/perception/known_maze.py).\n\n"
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(header + format_table4(result) + "\n")
    return out, result
