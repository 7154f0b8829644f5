"""Tests for the training loop through rfrl.experiment.run_batch: accounting, batch
invariance, determinism and the four methods' semantics on the 4x4 maze."""

from __future__ import annotations

import random

import pytest
import torch
from torchrl.envs import TransformedEnv

from rfrl.experiment import RunSpec, build_batch, run_batch
from rfrl.learners.tabular_q import TabularQ
from rfrl.methods import get_method
from rfrl.registry import make_env
from rfrl.training.convergence import GreedyPathCheck
from rfrl.training.loop import CURVE_FIELDS, train
from rfrl.transforms import ResetCounter

METHODS = ("standard", "fp", "msr", "rfrl")
F = {name: i for i, name in enumerate(CURVE_FIELDS)}


def deltas(curves: torch.Tensor) -> torch.Tensor:
    """Per-episode increments of the cumulative curves ``[B, E, F]``."""
    return torch.diff(curves, dim=1, prepend=torch.zeros_like(curves[:, :1]))


def mixed_specs(n: int, seed: int, *, slip: tuple[float, ...] = (0.0,)) -> list[RunSpec]:
    rng = random.Random(seed)
    return [
        RunSpec(
            method=rng.choice(METHODS),
            seed=rng.randrange(10_000),
            history_length=rng.choice([0, 1, 2, 3, 5]),
            max_steps=rng.choice([8, 15, 40, 80]),
            epsilon=rng.choice([0.1, 0.3]),
            alpha=rng.choice([0.5, 0.2]),
            slip=rng.choice(slip),
        )
        for _ in range(n)
    ]


def build(env_name: str, specs: list[RunSpec]) -> tuple[TransformedEnv, TabularQ, ResetCounter, GreedyPathCheck]:
    """The transformed env, learner, counter and check, stacked exactly as run_batch does."""
    batch = build_batch(env_name, specs)
    return batch.env, batch.learner, batch.counter, batch.convergence


# -- accounting ------------------------------------------------------------------------------
ACCOUNTING_SPECS = [
    RunSpec(m, seed=s, history_length=n, max_steps=ms, epsilon=0.3)
    for m in METHODS
    for s, n, ms in ((0, 3, 10), (1, 1, 12), (2, 2, 25), (3, 0, 10), (4, 5, 60))
]


@pytest.fixture(scope="module")
def accounting_result():
    return run_batch("maze-4x4", ACCOUNTING_SPECS, episodes=150)


def test_curves_shape_and_monotone(accounting_result) -> None:
    curves = accounting_result.curves
    assert curves.shape == (len(ACCOUNTING_SPECS), 150, len(CURVE_FIELDS))
    d = deltas(curves)
    cumulative = [F[k] for k in ("resets", "failures", "recoveries", "recovery_steps", "total_steps")]
    assert (d[:, :, cumulative] >= 0).all()
    assert (d[:, :, F["total_steps"]] >= 1).all()  # every episode takes at least one step
    assert set(curves[:, :, F["success"]].unique().tolist()) <= {0, 1}


def test_accounting_per_episode(accounting_result) -> None:
    d = deltas(accounting_result.curves)
    saw_timeout = saw_failure_reset = saw_recovery = 0
    for b, spec in enumerate(ACCOUNTING_SPECS):
        resets, fails = d[b, :, F["resets"]], d[b, :, F["failures"]]
        recs, rsteps, steps = d[b, :, F["recoveries"]], d[b, :, F["recovery_steps"]], d[b, :, F["total_steps"]]
        m = spec.max_steps
        assert set(resets.tolist()) <= {0, 1}, spec  # an episode ends in at most one reset
        recovers = get_method(spec.method).recovers and spec.history_length > 0
        if not recovers:
            # a failure ends the episode with a manual reset; the rest are goals or timeouts
            assert set(fails.tolist()) <= {0, 1}, spec
            assert (recs == 0).all() and (rsteps == 0).all()
            assert (resets >= fails).all()
            timeout = (resets == 1) & (fails == 0)
            assert (steps[timeout] == m).all(), spec  # a timeout is exactly the step budget
            assert (steps <= m).all()
            saw_timeout += int(timeout.sum())
            saw_failure_reset += int(fails.sum())
            rec = accounting_result.records[b]
            assert rec["budget_resets"] == rec["budget_failures"] + int(timeout.sum())
        else:
            # every failure is recovered; the only manual resets are timeouts
            assert torch.equal(recs, fails), spec
            assert (rsteps <= (spec.history_length - 1) * recs).all()  # d <= N - 1 moves back
            timeout = resets == 1
            goal = resets == 0
            # a timeout ends at the budget (a recovery may overshoot it by at most N - 1 steps)
            assert (steps[timeout] >= m).all() and (steps[timeout] <= m + spec.history_length - 1).all(), spec
            assert (steps[goal] <= m).all(), spec
            saw_timeout += int(timeout.sum())
            saw_recovery += int(recs.sum())
            rec = accounting_result.records[b]
            assert rec["budget_recoveries"] == rec["budget_failures"]
    # the specs really exercise all three kinds of episode end
    assert saw_timeout > 0 and saw_failure_reset > 0 and saw_recovery > 0


