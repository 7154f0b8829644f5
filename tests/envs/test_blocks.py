"""Tests for rfrl.envs.blocks.BlocksEnv: specs, the stacking rules, masks, restores, and the
four methods end to end on it."""

from __future__ import annotations

import copy
import json
import pickle
import subprocess
import sys

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from rfrl.danger_set import DangerSet
from rfrl.envs import BlocksEnv
from rfrl.envs import block_rules as rules
from rfrl.envs.blocks import GOAL, START, block_tables
from rfrl.experiment import RunSpec, build_batch, run_batch
from rfrl.registry import make_env
from rfrl.training.convergence import GreedyPathCheck

A, B, C, D = range(4)
STANDING = ("", "A", "AB", "AC", "ABC", "ACB", "ABCD")
#: every stack the rules make fall (the paper's list, and anything not starting with A)
FALLING = ("ACD", "AD", "ABD", "ACBD", "B", "C", "D")


def sid(name: str) -> int:
    return rules.state_index(name)


def step(env: BlocksEnv, actions: list[int]) -> TensorDict:
    td = TensorDict({"action": torch.tensor(actions, dtype=torch.int64)}, batch_size=env.batch_size)
    return env.step(td)["next"]


def place(env: BlocksEnv, stack: str) -> TensorDict:
    """Resets a one-run env and places ``stack`` block by block; returns the last step's output."""
    out = env.reset()
    for name in stack:
        out = step(env, [rules.block_index(name)])
    return out


def restore(env: BlocksEnv, states: list[int], rows: list[bool] | None = None,
            td: TensorDict | None = None) -> TensorDict:
    """``env.reset(td, set_state=True)`` for ``rows`` (default all); as TorchRL's partial
    reset asks, ``td`` should hold the current data of the rows not being reset."""
    (b,) = env.batch_size
    rows = [True] * b if rows is None else rows
    td = TensorDict(batch_size=[b]) if td is None else td.clone()
    td["stack"] = torch.tensor(states)
    td["_reset"] = torch.tensor(rows).reshape(b, 1)
    return env.reset(td, set_state=True)


# -- specs ------------------------------------------------------------------------------
@pytest.mark.parametrize("batch_size", [1, 8])
def test_check_env_specs(batch_size: int) -> None:
    env = BlocksEnv(batch_size=batch_size, seed=3)
    check_env_specs(env, seed=0)
    assert env._supports_set_state
    assert set(env.state_spec.keys()) == {"stack"}
    assert (env.num_states, env.num_actions) == (65, 4)
    td = env.reset()
    assert td["observation"].dtype == torch.int64 and td["observation"].shape == (batch_size,)
    assert td["action_mask"].shape == (batch_size, 4) and td["failure"].shape == (batch_size, 1)
    assert "BlocksEnv" in repr(env) and f"batch_size=({batch_size},)" in repr(env)


def test_random_rollout_respects_the_mask() -> None:
    """The action spec carries the mask (like TorchRL's ActionMask), so rand_action never
    places a block twice: a long random rollout with resets raises nothing."""
    env = BlocksEnv(batch_size=4)
    rollout = env.rollout(200, break_when_any_done=False)
    placed = rollout["action"]
    masks = rollout["action_mask"]
    assert masks.gather(-1, placed.unsqueeze(-1)).all()


# -- the rules ----------------------------------------------------------------------------
def test_goal_stands_and_ends_the_episode() -> None:
    env = BlocksEnv()
    rewards = []
    env.reset()
    for block in (A, B, C, D):
        out = step(env, [block])
        rewards.append(out["reward"].item())
        assert not out["failure"].item()
    assert rewards == [0.0, 0.0, 0.0, 1.0]
    assert out["observation"].item() == GOAL == sid("ABCD")
    assert out["terminated"].item() and out["done"].item() and not out["truncated"].item()
    assert not out["action_mask"].any()  # every block is placed


@pytest.mark.parametrize("stack", FALLING)
def test_each_listed_failure_falls_and_the_stack_stays(stack: str) -> None:
    env = BlocksEnv()
    before = place(env, stack[:-1])
    assert not before["failure"].any()
    out = step(env, [rules.block_index(stack[-1])])
    assert out["failure"].item() and out["terminated"].item()
    assert out["reward"].item() == -1.0
    assert out["observation"].item() == out["stack"].item() == sid(stack[:-1])
    assert out["action_mask"].tolist() == before["action_mask"].tolist()


@pytest.mark.parametrize("stack", STANDING[1:-1])
def test_standing_stacks_give_no_reward_and_go_on(stack: str) -> None:
    out = place(BlocksEnv(), stack)
    assert out["observation"].item() == sid(stack)
    assert (out["reward"].item(), out["failure"].item(), out["done"].item()) == (0.0, False, False)


