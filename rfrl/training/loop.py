"""The one training loop: batched runs, per-episode curves, convergence, per-run records."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numba
import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from tqdm.auto import tqdm

from rfrl.training.convergence import GreedyPathCheck
from rfrl.transforms.reset_counter import ResetCounter

__all__ = ["CURVE_FIELDS", "Learner", "LoopState", "TrainResult", "train"]

#: Cumulative per-run values recorded at the end of every episode, in this order.
CURVE_FIELDS: tuple[str, ...] = ("resets", "failures", "recoveries", "recovery_steps", "total_steps", "success")
# rows of ResetCounter's counters that the curves copy (COUNTER_NAMES order), then "success"
_FROM_COUNTERS = (0, 1, 2, 3, 6)
_EPISODES = 4


_TOTAL_STEPS = 6


@numba.njit(cache=True)
def _end_episodes(ended, success, counters, curves, streak, converged_at, k, recorded, step_budget):  # pragma: no cover
    """Records the runs' ended episodes; ``recorded[b]`` counts them, -1 marks a closed budget."""
    budget = curves.shape[1]
    for b in range(ended.shape[0]):
        if not ended[b] or recorded[b] < 0:
            continue
        n = counters[_EPISODES, b]
        for f in range(len(_FROM_COUNTERS)):
            curves[b, n - 1, f] = counters[_FROM_COUNTERS[f], b]
        curves[b, n - 1, len(_FROM_COUNTERS)] = success[b]
        streak[b] = streak[b] + 1 if success[b] else 0
        if streak[b] == k and converged_at[b] == 0:
            converged_at[b] = n - k + 1
        recorded[b] = n
        if n >= budget or (step_budget > 0 and counters[_TOTAL_STEPS, b] >= step_budget):
            recorded[b] = -n  # closed: the run's budget ends with its n-th episode


class Learner(Protocol):
    """What :func:`train` needs of a learner: act on a batch, learn from a transition."""

    def __call__(self, tensordict: TensorDictBase) -> TensorDictBase: ...

    def update(self, tensordict: TensorDictBase) -> Any: ...

    q: torch.Tensor


@dataclass
class LoopState:
    """Where :func:`train` stopped (``stop_after``): what it needs to continue exactly.

    Attributes:
        curves, streak, converged_at, recorded: the loop's per-run bookkeeping.
        steps: batched env steps taken so far.
        carrier: the next step's input tensordict (every run's current observation).
    """

    curves: torch.Tensor
    streak: torch.Tensor
    converged_at: torch.Tensor
    recorded: torch.Tensor
    steps: int
    carrier: TensorDictBase


def _refresh_all(convergence: GreedyPathCheck, q_BSA: torch.Tensor) -> None:
    """Recomputes every state's greedy action (a learner whose update moves all Q-values)."""
    b = q_BSA.shape[0]
    q = q_BSA.contiguous()
    for s in range(q.shape[1]):
        convergence.refresh(q, torch.full((b,), s, dtype=torch.int64))


@dataclass
class TrainResult:
    """What one batch of runs produced.

    Attributes:
        records: one dict per run (see :func:`train`).
        curves: ``[B, episodes, len(CURVE_FIELDS)]`` cumulative values at each episode's end.
        env_steps: batched env steps taken (each advances every run by one action).
        q_values: ``[B, S, A]`` the learners' final Q-tables (tabular learners).
        unsafe: ``[B, S, A]`` each run's final ``A_d``.
        state: set when the loop stopped early (``stop_after``): pass it as ``resume``.
    """

    records: list[dict[str, Any]]
    curves: torch.Tensor
    env_steps: int
    q_values: torch.Tensor | None = None
    unsafe: torch.Tensor | None = None
    state: LoopState | None = None


