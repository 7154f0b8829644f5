"""The DQN results table (docs/results/dqn.md): the four methods with DQN on one env, a
section per env, mean ± std [95% CI] over seeds (:func:`rfrl.stats.summarize`)."""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rfrl.experiment import RunSpec, run_batch
from rfrl.reproduce.experiments import EXPERIMENTS
from rfrl.reproduce.figures import learning_curves
from rfrl.reproduce.report import write_index
from rfrl.stats import summarize

__all__ = ["METHODS", "MethodRuns", "run_methods", "write_section"]

METHODS = ("standard", "fp", "msr", "rfrl")
_TO_CONVERGE = ("resets", "failures", "episodes", "total_steps")
_AT_BUDGET = ("budget_resets", "budget_failures", "budget_episodes", "budget_total_steps")
_CONVERGENCE = (
    "converged at episode e = the first of 5 consecutive episodes after each of which the greedy "
    "policy of the network (masked by A_d where the method masks, ties to the lowest action) "
    "reaches the goal on a shortest path; counts up to e (up to the budget when a run does not converge)"
)


@dataclass
class MethodRuns:
    """What :func:`run_methods` measured.

    Attributes:
        records: the run records by method (:func:`~rfrl.training.train`'s).
        curves: ``{method: [seeds, episodes, fields]}`` cumulative counts at each episode's end.
        wall: seconds for the whole batch.
    """

    records: dict[str, list[dict[str, Any]]]
    curves: dict[str, np.ndarray]
    wall: float


def run_methods(
    env: str, *, seeds: int, episodes: int, max_total_steps: int | None, max_steps: int, gamma: float,
    epsilon: float, history_length: int, options: dict[str, Any],
) -> MethodRuns:
    """Every method over ``seeds`` seeds, all in one batch."""
    specs = [
        RunSpec(m, seed=s, history_length=history_length, max_steps=max_steps, epsilon=epsilon, gamma=gamma)
        for m in METHODS for s in range(seeds)
    ]
    start = time.perf_counter()
    result = run_batch(env, specs, episodes=episodes, max_total_steps=max_total_steps, learner="dqn",
                       learner_options=dict(options))
    wall = time.perf_counter() - start
    records: dict[str, list[dict[str, Any]]] = {m: [] for m in METHODS}
    for spec, rec in zip(specs, result.records):
        records[spec.method].append(rec)
    curves = {m: result.curves[i * seeds:(i + 1) * seeds].numpy() for i, m in enumerate(METHODS)}
    return MethodRuns(records, curves, wall)


def _cell(values: list[float]) -> str:
    s = summarize(values)
    return f"{s.mean:.1f} ± {s.std:.1f} [{s.low:.1f}, {s.high:.1f}]"


def _section(env: str, records: dict[str, list[dict[str, Any]]], settings: str, wall: float, figure: str | None) -> str:
    n = len(next(iter(records.values())))
    lines = [f"## {env}", "", f"{settings}. Cells: mean ± std [95% CI] over {n} runs; computed in {wall:.0f} s.", ""]
    if figure is not None:
        lines += [f"![{env}: cumulative manual resets and failures against total steps, DQN]({figure})", ""]
    lines += ["To convergence:", "", "| method | resets | failures | episodes | total steps | converged |", "|---|---|---|---|---|---|"]
    for m, recs in records.items():
        cells = [_cell([float(r[k]) for r in recs]) for k in _TO_CONVERGE]
        lines.append(f"| {m} | {' | '.join(cells)} | {sum(r['converged'] for r in recs)}/{len(recs)} |")
    lines += ["", "At the fixed budget:", "", "| method | resets | failures | episodes | total steps |", "|---|---|---|---|---|"]
    for m, recs in records.items():
        lines.append(f"| {m} | {' | '.join(_cell([float(r[k]) for r in recs]) for k in _AT_BUDGET)} |")
    lines += ["", f"Convergence: {_CONVERGENCE}.", ""]
    return "\n".join(lines)


def write_section(path: str | Path, env: str, runs: MethodRuns, *, settings: str) -> Path:
    """Writes (or replaces) the section of ``env`` in the Markdown file ``path``, with a
    picture of the four methods' learning curves beside it (``dqn-ENV-curves.png``), and
    refreshes the folder's index (``README.md``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure = learning_curves(runs.curves, path.parent / f"{path.stem}-{env}-curves.png",
                             title=f"{env}, DQN: cumulative manual resets and failures").name
    head = "# DQN with the four methods\n\nMeasured by `recipes/dqn_maze.py` and `recipes/dqn_blocks.py` (`learner=\"dqn\"`: one network a run, a keyed DangerSet).\n"
    text = path.read_text() if path.exists() else head
    begin, end = f"<!-- {env} -->", f"<!-- /{env} -->"
    block = f"{begin}\n{_section(env, runs.records, settings, runs.wall, figure)}{end}\n"
    pattern = re.compile(re.escape(begin) + ".*?" + re.escape(end) + "\n?", re.DOTALL)
    text = pattern.sub(lambda _: block, text) if pattern.search(text) else text.rstrip("\n") + "\n\n" + block
    path.write_text(text)
    write_index(path.parent, {}, {name: e.title for name, e in EXPERIMENTS.items()})  # the folder's README.md
    return path