def test_acb_is_a_dead_end() -> None:
    env = BlocksEnv()
    out = place(env, "ACB")
    assert out["action_mask"].tolist() == [[False, False, False, True]]  # only D is left
    out = step(env, [D])
    assert out["failure"].item() and out["observation"].item() == sid("ACB")


def test_mask_is_the_unplaced_blocks() -> None:
    env = BlocksEnv()
    for stack in STANDING:
        out = restore(env, [sid(stack)])
        expected = [rules.BLOCKS[i] not in stack for i in range(4)]
        assert out["action_mask"].tolist() == [expected], stack


@pytest.mark.parametrize("bad", [-1, 4, 7])
def test_action_out_of_range_is_an_error(bad: int) -> None:
    env = BlocksEnv()
    env.reset()
    with pytest.raises(ValueError, match="outside 0..3"):
        step(env, [bad])


def test_placing_a_placed_block_is_an_error_and_changes_no_row() -> None:
    env = BlocksEnv(batch_size=2)
    env.reset()
    step(env, [A, A])
    with pytest.raises(ValueError, match="already on the stack"):
        step(env, [B, A])  # row 1 repeats A; row 0 must not move either
    assert step(env, [B, B])["observation"].tolist() == [sid("AB")] * 2


# -- restore ------------------------------------------------------------------------------
def test_restore_is_exact_and_only_for_the_selected_rows() -> None:
    env = BlocksEnv(batch_size=3)
    env.reset()
    current = step(env, [A, A, A])
    out = restore(env, [sid("ACB"), sid("ABC"), 0], rows=[True, False, True], td=current)
    assert out["observation"].tolist() == [sid("ACB"), sid("A"), START]
    assert not out["done"].any() and not out["failure"].any()
    # the env's own output (before TorchRL merges it into the input, whose non-reset rows
    # it keeps, "stack" included) agrees
    raw = env._reset(
        TensorDict(stack=torch.tensor([sid("ACB"), 0, 0]), _reset=torch.tensor([[False], [False], [True]]),
                   batch_size=[3]), set_state=True,
    )
    assert raw["observation"].tolist() == raw["stack"].tolist() == [sid("ACB"), sid("A"), START]
    assert step(env, [D, B, A])["failure"].squeeze(-1).tolist() == [True, False, False]


def test_plain_partial_reset_goes_to_the_empty_target() -> None:
    env = BlocksEnv(batch_size=2)
    env.reset()
    td = step(env, [A, A])
    td["_reset"] = torch.tensor([[False], [True]])
    assert env.reset(td, set_state=False)["observation"].tolist() == [sid("A"), START]
    assert step(env, [B, A])["observation"].tolist() == [sid("AB"), sid("A")]


@pytest.mark.parametrize("bad", [-1, 65, 1000])
def test_restore_out_of_range_is_an_error(bad: int) -> None:
    env = BlocksEnv(batch_size=2)
    env.reset()
    step(env, [A, A])
    with pytest.raises(ValueError, match="outside 0..64"):
        restore(env, [sid("AB"), bad])
    assert step(env, [C, B])["observation"].tolist() == [sid("AC"), sid("AB")]  # unchanged


@pytest.mark.parametrize("stack", FALLING)
def test_restoring_a_stack_that_falls_is_an_error(stack: str) -> None:
    env = BlocksEnv(batch_size=2)
    env.reset()
    step(env, [A, A])
    with pytest.raises(ValueError, match="falls over"):
        restore(env, [sid("AB"), sid(stack)])
    assert step(env, [B, C])["observation"].tolist() == [sid("AB"), sid("AC")]  # unchanged


def test_restore_needs_the_stack_key() -> None:
    env = BlocksEnv()
    with pytest.raises(KeyError, match="'stack'"):
        env.reset(TensorDict({"_reset": torch.ones(1, 1, dtype=torch.bool)}, batch_size=[1]), set_state=True)


# -- construction, seeding, copies --------------------------------------------------------
@pytest.mark.parametrize("batch_size", [0, (2, 2), -3])
def test_bad_batch_size(batch_size) -> None:
    with pytest.raises(ValueError, match="batch_size"):
        BlocksEnv(batch_size=batch_size)


def test_bad_device_and_seed_count() -> None:
    with pytest.raises(ValueError, match="CPU only"):
        BlocksEnv(device="meta")
    with pytest.raises(ValueError, match="need 3 seeds"):
        BlocksEnv(batch_size=3).set_seeds(torch.arange(2))
    env = BlocksEnv(batch_size=3, seed=10)
    assert env.seeds.tolist() == [10, 11, 12]
    env.set_seed(4)
    assert env.seeds.tolist() == [4, 5, 6]