def test_records_agree_with_curves(accounting_result) -> None:
    curves = accounting_result.curves
    for b, rec in enumerate(accounting_result.records):
        end = curves[b, -1]
        for name in ("resets", "failures", "recoveries", "total_steps"):
            assert rec[f"budget_{name}"] == int(end[F[name]])
        assert rec["budget_episodes"] == 150
        at = rec["episodes"]
        assert rec["converged"] == (rec["episodes_to_converge"] is not None)
        if rec["converged"]:
            assert at == rec["episodes_to_converge"] and 1 <= at <= 150
            assert rec["steps_to_converge"] == rec["total_steps"] == int(curves[b, at - 1, F["total_steps"]])
        else:
            assert at == 150 and rec["steps_to_converge"] is None
        for name in ("resets", "failures", "recoveries", "recovery_steps", "total_steps"):
            assert rec[name] == int(curves[b, at - 1, F[name]])


def test_counters_match_transitions() -> None:
    """Drive the run_batch stack by hand and count every episode end from the transitions."""
    specs = [
        RunSpec(m, seed=s, history_length=n, max_steps=ms, epsilon=0.3)
        for m in METHODS
        for s, n, ms in ((0, 3, 9), (1, 2, 20), (2, 0, 12))
    ]
    b = len(specs)
    env, learner, counter, _ = build("maze-4x4", specs)
    goal = env.base_env.layout.goal
    seen = {k: torch.zeros(b, dtype=torch.int64) for k in ("failure", "recovered", "truncated", "done", "goal", "extra")}
    td = env.reset()
    steps = 1500
    for _ in range(steps):
        learner(td)
        tr, td = env.step_and_maybe_reset(td)
        learner.update(tr)
        nxt = tr["next"]
        fail, recd = nxt["failure"].reshape(-1), nxt["recovered"].reshape(-1)
        trunc, done = nxt["truncated"].reshape(-1), nxt["done"].reshape(-1)
        at_goal = (nxt["observation"] == goal) & done
        # an episode ends in exactly one way
        assert torch.equal(done, trunc | at_goal | (fail & ~recd))
        assert not (at_goal & fail).any()
        seen["failure"] += fail
        seen["recovered"] += recd
        seen["truncated"] += trunc
        seen["done"] += done
        seen["goal"] += at_goal
        seen["extra"] += nxt["recovery_steps"].reshape(-1)
        # the step budget: truncated exactly when this episode's steps reach max_steps
        limit = counter.max_steps
        sc = nxt.get("episode_steps", None)  # this episode's charged steps (older name: step_count)
        sc = (nxt["step_count"] if sc is None else sc).reshape(-1)
        assert torch.equal(trunc, (sc >= limit) & ~at_goal & ~(fail & ~recd))
    c = counter.counters()
    assert torch.equal(c["failures"], seen["failure"])
    assert torch.equal(c["recoveries"], seen["recovered"])
    assert torch.equal(c["episodes"], seen["done"])
    assert torch.equal(c["goals"], seen["goal"])
    assert torch.equal(c["recovery_steps"], seen["extra"])
    assert torch.equal(c["total_steps"], steps + seen["extra"])
    unrecovered = seen["failure"] - seen["recovered"]
    assert torch.equal(c["resets"], unrecovered + seen["truncated"])
    assert torch.equal(c["episodes"], c["goals"] + c["resets"])
    for k, spec in enumerate(specs):
        if get_method(spec.method).recovers and spec.history_length > 0:
            assert c["recoveries"][k] == c["failures"][k]  # every failure is recovered
            assert c["resets"][k] == seen["truncated"][k]  # resets = timed-out episodes
        else:
            assert c["recoveries"][k] == 0
            assert c["resets"][k] == c["failures"][k] + seen["truncated"][k]
    assert (seen["truncated"] > 0).any() and (seen["recovered"] > 0).any() and (unrecovered > 0).any()