def _check_budget(episodes: int, converge_k: int, max_total_steps: int | None) -> None:
    """The budget checks every training loop makes (the pipeline's and the fused one)."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if converge_k < 1:
        raise ValueError(f"converge_k must be >= 1, got {converge_k}")
    if max_total_steps is not None and max_total_steps < 1:
        raise ValueError(f"max_total_steps must be >= 1, got {max_total_steps}")


def _records(curves: torch.Tensor, converged_at: torch.Tensor, completed: torch.Tensor) -> list[dict[str, Any]]:
    idx = {name: i for i, name in enumerate(CURVE_FIELDS)}
    out = []
    for b, (conv, episodes) in enumerate(zip(converged_at.tolist(), completed.tolist())):
        converged = conv > 0
        at = conv if converged else episodes
        row = curves[b, at - 1].tolist()
        end = curves[b, episodes - 1].tolist()
        rec: dict[str, Any] = {name: int(row[idx[name]]) for name in CURVE_FIELDS if name != "success"}
        rec["episodes"] = at
        rec["converged"] = converged
        rec["episodes_to_converge"] = conv if converged else None
        rec["steps_to_converge"] = int(row[idx["total_steps"]]) if converged else None
        for name in ("resets", "failures", "recoveries", "total_steps"):
            rec[f"budget_{name}"] = int(end[idx[name]])
        rec["budget_episodes"] = episodes
        out.append(rec)
    return out


def train(
    env: EnvBase,
    learner: Learner,
    *,
    counter: ResetCounter,
    convergence: GreedyPathCheck | None,
    episodes: int,
    converge_k: int = 5,
    max_total_steps: int | None = None,
    progress: bool = False,
    description: str = "training",
    stop_after: int | None = None,
    resume: LoopState | None = None,
) -> TrainResult:
    """Runs every run of the batch for ``episodes`` episodes and records what happened.

    One loop for every learner and method: act, ``env.step_and_maybe_reset``, learn, refresh
    the convergence check, and at each run's episode end write its cumulative counters
    (:data:`CURVE_FIELDS`) into the curves. A run converges at episode ``e`` when the greedy
    check succeeds at the end of ``K = converge_k`` consecutive episodes starting at ``e``.

    Each record holds ``resets``, ``failures``, ``recoveries``, ``recovery_steps``,
    ``total_steps`` and ``episodes`` counted up to convergence (up to the budget when the run
    did not converge), ``converged``, ``episodes_to_converge``, ``steps_to_converge``, and the
    same counts at the fixed budget as ``budget_*``.

    **Two ways to step.** A tabular learner acts in the loop (``learner(td)``, then
    ``env.step_and_maybe_reset``). A learner with a ``make_collector(env)`` method (the
    :class:`~rfrl.learners.DQN`) hands the stepping to the :class:`torchrl.collectors.Collector`
    it returns, one step of every run a batch (``frames_per_batch = B``); the loop then reads
    each transition from the collector and does everything else the same way. A learner whose
    ``approximate`` attribute is true moves every state's Q-values at each update, so the
    greedy check is refreshed from its whole ``q`` table at episode ends instead of at the one
    visited state each step.

    Args:
        env: the transformed env (batch ``[B]``), with ``counter`` in its transforms.
        learner: acts (``learner(td)``) and learns (``learner.update(td)``).

    Keyword Args:
        counter: the env's :class:`~rfrl.transforms.ResetCounter`.
        convergence: the :class:`~rfrl.training.GreedyPathCheck` of the batch (``None`` for an
            env without a model: no run converges, the budget counts still hold).
        episodes: episode budget of every run (>= 1).
        converge_k: consecutive successful episodes that define convergence (>= 1).
        max_total_steps: optional step budget of every run: a run's budget also ends with the
            episode in which its total steps reach this (its curves then stay flat).
        progress: show a progress bar (episodes of the slowest run).
        description: the progress bar's label.
        stop_after: stop after this many batched env steps in all (a checkpoint): the result
            then has ``state`` and empty ``records``.
        resume: a :class:`LoopState` to continue from (the env and learner restored to the
            same moment, see :mod:`rfrl.learners.dqn_checkpoint`).
    """
    _check_budget(episodes, converge_k, max_total_steps)
    (b,) = env.batch_size
    make_collector = getattr(learner, "make_collector", None)
    approximate = bool(getattr(learner, "approximate", False))
    collector = make_collector(env) if make_collector is not None else None  # resets the env
    if resume is None:
        curves = torch.zeros(b, episodes, len(CURVE_FIELDS), dtype=torch.int64)
        streak = torch.zeros(b, dtype=torch.int64)
        converged_at = torch.zeros(b, dtype=torch.int64)
        # episodes recorded per run; negative once the run's budget has ended (then -count)
        recorded = torch.zeros(b, dtype=torch.int64)
        if convergence is not None:
            if approximate:
                _refresh_all(convergence, learner.q)
            convergence.walk()  # the walk of the untrained policy
        td = env.reset() if collector is None else None
        steps = 0
    else:
        if resume.curves.shape != (b, episodes, len(CURVE_FIELDS)):
            raise ValueError(f"resume state has curves {tuple(resume.curves.shape)}, this call needs {(b, episodes, len(CURVE_FIELDS))}")
        curves, streak = resume.curves.clone(), resume.streak.clone()
        converged_at, recorded = resume.converged_at.clone(), resume.recorded.clone()
        steps = resume.steps
        td = resume.carrier.clone()
        if collector is not None:
            collector._carrier = td  # TorchRL has no public setter for the carrier
    batches = iter(collector) if collector is not None else None
    no_success = torch.zeros(b, dtype=torch.bool)
    bar = tqdm(total=episodes, desc=description, disable=not progress, unit="ep", leave=False)
    shown = 0
    stopped = False
    try:
        while True:
            if batches is None:
                learner(td)
                transition, td = env.step_and_maybe_reset(td)
            else:
                transition = next(batches).reshape(b)
            learner.update(transition)
            if convergence is not None and not approximate:
                convergence.refresh(learner.q, transition.get("observation"))
            steps += 1
            ended = transition.get(("next", "done")).reshape(-1)
            if ended.any():
                if convergence is None:
                    success = no_success
                else:
                    if approximate:
                        _refresh_all(convergence, learner.q)
                    success = convergence.walk(ended)
                _end_episodes(
                    ended.numpy(), success.numpy(), counter._counters.numpy(), curves.numpy(),
                    streak.numpy(), converged_at.numpy(), converge_k, recorded.numpy(),
                    max_total_steps or 0,
                )
                closed = recorded < 0
                if bool(closed.all()):
                    break
                low = int(torch.where(closed, episodes, recorded).min())
                if progress and low > shown:
                    bar.update(low - shown)
                    shown = low
            if stop_after is not None and steps >= stop_after:
                stopped = True
                break
    finally:
        bar.close()
    if stopped:
        carrier = (td if collector is None else collector._carrier).clone()
        state = LoopState(curves.clone(), streak.clone(), converged_at.clone(), recorded.clone(), steps, carrier)
        return TrainResult(records=[], curves=curves, env_steps=steps, state=state)
    completed = recorded.abs()  # runs keep acting after their budget ended: those episodes don't count
    for r in (completed < episodes).nonzero().flatten().tolist():  # closed by the step budget
        curves[r, completed[r] :] = curves[r, completed[r] - 1]
    try:
        q_values = learner.q.clone()
    except ValueError:  # a learner of continuous observations has no Q-table
        q_values = None
    unsafe = None
    if convergence is not None:
        unsafe = convergence.danger_set.unsafe.clone()
    return TrainResult(
        records=_records(curves, converged_at, completed),
        curves=curves,
        env_steps=steps,
        q_values=q_values,
        unsafe=unsafe,
    )
