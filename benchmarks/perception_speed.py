"""Speed of the few-shot failure predictor on this CPU (prints figures; no assertions).

- inference: query images scored against the 5 support classes per second (one batched
  forward pass of the embedding and relation modules; the target is >= 500 queries/s),
  by the wall clock and per CPU-second of this process (the machine is shared: the second
  figure is what an idle core would give);
- known maze: the one-off cost of rendering every cell's four views and scoring them, and
  the per-step cost of the table lookup FailurePrevention then calls.

    python benchmarks/perception_speed.py [--threads 1] [--queries 2048]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from rfrl.perception.dataset import render_split
from rfrl.perception.known_maze import KnownMaze, KnownMazePredictor
from rfrl.perception.predictor import RelationPredictor


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--queries", type=int, default=2048)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    torch.set_num_threads(args.threads)

    t0 = time.perf_counter()
    predictor = RelationPredictor.from_checkpoint()
    print(f"load checkpoint + render the support set: {time.perf_counter() - t0:.2f}s ({predictor})")

    split = render_split("test", instances=20, negatives=64, image_size=predictor.image_size, seed=21)
    pool = np.concatenate([split.images.reshape(-1, *split.images.shape[3:]), split.negatives])
    images = pool[np.random.default_rng(0).integers(0, len(pool), args.queries)]
    predictor.scores(images[:64])  # warm-up
    for chunk in (1, 4, 64, 512):
        predictor.chunk = chunk
        n = min(args.queries, 256 if chunk < 64 else args.queries)
        walls, cpus = [], []
        for _ in range(args.repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            predictor.scores(images[:n])
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        wall, cpu = statistics.median(walls), statistics.median(cpus)
        print(f"inference, batches of {chunk:>3}: {n / wall:8.0f} queries/s wall, {n / cpu:8.0f} per CPU-second "
              f"({n} queries, median of {args.repeats}, {args.threads} thread(s))")

    for layout in ("maze-4x4", "maze-11x11"):
        t0 = time.perf_counter()
        maze = KnownMaze.build(layout, image_size=predictor.image_size)
        t1 = time.perf_counter()
        table = maze.unsafe_table(predictor)
        t2 = time.perf_counter()
        lookup = KnownMazePredictor(table, batch_size=100)
        states = torch.randint(0, table.shape[0], (100,))
        steps = 2000
        t3 = time.perf_counter()
        for _ in range(steps):
            lookup(states, None)
        t4 = time.perf_counter()
        n_views = int((~maze.layout.obstacle_mask()).sum()) * 4
        print(f"{layout}: render {n_views} views {t1 - t0:.2f}s, score them {t2 - t1:.3f}s "
              f"({n_views / (t2 - t1):.0f} views/s); lookup {1e6 * (t4 - t3) / steps:.1f} us a step for 100 runs")


if __name__ == "__main__":
    main()
