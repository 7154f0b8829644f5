"""The Gymnasium path against the native maze env: steps per second on the same layout.

FrozenLake-v1's 4x4 map (not slippery) is maze-4x4: the same cells, holes and moves. Both run
the whole pipeline (MultiStateRecovery, FailurePrevention, ResetCounter, TabularQ) with the
four methods side by side, one batched env each, the same number of runs; the figure is the
median over repeats of the time per batched step.

    python benchmarks/gym_overhead.py [--runs 40] [--steps 400] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

from rfrl.envs.gymnasium_env import gym_env_factory
from rfrl.experiment import RunSpec, build_batch
from rfrl.methods import METHODS
from rfrl.registry import ENV_GROUP, register

GYM = "gym:FrozenLake-v1"


def seconds_per_step(env_name: str, runs: int, steps: int) -> float:
    specs = [RunSpec(m, seed=s, max_steps=100) for s in range(max(1, runs // 4)) for m in METHODS][:runs]
    batch = build_batch(env_name, specs)
    env, learner = batch.env, batch.learner
    td = env.reset()
    for _ in range(50):  # warm-up: numba, caches
        learner(td)
        transition, td = env.step_and_maybe_reset(td)
        learner.update(transition)
    start = time.perf_counter()
    for _ in range(steps):
        learner(td)
        transition, td = env.step_and_maybe_reset(td)
        learner.update(transition)
    return (time.perf_counter() - start) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    register(ENV_GROUP, GYM, gym_env_factory(
        "FrozenLake-v1", failure_on_terminate=True, env_kwargs={"is_slippery": False}))
    for runs in sorted({1, args.runs}):
        times: dict[str, list[float]] = {"maze-4x4": [], GYM: []}
        for _ in range(args.repeats):  # interleaved, so both see the same machine load
            for name, values in times.items():
                values.append(seconds_per_step(name, runs, args.steps))
        native, gym = (statistics.median(times[n]) for n in ("maze-4x4", GYM))
        print(f"{runs} run(s): maze-4x4 {runs / native:,.0f} run-steps/s ({native * 1e6:,.0f} µs a batched step), "
              f"{GYM} {runs / gym:,.0f} run-steps/s ({gym * 1e6:,.0f} µs); the Gymnasium path takes "
              f"{gym / native:.2f}x the native time")


if __name__ == "__main__":
    main()
