"""How fast the simulated JACO2 block-stacking env runs (prints figures, asserts nothing).

1. fast mode: env actions per second (a batched ``JacoBlocksEnv`` stepped with random valid
   actions, TorchRL overhead included; target >= 200);
2. full motion: pick-and-places per second of wall time (one arm stacking A-B-C-D and
   unstacking it again; target >= 5), with the simulated seconds each takes;
3. Table 6 on ``jaco-blocks`` in fast mode: 4 methods x 20 runs, 50 steps an episode, α 0.2,
   ε 0.1, γ 0.9, N 3, timed with one real ``run_batch`` (target <= 10 minutes).

Run: ``python benchmarks/jaco_speed.py [--episodes 200] [--skip-table6]``. Figures are wall
clock on whatever else the machine is doing: compare them on an idle machine.
"""

from __future__ import annotations

import argparse
import time

import torch

from rfrl.envs.jaco import BlockStacker, JacoBlocksEnv
from rfrl.envs.jaco.timing import PICK_AND_PLACE_SECONDS
from rfrl.experiment import RunSpec, run_batch
from rfrl.methods import METHODS


def fast_actions_per_second(batch: int = 16, steps: int = 150) -> tuple[float, float]:
    """Random valid actions through ``step_and_maybe_reset`` (goal and failure reset);
    (per wall second, per CPU second)."""
    env = JacoBlocksEnv(batch_size=batch)
    try:
        torch.manual_seed(0)
        td = env.reset()
        wall, cpu = time.perf_counter(), time.process_time()
        for _ in range(steps):
            td["action"] = env.action_spec.rand()  # the spec's mask: unplaced blocks only
            _, td = env.step_and_maybe_reset(td)
        n = batch * steps
        return n / (time.perf_counter() - wall), n / (time.process_time() - cpu)
    finally:
        env.close()


def full_pick_and_places_per_second(rounds: int = 1) -> tuple[float, float, float]:
    """Stack A-B-C-D and unstack it (8 pick-and-places a round); (per wall second, per CPU
    second, simulated seconds each)."""
    robot = BlockStacker(mode="full")
    try:
        count, steps = 0, robot.world.steps
        wall, cpu = time.perf_counter(), time.process_time()
        for _ in range(rounds):
            for block in "ABCD":
                robot.place(block)
            robot.reset()
            count += 8
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        return count / wall, count / cpu, (robot.world.steps - steps) * robot.world.time_step / count
    finally:
        robot.close()


def table6(episodes: int, runs: int = 20) -> tuple[float, float, int, list[dict]]:
    """One real batch of Table 6; (wall s, CPU s, env actions, records)."""
    specs = [RunSpec(m, seed=s, history_length=3, max_steps=50, epsilon=0.1, alpha=0.2, gamma=0.9)
             for m in METHODS for s in range(runs)]
    wall, cpu = time.perf_counter(), time.process_time()
    result = run_batch("jaco-blocks", specs, episodes=episodes)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    records = [dict(r, method=s.method) for r, s in zip(result.records, specs)]
    return wall, cpu, result.env_steps * len(specs), records


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200, help="Table 6 episode budget of every run")
    parser.add_argument("--runs", type=int, default=20, help="Table 6 runs per method")
    parser.add_argument("--skip-table6", action="store_true")
    args = parser.parse_args()

    torch.set_num_threads(1)  # one core: CPU seconds then predict an idle machine's wall time
    rate, rate_cpu = fast_actions_per_second()
    print(f"fast mode: {rate:.0f} env actions/s wall, {rate_cpu:.0f} per CPU second (target >= 200)")
    pnp, pnp_cpu, sim = full_pick_and_places_per_second()
    print(f"full motion: {pnp:.2f} pick-and-places/s wall, {pnp_cpu:.2f} per CPU second (target >= 5); "
          f"{sim:.2f} simulated s each (timing.PICK_AND_PLACE_SECONDS = {PICK_AND_PLACE_SECONDS})")
    if args.skip_table6:
        return
    wall, cpu, actions, records = table6(args.episodes, args.runs)
    print(f"Table 6 (fast mode, {4 * args.runs} runs, {args.episodes} episodes each, 50 steps, "
          f"α 0.2, ε 0.1, γ 0.9, N 3): {wall / 60:.1f} min wall, {cpu / 60:.1f} min CPU, {actions} env "
          f"actions ({actions / wall:.0f}/s wall; target <= 10 min)")
    for method in METHODS:
        rows = [r for r in records if r["method"] == method]
        mean = {k: sum(r[k] for r in rows) / len(rows) for k in ("resets", "failures", "episodes", "total_steps")}
        print(f"  {method:8s} " + "  ".join(f"{k} {v:.1f}" for k, v in mean.items())
              + f"  converged {sum(r['converged'] for r in rows)}/{len(rows)}")


if __name__ == "__main__":
    main()