def test_copies_continue_independently() -> None:
    env = BlocksEnv(batch_size=2)
    env.reset()
    step(env, [A, A])
    for clone in (copy.deepcopy(env), pickle.loads(pickle.dumps(env))):
        assert step(clone, [C, B])["observation"].tolist() == [sid("AC"), sid("AB")]
    assert step(env, [B, C])["observation"].tolist() == [sid("AB"), sid("AC")]


def test_registered_as_a_plugin() -> None:
    env = make_env("blocks", batch_size=2)
    assert isinstance(env, BlocksEnv) and env.batch_size == (2,)
    from rfrl.envs.builtin import blocks

    assert (blocks.default_max_steps, blocks.default_alpha) == (50, 0.2)
    with pytest.raises(ValueError, match="deterministic"):
        make_env("blocks", batch_size=1, slip=0.2)


# -- the model and the greedy check -------------------------------------------------------
def test_tables_and_nominal_model() -> None:
    valid, failure, next_state, standing = block_tables()
    assert [rules.stack_name(s) for s in standing.nonzero().flatten().tolist()] == sorted(
        (s or "-" for s in STANDING), key=lambda n: (0 if n == "-" else len(n), n)
    )
    reachable = [sid(s) for s in STANDING]
    pairs = {(rules.stack_name(s), rules.BLOCKS[a]) for s in reachable for a in range(4) if failure[s, a]}
    assert pairs == {("-", "B"), ("-", "C"), ("-", "D"), ("A", "D"), ("AB", "D"), ("AC", "D"), ("ACB", "D")}
    assert not (failure & ~valid).any()
    stay = torch.arange(65).unsqueeze(-1).expand(65, 4)
    assert (next_state[failure] == stay[failure]).all()  # a fall leaves the stack as it was
    model = BlocksEnv().nominal_model()
    assert (model.start, model.goal, model.shortest_path) == (START, GOAL, 4)
    assert torch.equal(model.valid, valid) and torch.equal(model.next_state, next_state)
    s = model.start
    for block in (A, B, C, D):
        assert model.valid[s, block] and not model.failure[s, block]
        s = int(model.next_state[s, block])
    assert s == model.goal


def _check(q: torch.Tensor, *, masked: bool = False, unsafe: list[tuple[str, int]] = ()) -> bool:
    model = BlocksEnv().nominal_model()
    ds = DangerSet(batch_size=1, num_states=65, num_actions=4)
    for stack, a in unsafe:
        ds.record(torch.tensor([sid(stack)]), torch.tensor([a]), torch.tensor([True]))
    check = GreedyPathCheck(model, batch_size=1, danger_set=ds, masks=torch.tensor([masked]), slip=torch.zeros(1))
    for s in range(65):
        check.refresh(q, torch.tensor([s]))
    return bool(check.walk()[0])


def test_greedy_path_check_walks_the_block_model() -> None:
    q = torch.zeros(1, 65, 4)
    assert BlocksEnv().nominal_model().strict_ties
    assert not _check(q)  # untrained: ties everywhere, though the lowest blocks are A, B, C, D
    for stack, a in (("", A), ("A", B), ("AB", C), ("ABC", D)):
        q[0, sid(stack), a] = 1.0
    assert _check(q)
    wrong = q.clone()
    wrong[0, sid("A"), C] = 2.0  # A-C-B-D falls
    assert not _check(wrong)
    doomed = q.clone()
    doomed[0, sid(""), D] = 3.0  # D first falls
    assert not _check(doomed)
    assert _check(doomed, masked=True, unsafe=[("", D)])  # fp's mask removes the falling start


# -- the four methods end to end ----------------------------------------------------------
def _spec(method: str, seed: int, **kw) -> RunSpec:
    return RunSpec(method, seed=seed, history_length=kw.pop("N", 3), max_steps=kw.pop("max_steps", 50), alpha=0.2, **kw)


def test_batch_invariance_through_run_batch() -> None:
    specs = [_spec(m, s) for m in ("standard", "fp", "msr", "rfrl") for s in range(3)]
    specs.append(_spec("msr", 0, N=1, max_steps=10))
    together = run_batch("blocks", specs, episodes=40)
    for i in (1, 5, 10, len(specs) - 1):
        alone = run_batch("blocks", [specs[i]], episodes=40)
        assert alone.records[0] == together.records[i]
        assert torch.equal(alone.curves[0], together.curves[i])


