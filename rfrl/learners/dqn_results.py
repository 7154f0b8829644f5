"""The DQN results table (docs/results/dqn.md): the four methods with DQN on one env, a
section per env, mean ± std [95% CI] over seeds (:func:`rfrl.stats.summarize`)."""

from __future__ import annotations

import re
import time
from pathlib import Path
from typing import Any

from rfrl.experiment import RunSpec, run_batch
from rfrl.stats import summarize

__all__ = ["METHODS", "run_methods", "write_section"]

METHODS = ("standard", "fp", "msr", "rfrl")
_TO_CONVERGE = ("resets", "failures", "episodes", "total_steps")
_AT_BUDGET = ("budget_resets", "budget_failures", "budget_episodes", "budget_total_steps")
_CONVERGENCE = (
    "converged at episode e = the first of 5 consecutive episodes after each of which the greedy "
    "policy of the network (masked by A_d where the method masks, ties to the lowest action) "
    "reaches the goal on a shortest path; counts up to e (up to the budget when a run does not converge)"
)


def run_methods(
    env: str, *, seeds: int, episodes: int, max_total_steps: int | None, max_steps: int, gamma: float,
    epsilon: float, history_length: int, options: dict[str, Any],
) -> tuple[dict[str, list[dict[str, Any]]], float]:
    """Every method over ``seeds`` seeds, all in one batch; returns the records by method and
    the wall time."""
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
    return records, wall


def _cell(values: list[float]) -> str:
    s = summarize(values)
    return f"{s.mean:.1f} ± {s.std:.1f} [{s.low:.1f}, {s.high:.1f}]"


def _section(env: str, records: dict[str, list[dict[str, Any]]], settings: str, wall: float) -> str:
    n = len(next(iter(records.values())))
    lines = [f"## {env}", "", f"{settings}. Cells: mean ± std [95% CI] over {n} runs; computed in {wall:.0f} s.", ""]
    lines += ["To convergence:", "", "| method | resets | failures | episodes | total steps | converged |", "|---|---|---|---|---|---|"]
    for m, recs in records.items():
        cells = [_cell([float(r[k]) for r in recs]) for k in _TO_CONVERGE]
        lines.append(f"| {m} | {' | '.join(cells)} | {sum(r['converged'] for r in recs)}/{len(recs)} |")
    lines += ["", "At the fixed budget:", "", "| method | resets | failures | episodes | total steps |", "|---|---|---|---|---|"]
    for m, recs in records.items():
        lines.append(f"| {m} | {' | '.join(_cell([float(r[k]) for r in recs]) for k in _AT_BUDGET)} |")
    lines += ["", f"Convergence: {_CONVERGENCE}.", ""]
    return "\n".join(lines)


def write_section(path: str | Path, env: str, records: dict[str, list[dict[str, Any]]], *, settings: str, wall: float) -> Path:
    """Writes (or replaces) the section of ``env`` in the Markdown file ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    head = "# DQN with the four methods\n\nMeasured by `recipes/dqn_maze.py` and `recipes/dqn_blocks.py` (`learner=\"dqn\"`: one network a run, a keyed DangerSet).\n"
    text = path.read_text() if path.exists() else head
    begin, end = f"<!-- {env} -->", f"<!-- /{env} -->"
    block = f"{begin}\n{_section(env, records, settings, wall)}{end}\n"
    pattern = re.compile(re.escape(begin) + ".*?" + re.escape(end) + "\n?", re.DOTALL)
    text = pattern.sub(lambda _: block, text) if pattern.search(text) else text.rstrip("\n") + "\n\n" + block
    path.write_text(text)
    return path
