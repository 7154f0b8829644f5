"""A fused, compiled fast path of the training loop: the maze with tabular Q-learning.

:func:`~rfrl.training.train` drives a batch through TorchRL's ``step_and_maybe_reset`` and the transform
stack, which costs a few hundred microseconds of TensorDict plumbing per batched step. For the
case that needs raw speed (``MazeEnv`` + ``MultiStateRecovery`` + ``FailurePrevention`` +
``ResetCounter`` + ``TabularQ`` + ``GreedyPathCheck``, as :func:`~rfrl.experiment.build_batch`
assembles it) :func:`train_fused` runs the same components with one compiled loop over steps
instead: it calls the very kernels the env, transforms, learner and check call, on the same
objects' own numpy buffers, in the pipeline's order and with its random draws, so the result is
bit-for-bit :func:`~rfrl.training.train`'s (``tests/training/test_fused.py`` checks it), and the components are
left in the state the pipeline would leave them in.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numba
import numpy as np
import torch
from torchrl.envs import Compose, EnvBase, TransformedEnv
from tqdm.auto import tqdm

from rfrl.danger_set import DangerSet, _record
from rfrl.envs.maze import MazeEnv, _maze_reset, _maze_step
from rfrl.learners.tabular_q import TabularQ, _act, _update
from rfrl.recovery_target import recover_in_place
from rfrl.state_history import KEY, VALID, _advance, _write
from rfrl.training.convergence import GreedyPathCheck, _refresh, _walk
from rfrl.training.loop import CURVE_FIELDS, TrainResult, _check_budget, _end_episodes, _records
from rfrl.transforms import FailurePrevention, MultiStateRecovery, ResetCounter
from rfrl.transforms.failure_prevention import _narrow
from rfrl.transforms.reset_counter import _count

if TYPE_CHECKING:
    from rfrl.experiment import RunSpec

__all__ = ["fused_unsupported_reason", "run_fused", "supports_fused", "train_fused"]

_KERNEL_MODULES = (
    "envs/maze.py", "danger_set.py", "state_history.py", "recovery_target.py", "row_random.py",
    "transforms/failure_prevention.py", "transforms/reset_counter.py", "learners/tabular_q.py",
    "training/convergence.py", "training/loop.py",
)


def _kernel_fingerprint() -> int:
    """A hash of the files whose kernels the fused loop compiles in. numba's cache tracks only
    the caching function's own file; this number, a closure cell of the loop, is part of the
    cache key, so editing any of those files recompiles the loop instead of reusing stale code."""
    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for name in _KERNEL_MODULES:
        digest.update((root / name).read_bytes())
    return int.from_bytes(digest.digest()[:7], "little")


def _make_loop(fingerprint: int) -> Any:
    @numba.njit(cache=True)
    def fused_steps(carrier, learner, env, history, prevention, counter, check, book, lo, hi, limit,
                    stop_when_closed):  # pragma: no cover - compiled
        """Up to ``limit`` steps of train() for the runs ``lo:hi`` (views of every per-run
        buffer); returns (steps taken, whether every budget of those runs is closed). With
        ``stop_when_closed`` false it takes exactly ``limit`` steps."""
        obs, mask = carrier[0][lo:hi], carrier[1][lo:hi]
        q, epsilon, alpha, gamma = learner[0][lo:hi], learner[1][lo:hi], learner[2][lo:hi], learner[3][lo:hi]
        explore_seeds, explore_draws = learner[4][lo:hi], learner[5][lo:hi]
        position, slip, slip_seeds, slip_draws = env[0][lo:hi], env[1][lo:hi], env[2][lo:hi], env[3][lo:hi]
        target, blocked, goal, perpendicular, start, obstacles = env[4:]
        unsafe, recovering, enabled = history[0][lo:hi], history[1], history[2][lo:hi]
        cursor, length, capacity, ring = history[3][lo:hi], history[4][lo:hi], history[5][lo:hi], history[6][lo:hi]
        store_position, store_key = history[7][:, lo:hi], history[8][:, lo:hi]
        keys, store_valid = history[9][:, lo:hi], history[10][:, lo:hi]
        fp_masks = prevention[0][lo:hi]
        episode_steps, max_steps, counters = counter[0][lo:hi], counter[1][lo:hi], counter[2][:, lo:hi]
        (valid_model, check_masks, strict, greedy, dirty, success, next_state, failure_model,
         check_start, check_goal, moves, check_slip, check_gamma, outcomes, outcome_failure, outcome_reward,
         threshold) = check
        check_masks, greedy, dirty, success = check_masks[lo:hi], greedy[lo:hi], dirty[lo:hi], success[lo:hi]
        moves, check_slip, check_gamma, threshold = moves[lo:hi], check_slip[lo:hi], check_gamma[lo:hi], threshold[lo:hi]
        curves, streak, converged_at, recorded, converge_k, step_budget = book
        curves, streak, converged_at, recorded = curves[lo:hi], streak[lo:hi], converged_at[lo:hi], recorded[lo:hi]
        b_size, num_actions = mask.shape
        if fingerprint < 0:  # never: keeps the fingerprint a closure cell (part of the cache key)
            return 0, False
        # the step's tensors, allocated once
        action = np.empty(b_size, np.int64)
        next_obs = np.empty(b_size, np.int64)
        reward = np.empty(b_size, np.float32)
        failure = np.empty(b_size, np.bool_)
        terminated = np.empty(b_size, np.bool_)
        done = np.empty(b_size, np.bool_)
        truncated = np.empty(b_size, np.bool_)
        valid = np.ones((b_size, num_actions), np.bool_)  # the maze's own action_mask
        next_mask = np.empty((b_size, num_actions), np.bool_)
        dead_end = np.empty(b_size, np.bool_)
        keep = np.empty(b_size, np.bool_)
        slots = np.empty(b_size, np.int64)
        recover = np.zeros(b_size, np.bool_)
        recover_slot = np.zeros(b_size, np.int64)
        recover_k = np.zeros(b_size, np.int64)
        restore_to = np.empty(b_size, np.int64)
        restored = np.empty(b_size, np.int64)
        reset_obs = np.empty(b_size, np.int64)
        reset_mask = np.empty((b_size, num_actions), np.bool_)
        step_count = np.empty(b_size, np.int64)
        terminal = np.empty(b_size, np.bool_)
        delta = np.empty(b_size, np.float32)
        next_obs_col = next_obs.reshape((b_size, 1))
        reset_obs_col = reset_obs.reshape((b_size, 1))
        steps = 0
        while steps < limit:
            # TabularQ.forward: one ε-greedy draw per run
            _act(q, obs, mask, epsilon, explore_seeds, explore_draws, action)
            # MazeEnv._step
            _maze_step(position, action, slip, slip_seeds, slip_draws, target, blocked, goal,
                       perpendicular, next_obs, reward, failure, terminated)
            # MultiStateRecovery._step (FailurePrevention records the same pairs: idempotent)
            _record(unsafe, obs, action, failure)
            if recovering:
                for b in range(b_size):
                    keep[b] = not failure[b]
                _advance(cursor, length, capacity, keep, slots)
                _write(store_position, next_obs_col, slots)
                _write(store_key, next_obs_col, slots)
                _write(store_valid, valid, slots)
                recover_in_place(unsafe, failure, enabled, cursor, length, ring, keys, store_valid, recover, recover_slot, recover_k)
                any_recover = False
                for b in range(b_size):
                    if recover[b]:  # history.gather(slot): the state to restore
                        restore_to[b] = store_position[recover_slot[b], b, 0]
                        any_recover = True
                if any_recover:  # restore the env, rewrite the step's output rows
                    _maze_reset(position, recover, restore_to, True, start, obstacles, restored)
                    for b in range(b_size):
                        if recover[b]:
                            next_obs[b] = restored[b]
                            terminated[b] = False
            # FailurePrevention._step: the next state's mask
            _narrow(unsafe, next_obs, valid, fp_masks, next_mask, dead_end)
            # ResetCounter._step
            for b in range(b_size):
                done[b] = terminated[b]
                truncated[b] = False
            _count(failure, recover, recover_k, terminated, done, truncated, episode_steps,
                   max_steps, counters, step_count)
            any_done = False
            for b in range(b_size):
                any_done = any_done or done[b]
                terminal[b] = terminated[b] or failure[b]  # for learning: a failure is terminal
            # step_and_maybe_reset: reset the done rows (MazeEnv, MSR, FP, ResetCounter _reset)
            if any_done:
                _maze_reset(position, done, position, False, start, obstacles, reset_obs)
                for b in range(b_size):
                    if done[b]:
                        length[b] = 0  # MultiStateRecovery: history.clear
                        cursor[b] = 0
                        episode_steps[b] = 0  # ResetCounter
                if recovering:  # MultiStateRecovery: push the new state
                    _advance(cursor, length, capacity, done, slots)
                    _write(store_position, reset_obs_col, slots)
                    _write(store_key, reset_obs_col, slots)
                    _write(store_valid, valid, slots)
                _narrow(unsafe, reset_obs, valid, fp_masks, reset_mask, dead_end)
            # TabularQ.update
            _update(q, obs, action, reward, terminal, next_obs, next_mask, alpha, gamma, delta)
            # GreedyPathCheck.refresh at the visited state
            _refresh(q, obs, valid_model, unsafe, check_masks, check_goal, strict, greedy, dirty)
            steps += 1
            # the next step's input: the reset rows' new state, the others' next state
            for b in range(b_size):
                if done[b]:
                    obs[b] = reset_obs[b]
                    for a in range(num_actions):
                        mask[b, a] = reset_mask[b, a]
                else:
                    obs[b] = next_obs[b]
                    for a in range(num_actions):
                        mask[b, a] = next_mask[b, a]
            if any_done:
                _walk(greedy, done, dirty, success, next_state, failure_model, check_start, check_goal,
                      moves, check_slip, check_gamma, valid_model, outcomes, outcome_failure,
                      outcome_reward, threshold)
                _end_episodes(done, success, counters, curves, streak, converged_at, converge_k,
                              recorded, step_budget)
                closed = True
                for b in range(b_size):
                    if recorded[b] >= 0:
                        closed = False
                        break
                if closed and stop_when_closed:
                    return steps, True
        return steps, False

    return fused_steps

_LOOP: Any = None
#: runs stepped together (their Q-tables, ~2 KB each on the 11x11 maze, stay in cache)
_BLOCK = 256
#: run-steps between returns to Python (the progress bar)
_CHUNK_ROW_STEPS = 1_000_000


def _loop() -> Any:
    global _LOOP
    if _LOOP is None:
        _LOOP = _make_loop(_kernel_fingerprint())
    return _LOOP


def _transforms(env: TransformedEnv) -> list[Any]:
    t = env.transform
    return list(t) if isinstance(t, Compose) else [t]


def fused_unsupported_reason(env: EnvBase, learner: Any, convergence: Any = None, counter: Any = None) -> str | None:
    """Why :func:`train_fused` cannot run ``env`` with ``learner`` (``None`` when it can).

    It runs exactly what :func:`~rfrl.experiment.build_batch` assembles for a maze and
    ``tabular-q``: a :class:`~rfrl.envs.MazeEnv` (any layout, any slips) under
    ``Compose(MultiStateRecovery, FailurePrevention, ResetCounter)`` with their default keys,
    one dense :class:`~rfrl.DangerSet`, no unsafe-action predictor, a
    :class:`~rfrl.learners.TabularQ` and a :class:`~rfrl.training.GreedyPathCheck`.
    """
    if not isinstance(env, TransformedEnv):
        return f"the env is a {type(env).__name__}, not a TransformedEnv"
    base = env.base_env
    if type(base) is not MazeEnv:
        return f"the base env is a {type(base).__name__}; the fused loop runs MazeEnv only"
    stack = _transforms(env)
    kinds = [type(t).__name__ for t in stack]
    if kinds != ["MultiStateRecovery", "FailurePrevention", "ResetCounter"] or not all(
        type(t) is k for t, k in zip(stack, (MultiStateRecovery, FailurePrevention, ResetCounter))
    ):
        return f"the transforms are {kinds}, not [MultiStateRecovery, FailurePrevention, ResetCounter]"
    msr, fp, rc = stack
    default = {"observation_key": "observation", "action_key": "action", "mask_key": "action_mask", "failure_key": "failure"}
    for part in (msr, fp):
        for name, value in default.items():
            if getattr(part, name) != value:
                return f"{type(part).__name__} uses {name}={getattr(part, name)!r}, not {value!r}"
    if rc.failure_key != "failure":
        return f"ResetCounter uses failure_key={rc.failure_key!r}"
    if type(msr.danger_set) is not DangerSet or fp.danger_set is not msr.danger_set:
        return "the transforms must share one dense DangerSet"
    if fp.predictor is not None:
        return "FailurePrevention has an unsafe-action predictor"
    if fp.update_action_spec:
        return "FailurePrevention keeps the action spec's mask in sync (update_action_spec=True)"
    if msr._any_enabled and msr.state_keys != ["position"]:
        return f"the env's restorable state is {msr.state_keys}, not ['position']"
    if type(learner) is not TabularQ:
        return f"the learner is a {type(learner).__name__}; the fused loop runs TabularQ only"
    for name in ("observation_key", "action_key", "mask_key", "failure_key"):
        if getattr(learner, name) != default[name]:
            return f"TabularQ uses {name}={getattr(learner, name)!r}"
    if convergence is not None and (
        type(convergence) is not GreedyPathCheck or convergence.danger_set is not msr.danger_set
    ):
        return "the convergence check is not a GreedyPathCheck on the transforms' DangerSet"
    if counter is not None and counter is not rc:
        return "counter is not the env's ResetCounter"
    (b,) = env.batch_size
    if not learner.batch_size == msr.danger_set.batch_size == b:
        return "the learner's and DangerSet's batch sizes differ from the env's"
    if convergence is not None and convergence.batch_size != b:
        return "the convergence check's batch size differs from the env's"
    return None


def supports_fused(env: EnvBase, learner: Any, convergence: GreedyPathCheck | None = None) -> bool:
    """Whether :func:`train_fused` runs this env and learner (and ``convergence``, if given)
    bit-for-bit like :func:`~rfrl.training.train`; see :func:`fused_unsupported_reason`."""
    return fused_unsupported_reason(env, learner, convergence) is None


def _history_arrays(msr: MultiStateRecovery) -> tuple:
    """The history part of the loop's arguments (placeholders when no run recovers)."""
    h = msr.history
    unsafe = msr.danger_set.unsafe_np
    if not msr._any_enabled:  # the pipeline never pushes: empty stand-ins of the same types
        b, a = h.batch_size, unsafe.shape[2]
        zeros = np.zeros(b, np.int64)
        return (unsafe, False, h.enabled.numpy(), zeros, zeros.copy(), h.capacity.numpy(), zeros.copy() + 1,
                np.zeros((1, b, 1), np.int64), np.zeros((1, b, 1), np.int64), np.zeros((1, b), np.int64),
                np.zeros((1, b, a), np.bool_))
    cursor, length, ring, keys, valid = h.arrays()
    _, _, capacity = h._counters()
    stores = h._store_views()
    if set(stores) != {"position", KEY, VALID}:
        raise RuntimeError(f"unexpected history entries {sorted(map(str, stores))}")
    return (unsafe, True, h.enabled.numpy(), cursor, length, capacity, ring, stores["position"], stores[KEY],
            keys, valid)


