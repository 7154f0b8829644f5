"""Tests for rfrl.training.fused: the compiled loop gives train()'s results bit for bit.

Every comparison builds the same specs twice and runs one copy through the TorchRL pipeline
(run_batch / train) and one through the fused loop; records, curves, Q-tables, A_d and the
step count must be identical, and so must the components' state afterwards.
"""

from __future__ import annotations

import random

import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rfrl.envs import MazeLayout
from rfrl.experiment import RunSpec, build_batch, run_batch
from rfrl.training import fused, train
from rfrl.training.fused import (
    fused_unsupported_reason,
    run_fused,
    supports_fused,
    train_fused,
)

METHODS = ("standard", "fp", "msr", "rfrl")


def assert_same(fast, slow) -> None:
    assert fast.env_steps == slow.env_steps
    assert fast.records == slow.records
    assert torch.equal(fast.curves, slow.curves)
    assert torch.equal(fast.q_values, slow.q_values)
    assert torch.equal(fast.unsafe, slow.unsafe)


def mixed_specs(n: int, seed: int, *, slip: tuple[float, ...] = (0.0,), max_steps=(3, 8, 20, 60)) -> list[RunSpec]:
    """Every method, N 0..4, short step limits (timeouts), ε 0 and 1 among the usual ones."""
    rng = random.Random(seed)
    return [
        RunSpec(
            method=METHODS[i % 4] if i < 4 else rng.choice(METHODS),
            seed=rng.randrange(10_000),
            history_length=rng.choice([0, 1, 2, 3, 4]),
            max_steps=rng.choice(max_steps),
            epsilon=rng.choice([0.0, 0.1, 0.3, 1.0]),
            alpha=rng.choice([0.5, 0.2, 1.0]),
            gamma=rng.choice([0.9, 0.5]),
            slip=rng.choice(slip),
        )
        for i in range(n)
    ]


@pytest.fixture(scope="module")
def tiny_layout(tmp_path_factory) -> str:
    layout = MazeLayout(rows=("S.#.", "...#", "#..G"), name="tiny")
    path = tmp_path_factory.mktemp("layouts") / "tiny.txt"
    path.write_text("\n".join(layout.rows) + "\n")
    return str(path)


# -- bit for bit against the pipeline -------------------------------------------------------
@pytest.mark.parametrize(
    ("env_name", "slip", "episodes"),
    [("maze-4x4", (0.0,), 25), ("maze-4x4", (0.0, 0.2), 25), ("maze-11x11", (0.0, 0.2), 4), ("tiny", (0.0, 0.2, 1.0), 25)],
)
def test_mixed_batch_matches_pipeline(env_name, slip, episodes, tiny_layout):
    env_name = tiny_layout if env_name == "tiny" else env_name
    specs = mixed_specs(16, seed=len(env_name) + len(slip), slip=slip)
    assert_same(run_fused(env_name, specs, episodes=episodes), run_batch(env_name, specs, episodes=episodes, fused=False))


@pytest.mark.parametrize(("max_total_steps", "converge_k"), [(1, 1), (40, 2), (150, 5)])
def test_step_budget_closing_matches_pipeline(max_total_steps, converge_k):
    specs = mixed_specs(10, seed=max_total_steps, slip=(0.0, 0.2))
    kwargs = {"episodes": 30, "max_total_steps": max_total_steps, "converge_k": converge_k}
    fast, slow = run_fused("maze-4x4", specs, **kwargs), run_batch("maze-4x4", specs, **kwargs, fused=False)
    assert_same(fast, slow)
    budget = torch.tensor([r["budget_total_steps"] for r in fast.records])
    assert (budget >= max_total_steps).any()  # the step budget did close some runs


def test_blocks_and_catch_up_match_pipeline(monkeypatch):
    """Small blocks: each closes on its own and waits, then catches up to the batch's last step."""
    monkeypatch.setattr(fused, "_BLOCK", 3)
    monkeypatch.setattr(fused, "_CHUNK_ROW_STEPS", 20)  # many returns to Python between chunks
    specs = mixed_specs(11, seed=7, slip=(0.0, 0.2))
    assert_same(
        run_fused("maze-4x4", specs, episodes=15, progress=True),
        run_batch("maze-4x4", specs, episodes=15, fused=False),
    )


SPEC = st.builds(
    RunSpec,
    method=st.sampled_from(METHODS),
    seed=st.integers(0, 10_000),
    history_length=st.integers(0, 4),
    max_steps=st.integers(1, 40),
    epsilon=st.sampled_from([0.0, 0.05, 0.1, 0.5, 1.0]),
    alpha=st.sampled_from([0.1, 0.5, 1.0]),
    gamma=st.sampled_from([0.0, 0.9, 1.0]),
    slip=st.sampled_from([0.0, 0.0, 0.2, 1.0]),
)


