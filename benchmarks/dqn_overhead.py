"""The cost of rfrl's transforms on top of TorchRL's plain DQN, side by side in one process.

Two pipelines on maze-11x11 with the same DQN (QValueActor, EGreedyModule, DQNLoss, replay
buffer, Collector) and the same budget:

- plain: ``MazeEnv`` + TorchRL's ``StepCounter`` (the step limit) + the one-hot features;
- rfrl: ``MazeEnv`` + MultiStateRecovery + FailurePrevention (keyed DangerSet) +
  ResetCounter + the one-hot features (the ``build_batch(..., learner="dqn")`` stack).

Both are driven by the same bare collector loop (``for data in collector: learner.update``),
alternating ``--rounds`` slices so that load changes on a shared CPU hit both alike. The
overhead is ``rfrl / plain - 1`` of wall time.

    python benchmarks/dqn_overhead.py [--runs 10] [--steps 4000]
"""

from __future__ import annotations

import argparse
import time

import torch
from torchrl.envs import Compose, StepCounter, TransformedEnv

from rfrl.envs import MazeEnv
from rfrl.experiment import RunSpec, build_batch
from rfrl.learners.dqn import DQN
from rfrl.learners.dqn_presets import MAZE_DQN, MAZE_DQN_GAMMA
from rfrl.transforms.feature_maps import OneHot
from rfrl.transforms.observation_features import ObservationFeatures

#: The maze DQN settings (recipes/dqn_maze.py, benchmarks/dqn_maze.py), without the feature name.
OPTIONS = {k: v for k, v in MAZE_DQN.items() if k != "features"}


def plain(runs: int):
    env = TransformedEnv(MazeEnv("maze-11x11", batch_size=runs), Compose(StepCounter(max_steps=1000), ObservationFeatures(OneHot(121))))
    learner = DQN(batch_size=runs, num_actions=4, feature_map=OneHot(121), seeds=torch.arange(runs), gamma=MAZE_DQN_GAMMA, **OPTIONS)
    return env, learner


def rfrl(runs: int):
    specs = [RunSpec("rfrl", seed=s, max_steps=1000, gamma=MAZE_DQN_GAMMA) for s in range(runs)]
    batch = build_batch("maze-11x11", specs, learner="dqn", learner_options=dict(OPTIONS))
    return batch.env, batch.learner


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--steps", type=int, default=4000, help="batched env steps for each pipeline")
    parser.add_argument("--rounds", type=int, default=8)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    pipelines = {"plain": plain(args.runs), "rfrl": rfrl(args.runs)}
    iters = {name: iter(learner.make_collector(env)) for name, (env, learner) in pipelines.items()}
    for name, (env, learner) in pipelines.items():  # warm up (compilation, lazy storage)
        for _ in range(OPTIONS["learning_starts"] + 20):
            learner.update(next(iters[name]).reshape(args.runs))
    spent = dict.fromkeys(pipelines, 0.0)
    per_round = args.steps // args.rounds
    for _ in range(args.rounds):
        for name, (env, learner) in pipelines.items():
            it = iters[name]
            start = time.perf_counter()
            for _ in range(per_round):
                learner.update(next(it).reshape(args.runs))
            spent[name] += time.perf_counter() - start
    steps = per_round * args.rounds
    print(f"maze-11x11, {args.runs} runs a batch, {steps} batched steps each, {args.rounds} alternating rounds")
    for name, seconds in spent.items():
        print(f"  {name:>5}: {seconds:7.1f} s  ({1e3 * seconds / steps:.2f} ms a batched step)")
    print(f"rfrl transforms' overhead over plain TorchRL DQN: {100 * (spent['rfrl'] / spent['plain'] - 1):+.1f}% of wall time")


if __name__ == "__main__":
    main()
