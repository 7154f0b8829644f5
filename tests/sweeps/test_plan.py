"""Expanding a sweep into runs (W&B's grid order, seeded random draws) and batching them."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from rfrl.sweeps import (
    RunArgs,
    SweepConfig,
    SweepConfigError,
    expand,
    load_sweep,
    plan_batches,
    run_job,
)
from rfrl.sweeps.yaml_lines import load_yaml


def _sweep(text: str) -> SweepConfig:
    return SweepConfig.from_dict(load_yaml(text), source="s.yaml")


GRID = """
method: grid
parameters:
  seed: {values: [0, 1, 2]}
  method: {values: [msr, rfrl]}
  history_length: {min: 1, max: 2}
  env: {value: maze-4x4}
"""

RANDOM = """
method: random
run_cap: 40
parameters:
  seed: {min: 0, max: 1000}
  alpha: {distribution: log_uniform_values, min: 0.05, max: 1.0}
  epsilon: {distribution: q_uniform, min: 0.0, max: 0.3, q: 0.05}
  max_steps: {distribution: q_uniform, min: 100, max: 400, q: 50}
  method: {values: [msr, rfrl], probabilities: [0.25, 0.75]}
"""


def test_grid_is_the_product_in_wandbs_order() -> None:
    runs = expand(_sweep(GRID))
    # W&B sorts parameters by name and varies the last one fastest
    expected = list(itertools.product(["maze-4x4"], [1, 2], ["msr", "rfrl"], [0, 1, 2]))
    assert [(r.env, r.history_length, r.method, r.seed) for r in runs] == expected
    assert all(r.max_steps == RunArgs().max_steps for r in runs)  # unset arguments keep their defaults


def test_grid_cap_and_count() -> None:
    assert len(expand(_sweep(GRID + "run_cap: 5\n"))) == 5
    assert len(expand(_sweep(GRID), count=7)) == 7
    with pytest.raises(ValueError, match="count must be >= 1"):
        expand(_sweep(GRID), count=0)


def test_random_is_reproducible_and_seeded() -> None:
    sweep = _sweep(RANDOM)
    first, again, other = expand(sweep), expand(sweep), expand(sweep, seed=1)
    assert first == again and first != other
    assert len(first) == 40 and len(expand(sweep, count=9)) == 9
    assert all(0.05 <= r.alpha <= 1.0 and r.max_steps % 50 == 0 for r in first)
    assert all(np.isclose(r.epsilon / 0.05, round(r.epsilon / 0.05)) for r in first)
    assert 0.5 < np.mean([r.method == "rfrl" for r in expand(sweep, count=400)]) < 0.95


def test_random_needs_a_count() -> None:
    with pytest.raises(SweepConfigError, match="a random sweep needs run_cap: in the file, or --count"):
        expand(_sweep("method: random\nparameters:\n  seed: {min: 0, max: 3}\n"))


def test_repeated_runs_are_dropped() -> None:
    runs = expand(_sweep("method: random\nrun_cap: 50\nparameters:\n  seed: {values: [0, 1]}\n"))
    assert sorted(r.seed for r in runs) == [0, 1]


def test_drawn_values_are_checked() -> None:
    sweep = _sweep("method: random\nrun_cap: 50\nparameters:\n  alpha: {distribution: normal, mu: 0.5, sigma: 2}\n")
    with pytest.raises(SweepConfigError, match=r"s.yaml: the run \{'alpha': .*\} is not valid: alpha must lie in"):
        expand(sweep)


def test_batches_group_by_env_and_budget() -> None:
    runs = [
        RunArgs(env=env, episodes=episodes, seed=seed, max_steps=steps, method=method)
        for env in ("maze-4x4", "maze-11x11") for episodes in (10, 20) for seed in range(3)
        for steps in (300, 100) for method in ("msr", "fp")
    ]
    jobs = plan_batches(runs, chunk=5)
    assert sum(len(j) for j in jobs) == len(runs)
    assert {id(r) for j in jobs for r in j.runs} == {id(r) for r in runs}
    for job in jobs:
        assert len(job) <= 5
        assert {r.batch_key() for r in job.runs} == {(job.env, job.episodes, job.total_steps)}
        assert [r.max_steps for r in job.runs] == sorted(r.max_steps for r in job.runs)
    assert [j.index for j in jobs] == list(range(len(jobs)))
    assert len(plan_batches(runs)) == 4  # one a group without a chunk
    with pytest.raises(ValueError, match="chunk must be >= 1"):
        plan_batches(runs, chunk=0)


def test_a_run_gives_the_same_numbers_alone_or_in_a_mixed_batch() -> None:
    runs = [
        RunArgs(method="msr", seed=4, history_length=1, max_steps=50, episodes=15),
        RunArgs(method="rfrl", seed=9, history_length=3, max_steps=120, episodes=15, epsilon=0.2),
        RunArgs(method="standard", seed=2, history_length=0, max_steps=80, episodes=15, alpha=0.3, slip=0.2),
    ]
    (job,) = plan_batches(runs)
    together = run_job(job)
    for run in runs:
        (alone_job,) = plan_batches([run])
        alone = run_job(alone_job)
        i = job.runs.index(run)
        assert alone.records[0] == together.records[i]
        assert np.array_equal(alone.curves[0], together.curves[i])


def test_the_papers_fig6_plan() -> None:
    root = Path(__file__).resolve().parents[2]
    jobs = plan_batches(expand(load_sweep(root / "recipes" / "sweeps" / "fig6.yaml")), chunk=500)
    assert len(jobs) == 7 and {(j.env, j.episodes, j.total_steps) for j in jobs} == {("maze-11x11", 300, 20000)}