def train_fused(
    env: EnvBase,
    learner: TabularQ,
    *,
    counter: ResetCounter,
    convergence: GreedyPathCheck,
    episodes: int,
    converge_k: int = 5,
    max_total_steps: int | None = None,
    progress: bool = False,
    description: str = "training",
) -> TrainResult:
    """:func:`~rfrl.training.train` for a maze batch with tabular Q-learning, compiled.

    Takes the same arguments (without checkpointing) and returns the same
    :class:`~rfrl.training.TrainResult`, bit for bit: the initial walk and ``env.reset()`` go
    through the pipeline, then one numba loop calls the kernels of ``TabularQ.forward``,
    ``MazeEnv._step``, ``MultiStateRecovery._step``, ``FailurePrevention._step``,
    ``ResetCounter._step``, the ``_reset`` of the env and the three transforms for the done
    rows (what ``step_and_maybe_reset`` does), ``TabularQ.update``,
    ``GreedyPathCheck.refresh`` and, at episode ends, ``GreedyPathCheck.walk`` and the
    loop's episode bookkeeping, on the components' own buffers. The components end in the
    state :func:`~rfrl.training.train` leaves them in.

    Raises:
        ValueError: a bad budget, or a batch the fused loop does not run
            (:func:`fused_unsupported_reason` says why; use :func:`~rfrl.training.train`).
    """
    _check_budget(episodes, converge_k, max_total_steps)
    if convergence is None:
        raise ValueError("the fused loop needs a GreedyPathCheck (convergence=None runs through train())")
    reason = fused_unsupported_reason(env, learner, convergence, counter)
    if reason is not None:
        raise ValueError(f"the fused loop cannot run this batch: {reason}; use rfrl.training.train")
    assert isinstance(env, TransformedEnv)
    (b,) = env.batch_size
    base: MazeEnv = env.base_env  # type: ignore[assignment]
    msr, fp, _ = _transforms(env)
    curves = torch.zeros(b, episodes, len(CURVE_FIELDS), dtype=torch.int64)
    streak = torch.zeros(b, dtype=torch.int64)
    converged_at = torch.zeros(b, dtype=torch.int64)
    recorded = torch.zeros(b, dtype=torch.int64)  # as in train(): negative once closed
    convergence.walk()  # the walk of the untrained policy
    td = env.reset()  # through the pipeline: every component's reset, as train() does
    carrier = (td.get("observation").numpy().copy(), td.get("action_mask").contiguous().numpy().copy())
    c = convergence
    args = (
        carrier,
        (learner.q.numpy(), learner.epsilon.numpy(), learner.alpha.numpy(), learner.gamma.numpy(),
         learner.seeds.numpy(), learner.draws.numpy()),
        (base._position.numpy(), base._slip_np, base.seeds.numpy(), base.draws.numpy(), base._target_np,
         base._blocked_np, base.layout.goal, base._perpendicular_np, base.layout.start, base._obstacles_np),
        _history_arrays(msr),
        (fp.mask.numpy(),),
        (counter.episode_steps.numpy(), counter.max_steps.numpy(), counter._counters.numpy()),
        (c._valid_np, c.masks.numpy(), bool(c.model.strict_ties), c.greedy.numpy(), c.dirty.numpy(),
         c.success.numpy(), c._next_np, c._failure_np, c.model.start, c.model.goal, c._moves_np,
         c._slip_np, c._gamma_np, c._outcomes_np, c._outcome_failure_np, c._outcome_reward_np,
         c._threshold_np),
        (curves.numpy(), streak.numpy(), converged_at.numpy(), recorded.numpy(), converge_k, max_total_steps or 0),
    )
    loop = _loop()
    # Runs are independent (their own draws, buffers and bookkeeping), so the loop steps a
    # block of runs at a time, which keeps the block's Q-tables in cache. A block whose
    # budgets have all closed waits; once every block has closed at T steps (where train()
    # stops), the waiting blocks catch up to T, since their runs keep acting until then.
    blocks = [(lo, min(lo + _BLOCK, b)) for lo in range(0, b, _BLOCK)]
    done_steps = [0] * len(blocks)
    open_blocks = list(range(len(blocks)))
    chunk = max(1, _CHUNK_ROW_STEPS // min(b, _BLOCK))
    bar = tqdm(total=episodes, desc=description, disable=not progress, unit="ep", leave=False)
    shown = 0
    try:
        while open_blocks:
            for j in list(open_blocks):
                taken, closed = loop(*args, *blocks[j], chunk, True)
                done_steps[j] += taken
                if closed:
                    open_blocks.remove(j)
            low = int(torch.where(recorded < 0, episodes, recorded).min())
            if progress and low > shown and open_blocks:
                bar.update(low - shown)
                shown = low
    finally:
        bar.close()
    steps = max(done_steps)
    for j, taken in enumerate(done_steps):
        if taken < steps:
            loop(*args, *blocks[j], steps - taken, False)
    completed = recorded.abs()
    for r in (completed < episodes).nonzero().flatten().tolist():  # closed by the step budget
        curves[r, completed[r] :] = curves[r, completed[r] - 1]
    return TrainResult(
        records=_records(curves, converged_at, completed),
        curves=curves,
        env_steps=steps,
        q_values=learner.q.clone(),
        unsafe=convergence.danger_set.unsafe.clone(),
    )


def run_fused(
    env_name: str,
    specs: Sequence[RunSpec],
    *,
    episodes: int,
    max_total_steps: int | None = None,
    converge_k: int = 5,
    progress: bool = False,
    description: str = "training",
) -> TrainResult:
    """:func:`~rfrl.experiment.run_batch` for a maze with tabular Q-learning, compiled.

    Builds the batch with :func:`~rfrl.experiment.build_batch` (every check, every
    component the same) and trains it with :func:`train_fused`: the same
    :class:`~rfrl.training.TrainResult`, bit for bit, many times faster.

    Raises:
        ValueError: ``env_name`` is not a maze (see :func:`fused_unsupported_reason`).

    Example:
        >>> from rfrl.experiment import RunSpec, run_batch
        >>> specs = [RunSpec("rfrl", seed=1, max_steps=30), RunSpec("fp", seed=2, max_steps=30)]
        >>> fast = run_fused("maze-4x4", specs, episodes=20)
        >>> slow = run_batch("maze-4x4", specs, episodes=20, fused=False)
        >>> fast.records == slow.records and torch.equal(fast.q_values, slow.q_values)
        True
    """
    from rfrl.experiment import build_batch  # experiment imports the training package

    batch = build_batch(env_name, specs)
    return train_fused(
        batch.env, batch.learner, counter=batch.counter, convergence=batch.convergence,  # type: ignore[arg-type]
        episodes=episodes, max_total_steps=max_total_steps, converge_k=converge_k,
        progress=progress, description=description,
    )