def test_train_records_match_counters() -> None:
    """``train`` with its own stack: at the budget, records equal the counters when every run
    stopped exactly at its budget (a single run always does)."""
    for spec in (RunSpec("rfrl", seed=3, max_steps=30), RunSpec("standard", seed=4, max_steps=30)):
        env, learner, counter, check = build("maze-4x4", [spec])
        result = train(env, learner, counter=counter, convergence=check, episodes=40)
        rec = result.records[0]
        c = counter.counters()
        assert int(c["episodes"][0]) == 40
        for name in ("resets", "failures", "recoveries", "total_steps"):
            assert rec[f"budget_{name}"] == int(c[name][0])
        assert result.env_steps == int(c["total_steps"][0]) - int(c["recovery_steps"][0])


# -- semantics on maze-4x4 ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def semantics_result():
    specs = [RunSpec(m, seed=s, history_length=3, max_steps=200) for m in METHODS for s in range(20)]
    return specs, run_batch("maze-4x4", specs, episodes=300)


def test_fp_fails_at_most_once_per_obstacle_pair(semantics_result) -> None:
    specs, result = semantics_result
    for spec, rec in zip(specs, result.records):
        if spec.method in ("fp", "rfrl"):
            # 9 (free cell, action) pairs lead into an obstacle; A_d masks each after one failure
            assert rec["budget_failures"] <= 9, (spec, rec)
            assert rec["failures"] <= rec["budget_failures"]
    fp_fail = [r["budget_failures"] for s, r in zip(specs, result.records) if s.method == "fp"]
    std_fail = [r["budget_failures"] for s, r in zip(specs, result.records) if s.method == "standard"]
    assert sum(std_fail) > sum(fp_fail)  # standard keeps failing, fp stops


def test_fp_and_standard_reset_after_every_failure(semantics_result) -> None:
    specs, result = semantics_result
    for spec, rec in zip(specs, result.records):
        if spec.method in ("standard", "fp"):
            assert rec["budget_recoveries"] == 0
            assert rec["budget_resets"] >= rec["budget_failures"] > 0
            if spec.method == "standard":
                assert rec["budget_resets"] == rec["budget_failures"]  # no timeouts at 200 steps here


def test_msr_and_rfrl_need_no_manual_reset(semantics_result) -> None:
    specs, result = semantics_result
    for spec, rec in zip(specs, result.records):
        if spec.method in ("msr", "rfrl"):
            assert rec["budget_resets"] == 0, (spec, rec)
            assert rec["budget_recoveries"] == rec["budget_failures"] > 0


def test_unsafe_sets_only_hold_obstacle_pairs(semantics_result) -> None:
    specs, result = semantics_result
    if getattr(result, "unsafe", None) is None:
        pytest.skip("TrainResult does not expose the danger sets")
    model = make_env("maze-4x4").nominal_model()
    assert not (result.unsafe & ~model.failure).any()  # A_d records only true failures
    for k, spec in enumerate(specs):
        if spec.method in ("fp", "rfrl"):
            assert int(result.unsafe[k].sum()) == result.records[k]["budget_failures"]


# -- batch invariance and determinism ---------------------------------------------------------
def assert_same_run(a, i: int, b, j: int) -> None:
    assert a.records[i] == b.records[j]
    assert torch.equal(a.curves[i], b.curves[j])


