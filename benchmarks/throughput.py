"""Env-steps per second: rfrl's batched TorchRL pipeline and its fused compiled loop
(:func:`rfrl.training.fused.run_fused`, bit-for-bit the pipeline's results) against a
hand-written Python loop.

The same work every way: maze-11x11, the rfrl method (N 3, 1000 steps an episode, ε 0.1,
α 0.5, γ 0.9), a fixed number of episodes a run, at 50 runs and at 3,500 runs (the size of
the paper's Figure 6-7 sweep). Env steps are transitions (actions executed); recovery moves,
charged to the step budget but executed as one restore, are not counted for either side.
Each measurement runs in a fresh subprocess so its peak memory (max RSS) is its own. On a
shared machine, ``--repeat R`` interleaves the kinds R times and prints the median rate of
each, its spread (min-max) and the median of the per-round ratios, both from wall time and
from the worker's CPU time (less sensitive to other processes).

    python benchmarks/throughput.py                 # 50 and 3,500 runs, 100 episodes a run
    python benchmarks/throughput.py --runs 50 3500 --repeat 3
    python benchmarks/throughput.py --kinds fused handwritten --repeat 5
    python benchmarks/throughput.py --runs 50 --profile
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _batched(runs: int, episodes: int, fused: bool = False) -> dict:
    from rfrl.experiment import RunSpec, run_batch
    from rfrl.training import CURVE_FIELDS
    from rfrl.training.fused import run_fused

    run = run_fused if fused else partial(run_batch, fused=False)  # the pipeline: TorchRL transforms
    specs = [RunSpec("rfrl", seed=s, max_steps=1000) for s in range(runs)]
    run("maze-11x11", specs[:2], episodes=2)  # load the compiled kernels
    start, cpu = time.perf_counter(), time.process_time()
    result = run("maze-11x11", specs, episodes=episodes)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    at_budget = result.curves[:, episodes - 1]
    total = int(at_budget[:, CURVE_FIELDS.index("total_steps")].sum())
    recovery = int(at_budget[:, CURVE_FIELDS.index("recovery_steps")].sum())
    return {"wall": wall, "cpu": cpu, "env_steps": total - recovery, "batched_steps": result.env_steps}


def _rfrl(runs: int, episodes: int) -> dict:
    return _batched(runs, episodes)


def _fused(runs: int, episodes: int) -> dict:
    return _batched(runs, episodes, fused=True)


def _handwritten(runs: int, episodes: int) -> dict:
    sys.path.insert(0, str(HERE))
    from handwritten_loop import MAZE_11, run_handwritten

    start, cpu = time.perf_counter(), time.process_time()
    out = run_handwritten(MAZE_11, n_runs=runs, episodes=episodes, history_length=3, max_steps=1000)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    recovery = sum(r["recovery_steps"] for r in out["records"])
    return {"wall": wall, "cpu": cpu, "env_steps": out["env_steps"] - recovery}


KINDS = {"rfrl": _rfrl, "fused": _fused, "handwritten": _handwritten}


def _worker(kind: str, runs: int, episodes: int) -> None:
    result = KINDS[kind](runs, episodes)
    result["max_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps(result))


def _measure(kind: str, runs: int, episodes: int) -> dict:
    out = subprocess.run(
        [sys.executable, __file__, "--worker", kind, "--runs", str(runs), "--episodes", str(episodes)],
        check=True, capture_output=True, text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def _profile(runs: int, episodes: int) -> None:
    import cProfile
    import pstats

    _rfrl(2, 2)
    profiler = cProfile.Profile()
    profiler.enable()
    _rfrl(runs, episodes)
    profiler.disable()
    stats = pstats.Stats(profiler)
    total = stats.total_tt
    groups: dict[str, float] = {}
    for (file, _, func), (_, _, tottime, _, _) in stats.stats.items():
        if "/rfrl/" in file:
            group = "rfrl " + Path(file).stem
        elif "tensordict" in file:
            group = "tensordict"
        elif "torchrl" in file:
            group = "torchrl"
        elif "torch" in file or file == "~":
            group = "torch / builtins"
        else:
            group = "other"
        groups[group] = groups.get(group, 0.0) + tottime
    print(f"\nwhere the time goes at {runs} runs (cProfile self time, {total:.2f} s total):")
    for group, t in sorted(groups.items(), key=lambda kv: -kv[1]):
        print(f"  {group:40s} {t:6.2f} s  {100 * t / total:5.1f}%")


def _spread(values: list[float]) -> str:
    med = statistics.median(values)
    if len(values) < 2:
        return f"{med:>12,.0f}"
    return f"{med:>12,.0f} ({min(values):,.0f}-{max(values):,.0f})"


def _report(runs: int, kinds: list[str], rounds: list[dict[str, dict]]) -> None:
    print(f"\n{runs} runs, {len(rounds)} interleaved round(s): median env-steps/s (min-max)")
    for clock in ("wall", "cpu"):
        print(f"  by {clock} time:")
        for kind in kinds:
            rates = [r[kind]["env_steps"] / r[kind][clock] for r in rounds]
            line = f"    {kind:12s} {_spread(rates)}"
            if kind != "handwritten" and "handwritten" in kinds:
                ratios = [r[kind]["env_steps"] / r[kind][clock] / (r["handwritten"]["env_steps"] / r["handwritten"][clock]) for r in rounds]
                line += f"   x hand-written: {_spread_ratio(ratios)}"
            print(line)
    for kind in kinds:
        if kind != "handwritten":
            peak = statistics.median(r[kind]["max_rss_mib"] for r in rounds)
            wall = statistics.median(r[kind]["wall"] for r in rounds)
            print(f"  {kind}: peak {peak:,.0f} MiB, wall {wall:.1f} s, {rounds[0][kind]['batched_steps']:,} batched steps")


def _spread_ratio(values: list[float]) -> str:
    med = statistics.median(values)
    return f"{med:.2f}" if len(values) < 2 else f"{med:.2f} ({min(values):.2f}-{max(values):.2f})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, nargs="*", default=[50, 3500])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--kinds", nargs="+", choices=list(KINDS), default=["rfrl", "fused", "handwritten"])
    parser.add_argument("--repeat", type=int, default=1, help="interleaved rounds per size (medians reported)")
    parser.add_argument("--profile", action="store_true", help="also profile the rfrl pipeline")
    parser.add_argument("--worker", choices=list(KINDS), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        _worker(args.worker, args.runs[0], args.episodes)
        return
    print(f"maze-11x11, rfrl (N 3, 1000 steps an episode), {args.episodes} episodes a run")
    for runs in args.runs:
        rounds = []
        for i in range(args.repeat):
            order = args.kinds if i % 2 == 0 else args.kinds[::-1]  # alternate who goes first
            rounds.append({kind: _measure(kind, runs, args.episodes) for kind in order})
        _report(runs, args.kinds, rounds)
    if args.profile:
        for runs in args.runs:
            _profile(runs, args.episodes)


if __name__ == "__main__":
    main()
