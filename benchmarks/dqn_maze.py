"""DQN-RFRL on maze-11x11: steps to the optimal greedy path, manual resets, wall time per run.

Two measurements of the same runs (the settings of ``rfrl.learners.dqn_presets.MAZE_DQN``):

1. **Batched**: ``--seeds`` seeds in one env (each run has its own network), trained with
   the one training loop in chunks of ``--chunk`` steps until every run has converged or
   ``--budget`` env steps have passed. Prints each seed's steps to converge, its manual resets
   up to then, and the wall time at which the batch saw it converged.
2. **Alone**: each seed again in a batch of one, until it converges (or the budget ends):
   the wall time of one run on its own, which is what "a run takes at most 5 minutes" means.
   The same seed gives the same numbers alone and batched (checked here too).

A run has converged when its greedy policy (masked by A_d) walks the shortest path for 5
consecutive episodes (docs/semantics.md). A manual reset is a failure that was not recovered
or an episode that reached its 1000-step limit without reaching the goal.

    python benchmarks/dqn_maze.py [--seeds 10] [--budget 100000] [--chunk 500] [--no-alone]
    python benchmarks/dqn_maze.py --options '{"optimizer": "adam", "lr": 0.01}'  # another setting
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from dataclasses import dataclass

import torch

from rfrl.experiment import RunSpec, build_batch
from rfrl.learners.dqn_presets import MAZE_DQN, MAZE_DQN_GAMMA
from rfrl.training import train
from rfrl.training.loop import CURVE_FIELDS

_RESETS, _FAILURES, _STEPS = (CURVE_FIELDS.index(k) for k in ("resets", "failures", "total_steps"))


@dataclass
class Outcome:
    """One run's figures: converged, steps and manual resets to converge (to the budget if it
    did not), failures, and the wall time at which the loop saw it converge."""

    converged: bool
    steps: int
    resets: int
    failures: int
    wall: float


def _outcome(curves: torch.Tensor, converged_at: int, recorded: int, wall: float) -> Outcome:
    n = converged_at if converged_at > 0 else abs(recorded)
    row = curves[n - 1] if n else torch.zeros(len(CURVE_FIELDS), dtype=torch.int64)
    return Outcome(converged_at > 0, int(row[_STEPS]), int(row[_RESETS]), int(row[_FAILURES]), wall)


def run(seeds: list[int], *, method: str, gamma: float, options: dict, budget: int, chunk: int,
        verbose: bool) -> tuple[list[Outcome], int, float]:
    """Trains ``seeds`` in one batch in chunks; returns each run's outcome, the batched steps
    taken and the wall time."""
    specs = [RunSpec(method, seed=s, max_steps=1000, gamma=gamma) for s in seeds]
    batch = build_batch("maze-11x11", specs, learner="dqn", learner_options=dict(options))
    seen: list[float | None] = [None] * len(seeds)
    start = time.perf_counter()
    state, done = None, 0
    while done < budget:
        done = min(done + chunk, budget)
        part = train(batch.env, batch.learner, counter=batch.counter, convergence=batch.convergence,
                     episodes=budget, max_total_steps=budget, stop_after=done, resume=state)
        now = time.perf_counter() - start
        if part.state is None:  # every budget ended inside this chunk: the records are final
            outcomes = [
                Outcome(bool(r["converged"]), int(r["total_steps"]), int(r["resets"]), int(r["failures"]), seen[b] or now)
                for b, r in enumerate(part.records)
            ]
            return outcomes, done, now
        state = part.state
        for b, at in enumerate(state.converged_at.tolist()):
            if at > 0 and seen[b] is None:
                seen[b] = now
        if verbose:
            print(f"  {done:>6} steps, {now:5.0f} s: {sum(w is not None for w in seen)}/{len(seeds)} converged",
                  flush=True)
        if all(w is not None for w in seen):
            break
    wall = time.perf_counter() - start
    assert state is not None  # the loop returned above unless a chunk stopped early
    outcomes = [
        _outcome(state.curves[b], int(state.converged_at[b]), int(state.recorded[b]), seen[b] or wall)
        for b in range(len(seeds))
    ]
    return outcomes, done, wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--budget", type=int, default=100_000, help="env steps a run")
    parser.add_argument("--chunk", type=int, default=500, help="steps between convergence checks of the wall clock")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--gamma", type=float, default=MAZE_DQN_GAMMA)
    parser.add_argument("--method", default="rfrl")
    parser.add_argument("--options", type=json.loads, default={}, help="JSON learner options over MAZE_DQN")
    parser.add_argument("--no-alone", action="store_true", help="skip the runs alone")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    options = {**MAZE_DQN, **args.options}
    print(f"DQN-{args.method} on maze-11x11, gamma {args.gamma}, options {options}")
    seeds = list(range(args.seeds))
    batched, steps, wall = run(seeds, method=args.method, gamma=args.gamma, options=options, budget=args.budget,
                               chunk=args.chunk, verbose=True)
    print(f"\n{args.seeds} seeds in one batch, budget {args.budget} env steps a run: {wall:.0f} s for {steps} "
          f"batched steps ({1e3 * wall / max(1, steps):.2f} ms each)")
    alone: list[Outcome | None] = [None] * len(seeds)
    if not args.no_alone:
        for b, seed in enumerate(seeds):
            out, _, _ = run([seed], method=args.method, gamma=args.gamma, options=options, budget=args.budget,
                            chunk=args.chunk, verbose=False)
            alone[b] = out[0]
            same = (out[0].converged, out[0].steps, out[0].resets) == (batched[b].converged, batched[b].steps, batched[b].resets)
            if not same:
                print(f"  seed {seed}: alone {out[0]} differs from batched {batched[b]}")
    print("\nseed  converged  steps to converge  manual resets  failures  batch wall at convergence  alone wall")
    for b, (o, a) in enumerate(zip(batched, alone)):
        print(f"{b:>4}  {'yes' if o.converged else 'no':>9}  {o.steps if o.converged else '-':>17}  {o.resets:>13}  "
              f"{o.failures:>8}  {o.wall:>24.1f} s  {'-' if a is None else f'{a.wall:.1f} s':>10}")
    ok = sum(o.converged and o.resets == 0 for o in batched)
    print(f"\n{ok}/{args.seeds} seeds reached the optimal greedy path with no manual reset within {args.budget} steps")
    conv = [o.steps for o in batched if o.converged]
    if conv:
        print(f"steps to converge: median {statistics.median(conv):.0f} (min {min(conv)}, max {max(conv)})")
    walls = [a.wall for a in alone if a is not None]
    if walls:
        print(f"a run alone, to convergence: median {statistics.median(walls):.1f} s, max {max(walls):.1f} s "
              f"(target 300 s)")


if __name__ == "__main__":
    main()