@pytest.mark.parametrize("slip", [(0.0,), (0.0, 0.2)], ids=["deterministic", "slip"])
def test_run_does_not_depend_on_its_companions(slip: tuple[float, ...]) -> None:
    """Run k inside two different 64-run batches (other companions, other order) is identical."""
    specs = mixed_specs(64, 0, slip=slip)
    other = mixed_specs(64, 1, slip=slip)
    picked = list(range(0, 64, 5))
    companions = [specs[k] for k in picked] + other[: 64 - len(picked)]
    random.Random(2).shuffle(companions)
    first = run_batch("maze-4x4", specs, episodes=40)
    second = run_batch("maze-4x4", companions, episodes=40)
    for k in picked:
        assert_same_run(first, k, second, companions.index(specs[k]))


# Regression: a run alone used to differ from the same run inside a batch, because
# MazeEnv._reset's 'observation' aliased the env's _position buffer: on a full reset (always,
# for a batch of one) TorchRL kept that tensor in the step tensordict and _maze_step then
# overwrote it, so the learner updated Q(s_1, a_0) instead of Q(s_0, a_0) at every episode
# start; in a larger batch, partial resets copied the value instead.
@pytest.mark.parametrize("slip", [(0.0,), (0.0, 0.2)], ids=["deterministic", "slip"])
def test_run_alone_equals_run_in_batch_of_64(slip: tuple[float, ...]) -> None:
    specs = mixed_specs(64, 3, slip=slip)
    batch = run_batch("maze-4x4", specs, episodes=40)
    for k in range(0, 64, 9):
        alone = run_batch("maze-4x4", [specs[k]], episodes=40)
        assert_same_run(alone, 0, batch, k)


def test_same_specs_twice_identical() -> None:
    specs = mixed_specs(24, 5, slip=(0.0, 0.2))
    a = run_batch("maze-4x4", specs, episodes=30)
    b = run_batch("maze-4x4", specs, episodes=30)
    assert a.records == b.records
    assert torch.equal(a.curves, b.curves)
    assert a.env_steps == b.env_steps


def test_seed_matters() -> None:
    a = run_batch("maze-4x4", [RunSpec("standard", seed=s, epsilon=0.3) for s in (1, 2)], episodes=40)
    assert not torch.equal(a.curves[0], a.curves[1])


def test_identical_specs_in_one_batch_agree() -> None:
    spec = RunSpec("rfrl", seed=11, history_length=2, max_steps=30, slip=0.2)
    result = run_batch("maze-4x4", [spec, RunSpec("fp", seed=1), spec], episodes=40)
    assert_same_run(result, 0, result, 2)


def test_eleven_by_eleven_smoke() -> None:
    specs = [RunSpec(m, seed=0, max_steps=60) for m in METHODS]
    result = run_batch("maze-11x11", specs, episodes=8)
    assert result.curves.shape == (4, 8, len(CURVE_FIELDS))
    by = {s.method: r for s, r in zip(specs, result.records)}
    assert by["msr"]["budget_recoveries"] == by["msr"]["budget_failures"]
    assert by["standard"]["budget_recoveries"] == 0


def test_step_budget_closes_runs_at_their_own_episode() -> None:
    """Runs whose step budget ends early keep acting while the batch finishes; what they do
    then never counts: their records and curves stop at the episode that reached the budget."""
    # run 0 learns fast (short episodes); run 1 explores at random (long episodes), so run 0
    # plays many more episodes while run 1 finishes the episode that closes its budget
    specs = [RunSpec("rfrl", seed=0, max_steps=200), RunSpec("rfrl", seed=1, max_steps=200, epsilon=1.0)]
    result = run_batch("maze-4x4", specs, episodes=400, max_total_steps=300)
    steps_i = CURVE_FIELDS.index("total_steps")
    for b, record in enumerate(result.records):
        n = record["budget_episodes"]
        assert 1 <= n <= 400
        curve = result.curves[b, :, steps_i]
        assert curve[n - 1] >= 300 and (n == 1 or curve[n - 2] < 300)  # closed by the step budget
        assert record["budget_total_steps"] == int(curve[n - 1]) > 0
        assert bool((result.curves[b, n:] == result.curves[b, n - 1]).all())  # flat afterwards
