"""Batched experiments: many runs (methods, seeds, N, step limits, ...) in one vectorised env."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import torch
from torchrl.envs import Compose, TransformedEnv

from rfrl.danger_set import DangerSet
from rfrl.keyed_danger_set import KeyedDangerSet
from rfrl.learners.dqn_presets import expand_preset
from rfrl.methods import get_method
from rfrl.registry import LEARNER_GROUP, load, make_env
from rfrl.training.convergence import GreedyPathCheck
from rfrl.training.loop import TrainResult, train
from rfrl.transforms import FailurePrevention, MultiStateRecovery, ResetCounter
from rfrl.transforms.feature_maps import make_features
from rfrl.transforms.observation_features import ObservationFeatures

__all__ = ["Batch", "RunSpec", "build_batch", "run_batch"]


@dataclass(frozen=True)
class RunSpec:
    """One run: a method, a seed and its hyper-parameters.

    Attributes:
        method: ``standard``, ``fp``, ``msr`` or ``rfrl``.
        seed: the run's seed (its numbers depend on nothing else).
        history_length: ``N``, states kept for recovery (used by msr and rfrl; >= 0).
        max_steps: step budget of an episode (>= 1).
        epsilon: exploration rate ε.
        alpha: learning rate α.
        gamma: discount γ.
        slip: slip probability of the env's dynamics.
    """

    method: str
    seed: int = 0
    history_length: int = 3
    max_steps: int = 200
    epsilon: float = 0.1
    alpha: float = 0.5
    gamma: float = 0.9
    slip: float = 0.0

    def __post_init__(self) -> None:
        get_method(self.method)
        for name in ("seed", "history_length", "max_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise TypeError(f"{name} must be an integer, got {value!r}")
        if self.history_length < 0:
            raise ValueError(f"history length N must be >= 0, got {self.history_length}")
        if self.max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {self.max_steps}")
        for name in ("epsilon", "slip"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {value}")
        if not 0.0 < self.alpha <= 1.0:
            raise ValueError(f"alpha must lie in (0, 1], got {self.alpha}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must lie in [0, 1], got {self.gamma}")

    def config(self) -> dict[str, Any]:
        """The spec as a plain dict."""
        return asdict(self)


def _column(specs: Sequence[RunSpec], name: str, dtype: torch.dtype) -> torch.Tensor:
    return torch.tensor([getattr(s, name) for s in specs], dtype=dtype)


@dataclass
class Batch:
    """One batched pipeline: the transformed env and what drives and measures it.

    Attributes:
        env: the :class:`~torchrl.envs.TransformedEnv` (MSR, FP, ResetCounter over the base env).
        learner: the batched learner (:class:`~rfrl.learners.TabularQ`, :class:`~rfrl.learners.DQN`, ...).
        counter: the env's :class:`~rfrl.transforms.ResetCounter`.
        convergence: the batch's :class:`~rfrl.training.GreedyPathCheck`.
        danger_set: the shared :class:`~rfrl.DangerSet`.
    """

    env: TransformedEnv
    learner: Any
    counter: ResetCounter
    convergence: GreedyPathCheck | None
    danger_set: DangerSet | KeyedDangerSet


def _default_features(base: Any, danger_key: str) -> str:
    if danger_key != "observation":
        return "poses"
    if hasattr(base, "layout"):
        return "one-hot"
    return "stack-order" if getattr(base, "num_states", None) == 65 else "one-hot"


def _state_table(base: Any, key: str) -> torch.Tensor | None:
    """``[S, ...]``: what the env shows under ``key`` in each symbolic state, when the learner
    reads a continuous observation and the env offers ``state_observations()`` (the JACO
    env's poses in fast mode); ``None`` otherwise (no convergence check then)."""
    if key == "observation" or not hasattr(base, "state_observations") or not hasattr(base, "nominal_model"):
        return None
    try:
        table = base.state_observations()
    except NotImplementedError:
        return None
    return table.get(key)


def _approximate_learner(
    learner_cls: Any, base: Any, specs: Sequence[RunSpec], seeds: torch.Tensor, options: dict[str, Any],
) -> tuple[Any, list[Any], DangerSet | KeyedDangerSet, str]:
    """The pieces a function-approximating learner (``needs_features``) adds: features, a
    keyed DangerSet, and the learner built with its options."""
    b = len(specs)
    options = expand_preset(options)
    danger_key = options.pop("danger_key", "observation")
    resolution = options.pop("resolution", None)
    features = make_features(options.pop("features", _default_features(base, danger_key)), base, observation_key=danger_key)
    num_states = getattr(base, "num_states", None) if danger_key == "observation" else None
    danger = KeyedDangerSet(batch_size=b, num_actions=base.num_actions, resolution=resolution, num_states=num_states)
    table = _state_table(base, danger_key)
    if table is not None:  # continuous observations of a finite symbolic state: a dense view for the check
        danger.bind_states(table)
        options.setdefault("state_features", features(table))
    agent = learner_cls(
        batch_size=b, num_actions=base.num_actions, feature_map=features, seeds=seeds,
        epsilon=_column(specs, "epsilon", torch.float32), gamma=_column(specs, "gamma", torch.float32),
        observation_key=danger_key, **options,
    )
    return agent, [ObservationFeatures(features, in_key=danger_key)], danger, danger_key


def build_batch(
    env_name: str, specs: Sequence[RunSpec], *, learner: str = "tabular-q", learner_options: dict[str, Any] | None = None,
    predictor: Any = None,
) -> Batch:
    """Assembles one pipeline for every spec at once.

    ``predictor`` is an optional unsafe-action predictor (a perception plugin, e.g.
    :func:`rfrl.perception.known_maze.predictor_for`) that FailurePrevention adds to ``A_d``
    as prior knowledge (tabular learners).

    All four methods share one code path: a :class:`~rfrl.transforms.MultiStateRecovery`
    (``N`` per run, 0 for the methods that do not recover), a
    :class:`~rfrl.transforms.FailurePrevention` (masking per run, only for fp and rfrl) and a
    :class:`~rfrl.transforms.ResetCounter`, over one shared :class:`~rfrl.DangerSet`.

    A learner class with ``needs_features = True`` (``learner="dqn"``) gets, in addition, an
    :class:`~rfrl.transforms.ObservationFeatures` last in the stack and a sparse
    :class:`~rfrl.keyed_danger_set.KeyedDangerSet` instead of the dense table. Its
    ``learner_options`` are the learner's keyword arguments plus ``features`` (a name of
    :data:`~rfrl.transforms.feature_maps.FEATURES`; default one-hot for mazes, stack-order
    for block stacking, poses for a continuous ``danger_key``), ``danger_key`` (the
    observation the DangerSet keys on, default ``"observation"``), ``resolution`` (the grid
    side for a continuous key) and ``preset`` (a name of
    :data:`~rfrl.learners.dqn_presets.PRESETS`, e.g. ``"maze"``, whose options the others
    override). The specs' ``alpha`` is the tabular learning rate: it does not
    apply to such a learner (its rate is the ``lr`` option).
    """
    if not specs:
        raise ValueError("a batch needs at least one RunSpec")
    b = len(specs)
    methods = [get_method(s.method) for s in specs]
    masks = torch.tensor([m.masks for m in methods])
    history = torch.tensor([s.history_length if m.recovers else 0 for s, m in zip(specs, methods)])
    seeds = _column(specs, "seed", torch.int64)
    slip = _column(specs, "slip", torch.float32)
    kwargs: dict[str, Any] = {"batch_size": b}
    if (slip > 0).any():
        kwargs["slip"] = slip
    base = make_env(env_name, **kwargs)
    base.set_seeds(seeds)
    learner_cls = load(LEARNER_GROUP, learner)  # built-ins come through the plugin door too
    counter = ResetCounter(max_steps=_column(specs, "max_steps", torch.int64), batch_size=b)
    if getattr(learner_cls, "needs_features", False):
        if predictor is not None:
            raise ValueError(f"a predictor of unsafe actions applies to tabular learners, not to {learner!r}")
        agent, extra, danger, key = _approximate_learner(
            learner_cls, base, specs, seeds, dict(learner_options or {})
        )
        env = TransformedEnv(
            base,
            Compose(
                MultiStateRecovery(danger, history_length=history, observation_key=key),
                FailurePrevention(danger, mask=masks, update_action_spec=False, observation_key=key),
                counter,
                *extra,
            ),
        )
        check = None
        if danger.num_states is not None and hasattr(base, "nominal_model"):
            check = GreedyPathCheck(
                base.nominal_model(), batch_size=b, danger_set=danger, masks=masks, slip=slip,  # type: ignore[arg-type]
                gamma=_column(specs, "gamma", torch.float64),
            )
        return Batch(env=env, learner=agent, counter=counter, convergence=check, danger_set=danger)
    if learner_options:
        raise ValueError(f"learner {learner!r} takes no learner_options, got {sorted(learner_options)}")
    if predictor is not None and not callable(predictor):
        raise TypeError(f"predictor must be callable, got {type(predictor).__name__}")
    danger = DangerSet(batch_size=b, num_states=base.num_states, num_actions=base.num_actions)
    env = TransformedEnv(
        base,
        Compose(
            MultiStateRecovery(danger, history_length=history),
            FailurePrevention(danger, mask=masks, predictor=predictor, update_action_spec=False),
            counter,
        ),
    )
    agent = learner_cls(
        batch_size=b,
        num_states=base.num_states,
        num_actions=base.num_actions,
        epsilon=_column(specs, "epsilon", torch.float32),
        alpha=_column(specs, "alpha", torch.float32),
        gamma=_column(specs, "gamma", torch.float32),
        seeds=seeds,
    )
    check = GreedyPathCheck(
        base.nominal_model(), batch_size=b, danger_set=danger, masks=masks, slip=slip,
        gamma=_column(specs, "gamma", torch.float64),
    )
    return Batch(env=env, learner=agent, counter=counter, convergence=check, danger_set=danger)


def run_batch(
    env_name: str,
    specs: Sequence[RunSpec],
    *,
    episodes: int,
    max_total_steps: int | None = None,
    converge_k: int = 5,
    progress: bool = False,
    description: str = "training",
    learner: str = "tabular-q",
    learner_options: dict[str, Any] | None = None,
    fused: bool | None = None,
) -> TrainResult:
    """Trains every spec at once, batched in one env (:func:`build_batch`), with the learner
    plugin ``learner`` (tabular Q-learning by default, ``"dqn"`` for deep Q-learning, with
    ``learner_options``) and the one training loop (:func:`~rfrl.training.train`); a run's
    budget is ``episodes`` episodes, or ``max_total_steps`` steps if that comes first.

    ``fused``: ``None`` (default) trains a maze with tabular Q-learning through the compiled
    fast path (:func:`~rfrl.training.fused.train_fused`, the same numbers bit for bit, several
    times faster) and everything else through the transform pipeline; ``False`` always uses
    the pipeline; ``True`` requires the fast path (an error names why it does not apply).
    """
    batch = build_batch(env_name, specs, learner=learner, learner_options=learner_options)
    if fused is not False:
        from rfrl.training.fused import fused_unsupported_reason, train_fused

        reason = fused_unsupported_reason(batch.env, batch.learner, batch.convergence)
        if reason is None:
            return train_fused(
                batch.env, batch.learner, counter=batch.counter, convergence=batch.convergence,
                episodes=episodes, max_total_steps=max_total_steps, converge_k=converge_k,
                progress=progress, description=description,
            )
        if fused:
            raise ValueError(f"the fused fast path does not apply: {reason}")
    return train(
        batch.env,
        batch.learner,
        counter=batch.counter,
        convergence=batch.convergence,
        episodes=episodes,
        max_total_steps=max_total_steps,
        converge_k=converge_k,
        progress=progress,
        description=description,
    )