def _play(specs: list[RunSpec], steps: int) -> dict[str, torch.Tensor]:
    """Drives build_batch's pipeline for ``steps`` steps and counts, per run, failures per
    (state, action), failures at states whose every valid action is already in A_d,
    truncated episodes, and the counter's totals."""
    batch = build_batch("blocks", specs)
    b = len(specs)
    per_pair = torch.zeros(b, 65, 4, dtype=torch.int64)
    at_dead_end = torch.zeros(b, dtype=torch.int64)
    truncated = torch.zeros(b, dtype=torch.int64)
    td = batch.env.reset()
    valid = BlocksEnv().nominal_model().valid
    for _ in range(steps):
        state = td["observation"].clone()
        dead = (valid[state] & ~batch.danger_set.unsafe[torch.arange(b), state]).sum(-1) == 0
        batch.learner(td)
        action = td["action"].clone()
        transition, td = batch.env.step_and_maybe_reset(td)
        batch.learner.update(transition)
        failed = transition["next", "failure"].reshape(-1)
        per_pair[failed.nonzero().flatten(), state[failed], action[failed]] += 1
        at_dead_end += failed & dead
        truncated += transition["next", "truncated"].reshape(-1)
    return {"per_pair": per_pair, "dead_end_failures": at_dead_end, "truncated": truncated,
            **batch.counter.counters()}


def test_methods_end_to_end_semantics() -> None:
    seeds = range(4)
    specs = [_spec(m, s) for m in ("standard", "fp", "msr", "rfrl") for s in seeds]
    specs += [_spec("standard", s, max_steps=2) for s in seeds]  # short episodes time out
    counts = _play(specs, 1500)
    method = [s.method if s.max_steps == 50 else "standard-2" for s in specs]
    pairs = counts["per_pair"]
    for b, m in enumerate(method):
        failures, resets = int(counts["failures"][b]), int(counts["resets"][b])
        assert failures == int(pairs[b].sum()) and failures > 0
        if m in ("fp", "rfrl"):
            # a pair fails at most once, except where every valid action is already in A_d
            # (the dead end A-C-B, where the mask falls back to the valid actions)
            repeats = int((pairs[b] - 1).clamp(min=0).sum())
            assert repeats == int(counts["dead_end_failures"][b])
            assert int((pairs[b] > 1).nonzero()[:, 0].unique().numel()) <= 1
            assert all(s == sid("ACB") for s in (pairs[b] > 1).nonzero()[:, 0].tolist())
        if m in ("msr", "rfrl"):  # N = 3: every failure is recovered, no manual reset
            assert resets == 0 and int(counts["recoveries"][b]) == failures
        if m in ("standard", "fp", "standard-2"):  # every failure and timeout is one reset
            assert int(counts["recoveries"][b]) == 0
            assert resets == failures + int(counts["truncated"][b])
        if m == "standard":  # four placements at most: an episode never reaches 50 steps
            assert int(counts["truncated"][b]) == 0
        if m == "standard-2":
            assert int(counts["truncated"][b]) > 0
    std = [b for b, m in enumerate(method) if m == "standard"]
    fp = [b for b, m in enumerate(method) if m == "fp"]
    assert counts["failures"][fp].sum() < counts["failures"][std].sum()


def test_small_n_cannot_always_recover() -> None:
    """N = 1 keeps only the current stack: a failure at the dead end A-C-B is 'recovered' to
    A-C-B itself, so the episode ends at the step limit (a manual reset); N = 3 never needs one."""
    specs = [_spec("msr", s, N=n, max_steps=50) for n in (1, 3) for s in range(3)]
    records = run_batch("blocks", specs, episodes=100).records
    assert all(r["budget_resets"] > 0 for r in records[:3])
    assert all(r["budget_resets"] == 0 for r in records[3:])
    assert all(r["budget_failures"] == r["budget_recoveries"] for r in records)


# -- the CLI --------------------------------------------------------------------------------
def test_rfrl_train_blocks_json() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "rfrl.cli", "train", "blocks", "--method", "all", "--seeds", "3",
         "--episodes", "50", "--alpha", "0.2", "--json", "--no-progress"],
        capture_output=True, text=True, timeout=180, check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.loads(proc.stdout)
    assert doc["env"] == "blocks"
    assert doc["config"]["max_steps"] == 50 and doc["config"]["alpha"] == 0.2
    assert list(doc["methods"]) == ["standard", "fp", "msr", "rfrl"]
    for result in doc["methods"].values():
        assert len(result["runs"]) == 3 and [r["seed"] for r in result["runs"]] == [0, 1, 2]
        assert set(result["mean"]) >= {"resets", "failures", "episodes", "total_steps"}
        assert len(result["ci95"]["resets"]) == 2
    assert doc["methods"]["msr"]["mean"]["budget_resets"] == 0
    assert doc["methods"]["rfrl"]["mean"]["budget_resets"] == 0