@settings(max_examples=8, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(specs=st.lists(SPEC, min_size=1, max_size=6), episodes=st.integers(1, 12),
       max_total_steps=st.one_of(st.none(), st.integers(1, 120)))
def test_any_batch_matches_pipeline(specs, episodes, max_total_steps):
    kwargs = {"episodes": episodes, "max_total_steps": max_total_steps, "converge_k": 2}
    assert_same(run_fused("maze-4x4", specs, **kwargs), run_batch("maze-4x4", specs, **kwargs, fused=False))


def test_components_end_in_the_pipeline_state():
    specs = mixed_specs(8, seed=3, slip=(0.0, 0.2))
    a, b = build_batch("maze-4x4", specs), build_batch("maze-4x4", specs)
    kwargs = {"episodes": 10, "converge_k": 2}
    train_fused(a.env, a.learner, counter=a.counter, convergence=a.convergence, **kwargs)
    train(b.env, b.learner, counter=b.counter, convergence=b.convergence, **kwargs)
    assert torch.equal(a.counter._counters, b.counter._counters)
    assert torch.equal(a.counter.episode_steps, b.counter.episode_steps)
    for x, y in ((a.env.base_env, b.env.base_env), (a.learner, b.learner)):
        assert torch.equal(x.draws, y.draws)
    assert torch.equal(a.env.base_env._position, b.env.base_env._position)
    ha, hb = a.env.transform[0].history, b.env.transform[0].history
    assert torch.equal(ha.cursor, hb.cursor) and torch.equal(ha.length, hb.length)
    assert (ha.entries() == hb.entries()).all()
    assert torch.equal(a.convergence.greedy, b.convergence.greedy)


def test_a_run_alone_equals_the_run_in_a_batch():
    specs = mixed_specs(12, seed=11, slip=(0.0, 0.2))
    together = run_fused("maze-4x4", specs, episodes=12)
    for k in (0, 5, 11):
        alone = run_fused("maze-4x4", [specs[k]], episodes=12)
        assert alone.records[0] == together.records[k]
        assert torch.equal(alone.curves[0], together.curves[k])


def test_same_seed_same_numbers():
    specs = mixed_specs(6, seed=5, slip=(0.0, 0.2))
    assert_same(run_fused("maze-4x4", specs, episodes=10), run_fused("maze-4x4", specs, episodes=10))


# -- what the fast path does not run --------------------------------------------------------
def test_unsupported_batches_are_refused_with_the_reason():
    specs = [RunSpec("rfrl", seed=0, max_steps=20)]
    blocks = build_batch("blocks", specs)
    reason = fused_unsupported_reason(blocks.env, blocks.learner, blocks.convergence)
    assert reason is not None and "BlocksEnv" in reason
    assert not supports_fused(blocks.env, blocks.learner)
    with pytest.raises(ValueError, match="BlocksEnv"):
        train_fused(blocks.env, blocks.learner, counter=blocks.counter, convergence=blocks.convergence, episodes=1)
    with pytest.raises(ValueError, match="fused loop cannot run"):
        run_fused("blocks", specs, episodes=1)
    maze = build_batch("maze-4x4", specs)
    assert supports_fused(maze.env, maze.learner, maze.convergence)
    other = build_batch("maze-4x4", specs)
    assert "convergence check" in fused_unsupported_reason(maze.env, maze.learner, other.convergence)
    with pytest.raises(ValueError, match="needs a GreedyPathCheck"):
        train_fused(maze.env, maze.learner, counter=maze.counter, convergence=None, episodes=1)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"episodes": 0}, "episodes must be >= 1"), ({"episodes": 1, "converge_k": 0}, "converge_k must be >= 1"),
     ({"episodes": 1, "max_total_steps": 0}, "max_total_steps must be >= 1")],
)
def test_bad_budgets_raise_like_train(kwargs, message):
    with pytest.raises(ValueError, match=message):
        run_fused("maze-4x4", [RunSpec("fp")], **kwargs)
    with pytest.raises(ValueError, match="history length N must be >= 0"):
        run_fused("maze-4x4", [RunSpec("fp", history_length=-1)], episodes=1)


def test_the_compiled_loop_is_keyed_on_every_kernel_file():
    """numba's cache sees only fused.py's own edits: the loop's closure holds a hash of every
    file whose kernels it compiles in, so an edit of a kernel recompiles it."""
    from pathlib import Path

    from numba.core.dispatcher import Dispatcher

    root = Path(fused.__file__).resolve().parents[1]
    kernels = [v for v in vars(fused).values() if isinstance(v, Dispatcher) and v is not fused._LOOP]
    assert len(kernels) >= 12
    for kernel in kernels:
        module = Path(kernel.py_func.__code__.co_filename).resolve().relative_to(root).as_posix()
        assert module in fused._KERNEL_MODULES, f"{kernel.py_func.__name__} lives in {module}"
    loop = fused._loop()
    cells = [c.cell_contents for c in loop.py_func.__closure__]
    assert cells == [fused._kernel_fingerprint()]
