"""DQN-RFRL on maze-11x11: steps to the optimal greedy path, manual resets, wall time.

Ten seeds batched in one env (each run has its own network), trained with the one training
loop in chunks of ``--chunk`` steps until every run has converged or ``--budget`` env steps
have passed. A run has converged when its greedy policy (masked by A_d) walks the shortest
path for 5 consecutive episodes (docs/semantics.md). Prints each seed's steps to converge,
manual resets up to then, and the batch's wall time (every run of the batch shares it).

    python benchmarks/dqn_maze.py [--seeds 10] [--budget 100000]
"""

from __future__ import annotations

import argparse
import time

import torch

from rfrl.experiment import RunSpec, build_batch
from rfrl.training import train

#: The DQN settings of recipes/dqn_maze.py.
OPTIONS = {"lr": 1e-2, "hidden": (), "bias": False, "minibatch": 32, "learning_starts": 100, "train_every": 1,
           "target_update": 1, "buffer_size": 100_000}
GAMMA = 0.99


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--budget", type=int, default=100_000, help="env steps a run")
    parser.add_argument("--chunk", type=int, default=5_000)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    specs = [RunSpec("rfrl", seed=s, max_steps=1000, gamma=GAMMA) for s in range(args.seeds)]
    batch = build_batch("maze-11x11", specs, learner="dqn", learner_options=dict(OPTIONS))
    episodes = args.budget  # never the binding budget: at least one step an episode
    start = time.perf_counter()
    state = None
    done = 0
    while done < args.budget:
        done = min(done + args.chunk, args.budget)
        part = train(batch.env, batch.learner, counter=batch.counter, convergence=batch.convergence,
                     episodes=episodes, max_total_steps=args.budget, stop_after=done, resume=state)
        state = part.state
        if state is None:
            break
        converged = int((state.converged_at > 0).sum())
        print(f"  {done} steps, {time.perf_counter() - start:.0f} s: {converged}/{args.seeds} converged", flush=True)
        if converged == args.seeds:
            break
    wall = time.perf_counter() - start
    assert state is not None
    fields = {"resets": 0, "total_steps": 4}
    print(f"DQN-RFRL on maze-11x11, {args.seeds} seeds in one batch, budget {args.budget} env steps a run")
    print("seed  converged  steps to converge  manual resets to converge  failures")
    ok = 0
    for b in range(args.seeds):
        at = int(state.converged_at[b])
        n = abs(int(state.recorded[b]))
        row = state.curves[b, (at if at else n) - 1] if (at or n) else torch.zeros(6, dtype=torch.int64)
        steps, resets, failures = int(row[fields["total_steps"]]), int(row[fields["resets"]]), int(row[1])
        good = at > 0 and resets == 0
        ok += good
        print(f"{b:>4}  {'yes' if at else 'no':>9}  {steps if at else '-':>17}  {resets:>25}  {failures:>8}")
    print(f"{ok}/{args.seeds} seeds reached the optimal greedy path with no manual reset within {args.budget} steps")
    print(f"wall time {wall:.0f} s for the batch ({1e3 * wall / max(1, done):.2f} ms a batched step), "
          f"i.e. each run took {wall:.0f} s of wall time (all {args.seeds} ran at once; the CPU is shared)")


if __name__ == "__main__":
    main()
