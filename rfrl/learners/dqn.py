"""DQN for a batch of independent runs, from TorchRL parts, on the same pipeline as TabularQ."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from tensordict.utils import NestedKey
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import Categorical, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import EnvBase
from torchrl.modules import QValueActor
from torchrl.objectives import DQNLoss, HardUpdate, SoftUpdate, ValueEstimators

from rfrl.learners.batched_mlp import BatchedMLP
from rfrl.learners.row_egreedy import RowEGreedy
from rfrl.learners.run_sampler import RunSampler
from rfrl.transforms.feature_maps import FeatureMap
from rfrl.transforms.observation_features import ObservationFeatures

__all__ = ["DQN", "TERMINAL_KEY"]

#: The stored ``("next", TERMINAL_KEY)`` flag the loss reads as "terminated": ``terminated |
#: failure`` (a failure is terminal for learning even when recovery lets the episode go on).
TERMINAL_KEY = "td_terminal"

#: The optimisers a DQN can use; both update elementwise (``foreach``), so a run's slice of the
#: stacked weights moves as it would alone.
_OPTIMIZERS: dict[str, type[torch.optim.Optimizer]] = {"adam": torch.optim.Adam, "sgd": torch.optim.SGD}


def _rows(value: float | torch.Tensor, b: int, name: str, low: float, high: float) -> torch.Tensor:
    t = torch.as_tensor(value, dtype=torch.float32)
    if t.dim() > 1 or (t.dim() == 1 and t.numel() != b):
        raise ValueError(f"{name} must be a float or a [{b}] tensor, got shape {tuple(t.shape)}")
    t = t.expand(b).clone()
    if torch.isnan(t).any() or ((t < low) | (t > high)).any():
        raise ValueError(f"{name} must lie in [{low}, {high}], got {t.tolist()}")
    return t


class DQN(nn.Module):
    """Deep Q-learning, one independent network per run, built from TorchRL's DQN parts.

    The pieces: a :class:`~torchrl.modules.QValueActor` over a
    :class:`~rfrl.learners.batched_mlp.BatchedMLP` (``B`` networks evaluated as one batched
    product) that masks the argmax with the ``action_mask``; a
    :class:`~rfrl.learners.row_egreedy.RowEGreedy` (TorchRL's ``EGreedyModule`` with the mask
    and one random stream per run) for ε-greedy exploration (Eq. 5); a
    :class:`~torchrl.objectives.DQNLoss` (TD(0) targets from a delayed target network,
    optionally double DQN) kept up to date by :class:`~torchrl.objectives.HardUpdate` or
    :class:`~torchrl.objectives.SoftUpdate`; a :class:`~torchrl.data.TensorDictReplayBuffer` on
    a :class:`~torchrl.data.LazyTensorStorage` whose
    :class:`~rfrl.learners.run_sampler.RunSampler` gives each run a minibatch of its own
    transitions; and, when the training loop asks (:meth:`make_collector`), a
    :class:`torchrl.collectors.Collector` that steps the env with the exploring policy.

    **Learning semantics** are the tabular learner's: a failure is terminal (target
    ``r(failure)``, no bootstrap), also when recovery continues the episode; a timeout is not;
    the bootstrap max runs over the next state's ``action_mask``. Terminal next states get an
    all-``True`` mask before the loss (their value is multiplied by 0, but TorchRL's masked
    max of an all-``False`` row is the lowest float and would poison the target), and so does
    any all-``False`` mask (the block task's goal has no unplaced block).

    **Batch invariance.** Run ``b``'s loss is the mean over its own minibatch, and the
    optimised quantity is the sum of the runs' losses, so each network's gradient is its own
    run's; Adam (``foreach``) updates each run's slice of the stacked weights exactly as it
    would alone (gradient clipping, if set, is per run); exploration and replay draw from per-run counter-based streams; weights are
    initialised from the run's seed. Run ``k`` alone and inside any batch gives the same numbers.

    The replay buffer stores raw observations (an integer a maze cell) and computes the
    features on sampling with the same :class:`~rfrl.transforms.ObservationFeatures` the env
    uses, so memory does not grow with the feature size.

    Keyword Args:
        batch_size: number of runs ``B``.
        num_actions: number of discrete actions ``A``.
        feature_map: the observation features (the network's input is ``feature_map.size``).
        seeds: ``[B]`` run seeds (default ``0..B-1``).
        epsilon: exploration rate ε (float or ``[B]``; annealed to ``epsilon_end`` over
            ``epsilon_steps`` steps if given). Default 0.1.
        gamma: discount (float or ``[B]``). Default 0.9.
        hidden: hidden layer sizes. Default ``(64,)``.
        bias: biases in the network's layers. ``hidden=(), bias=False`` on one-hot features
            is a Q-table learned by DQN (no state's update moves another's values).
        lr: the optimiser's learning rate. Default 1e-3.
        optimizer: ``"adam"`` (default) or ``"sgd"`` (plain gradient steps). With ``"sgd"``,
            the ``"l2"`` loss and a linear network on one-hot features, a sampled transition
            moves its Q-value by ``2 * lr / minibatch`` of its TD error: tabular Q-learning's
            step with ``alpha = 2 * lr / minibatch``, replayed (Adam's steps of about ``lr``,
            whatever the error, carry on by momentum after a transition leaves the minibatch).
        buffer_size: replay capacity in steps (each step holds every run's transition).
        minibatch: transitions a run per update. Default 32.
        learning_starts: steps before the first update. Default 500.
        train_every: steps between updates. Default 1.
        target_update: updates between hard target-network copies (ignored when ``tau`` is set).
        tau: Polyak rate of a soft target update (``None``: hard updates).
        double_dqn: double DQN targets. Default ``False``.
        loss_function: ``"l2"``, ``"l1"`` or ``"smooth_l1"`` (default).
        max_grad_norm: per-run gradient-norm clip (``None``: no clipping).
        latest_in_minibatch: put each run's newest transition into its minibatch (combined
            experience replay, Zhang & Sutton 2017): a fresh failure or bump is learned at once
            instead of when the uniform draw reaches it. Default ``True``.
        zero_init: start the output layer at zero (every Q-value 0, as a fresh Q-table).
        state_features: ``[S, F]`` the features of each symbolic state, for :attr:`q` (and so
            the convergence check) when the observations are continuous (default: the
            feature map's own table, for tabular observations).
        observation_key, features_key, action_key, mask_key, failure_key: tensordict keys.

    Example:
        >>> from tensordict import TensorDict
        >>> from rfrl.transforms.feature_maps import OneHot
        >>> dqn = DQN(batch_size=2, num_actions=3, feature_map=OneHot(4), epsilon=0.0)
        >>> td = TensorDict(observation=torch.tensor([0, 1]), features=OneHot(4)(torch.tensor([0, 1])),
        ...                 action_mask=torch.tensor([[False, True, True], [True, False, False]]), batch_size=[2])
        >>> dqn(td)["action"].tolist()  # zero-initialised: the first allowed action
        [1, 0]
        >>> dqn.q.shape
        torch.Size([2, 4, 3])
    """

    #: The loop refreshes the greedy check from the whole Q-table at episode ends.
    approximate = True
    #: build_batch adds observation features and a keyed DangerSet for this learner.
    needs_features = True
    steps: torch.Tensor
    updates: torch.Tensor

    def __init__(
        self,
        *,
        batch_size: int,
        num_actions: int,
        feature_map: FeatureMap,
        seeds: torch.Tensor | None = None,
        epsilon: float | torch.Tensor = 0.1,
        epsilon_end: float | torch.Tensor | None = None,
        epsilon_steps: int = 1,
        gamma: float | torch.Tensor = 0.9,
        hidden: Sequence[int] = (64,),
        bias: bool = True,
        lr: float = 1e-3,
        optimizer: str = "adam",
        buffer_size: int = 50_000,
        minibatch: int = 32,
        learning_starts: int = 500,
        train_every: int = 1,
        target_update: int = 250,
        tau: float | None = None,
        double_dqn: bool = False,
        loss_function: str = "smooth_l1",
        max_grad_norm: float | None = None,
        latest_in_minibatch: bool = True,
        zero_init: bool = True,
        state_features: torch.Tensor | None = None,
        observation_key: NestedKey = "observation",
        features_key: NestedKey = "features",
        action_key: NestedKey = "action",
        mask_key: NestedKey = "action_mask",
        failure_key: NestedKey = "failure",
    ) -> None:
        super().__init__()
        b, a = int(batch_size), int(num_actions)
        if b < 1 or a < 1:
            raise ValueError(f"DQN needs batch_size >= 1 and num_actions >= 1, got {batch_size}, {num_actions}")
        if not isinstance(feature_map, FeatureMap):
            raise TypeError(f"feature_map must be a FeatureMap, got {type(feature_map).__name__}")
        for name, value, low in (("buffer_size", buffer_size, 1), ("minibatch", minibatch, 1),
                                 ("learning_starts", learning_starts, 0), ("train_every", train_every, 1),
                                 ("target_update", target_update, 1)):
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
        if not lr > 0:
            raise ValueError(f"lr must be > 0, got {lr}")
        if optimizer not in _OPTIMIZERS:
            raise ValueError(f"optimizer must be one of {sorted(_OPTIMIZERS)}, got {optimizer!r}")
        if tau is not None and not 0.0 < tau <= 1.0:
            raise ValueError(f"tau must lie in (0, 1], got {tau}")
        if max_grad_norm is not None and not max_grad_norm > 0:
            raise ValueError(f"max_grad_norm must be > 0, got {max_grad_norm}")
        self.batch_size, self.num_actions, self.feature_map = b, a, feature_map
        seeds = torch.arange(b) if seeds is None else torch.as_tensor(seeds, dtype=torch.int64).reshape(-1)
        if seeds.shape != (b,):
            raise ValueError(f"seeds must have shape [{b}], got {tuple(seeds.shape)}")
        self.register_buffer("seeds", seeds.clone())
        gamma_b = _rows(gamma, b, "gamma", 0.0, 1.0)
        self.register_buffer("gamma", gamma_b)
        self.observation_key, self.features_key, self.action_key = observation_key, features_key, action_key
        self.mask_key, self.failure_key = mask_key, failure_key
        self.minibatch, self.learning_starts, self.train_every = minibatch, learning_starts, train_every
        self.max_grad_norm = max_grad_norm
        self.latest_in_minibatch = bool(latest_in_minibatch)

        spec = Categorical(a, shape=(b,), dtype=torch.int64)
        self.network = BatchedMLP(feature_map.size, a, hidden, seeds=seeds, zero_last=zero_init, bias=bias)
        self.actor = QValueActor(
            TensorDictModule(self.network, in_keys=[features_key], out_keys=["action_value"]),
            in_keys=[features_key], spec=Categorical(a), action_space="categorical", action_mask_key=mask_key,
        )
        self.exploration = RowEGreedy(
            spec, _rows(epsilon, b, "epsilon", 0.0, 1.0),
            None if epsilon_end is None else _rows(epsilon_end, b, "epsilon_end", 0.0, 1.0),
            epsilon_steps, seeds=seeds, action_key=action_key, action_mask_key=mask_key,
        )
        self.policy = TensorDictSequential(self.actor, self.exploration)
        self.loss = DQNLoss(
            self.actor, loss_function=loss_function, delay_value=True, double_dqn=double_dqn,
            action_space="categorical", reduction="none",
        )
        self.loss.set_keys(terminated=TERMINAL_KEY, action=action_key)
        # per-run discounts broadcast over [B, minibatch, 1] targets
        self.loss.make_value_estimator(ValueEstimators.TD0, gamma=gamma_b.view(b, 1, 1).tolist())
        self.target_updater = (
            HardUpdate(self.loss, value_network_update_interval=target_update)
            if tau is None else SoftUpdate(self.loss, tau=tau)
        )
        # foreach: elementwise per tensor, so each run's slice updates as it would alone
        self.optimizer = _OPTIMIZERS[optimizer](self.network.parameters(), lr=lr, foreach=True)
        self.sampler = RunSampler(seeds=seeds, per_run=minibatch)
        self.buffer = TensorDictReplayBuffer(
            storage=LazyTensorStorage(buffer_size), sampler=self.sampler, batch_size=b * minibatch,
            transform=ObservationFeatures(feature_map, in_key=observation_key, out_key=features_key),
        )
        self._stored_keys = [
            observation_key, mask_key, action_key, ("next", observation_key), ("next", mask_key),
            ("next", "reward"), ("next", "done"), ("next", TERMINAL_KEY),
        ]
        self.register_buffer("steps", torch.zeros((), dtype=torch.int64))
        self.register_buffer("updates", torch.zeros((), dtype=torch.int64))
        table = feature_map.table() if feature_map.num_states is not None else None
        if state_features is not None:
            table = torch.as_tensor(state_features, dtype=torch.float32)
            if table.dim() != 2 or table.shape[1] != feature_map.size:
                raise ValueError(f"state_features must be [S, {feature_map.size}], got {tuple(table.shape)}")
        self.register_buffer("_state_features", table, persistent=False)
        self._collector: Collector | None = None

    # -- acting -------------------------------------------------------------------------
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Writes an ε-greedy ``action`` (Eq. 5) for each run (needs ``features`` and the mask)."""
        with torch.no_grad():
            return self.policy(tensordict)

    def make_collector(self, env: EnvBase) -> Collector:
        """A :class:`torchrl.collectors.Collector` that steps ``env`` with the exploring policy,
        one step of every run a batch (``frames_per_batch = B``), so the training loop sees
        every transition as it happens. Built once per env (the collector resets the env)."""
        if self._collector is None or self._collector.env is not env:
            if tuple(env.batch_size) != (self.batch_size,):
                raise ValueError(f"the env has batch size {tuple(env.batch_size)}, the learner {self.batch_size} runs")
            draws = self.exploration.draws.clone()
            self._collector = Collector(
                env, self.policy, frames_per_batch=self.batch_size, total_frames=-1, trust_policy=True,
                # the policy keeps no recurrent state: it needs no InitTracker
                auto_register_policy_transforms=False,
            )
            # the collector runs the policy once to learn its outputs: that is no step
            self.exploration.draws.copy_(draws)
        return self._collector

    @property
    def q(self) -> torch.Tensor:
        """``[B, S, A]`` every state's Q-values (tabular observations only)."""
        if self._state_features is None:
            raise ValueError("this DQN's observations are continuous and it has no state_features: it has no Q-table")
        with torch.no_grad():
            return self.network(self._state_features.unsqueeze(0).expand(self.batch_size, -1, -1))

    # -- learning -----------------------------------------------------------------------
    def _stored(self, transition: TensorDictBase) -> TensorDictBase:
        nxt = transition.get("next")
        terminal = nxt.get("terminated") | nxt.get(self.failure_key)
        mask = nxt.get(self.mask_key)
        # a terminal (or all-False) next mask would let the masked max read the lowest float
        mask = mask | (terminal | ~mask.any(-1, keepdim=True))
        out = transition.select(*self._stored_keys[:4], ("next", "reward"), ("next", "done")).clone(False)
        out.set(("next", self.mask_key), mask)
        out.set(("next", TERMINAL_KEY), terminal)
        return out

    def update(self, transition: TensorDictBase) -> torch.Tensor | None:
        """Stores the step's transition of every run and, on schedule, takes one gradient step
        per run; returns the ``[B]`` losses of that step (``None`` when none was taken)."""
        if transition.batch_size != (self.batch_size,):
            transition = transition.reshape(self.batch_size)
        stored = self._stored(transition)
        self.buffer.add(stored)
        self.steps += 1
        self.exploration.step()
        if int(self.steps) < max(self.learning_starts, 1) or int(self.steps) % self.train_every:
            return None
        return self._learn(stored if self.latest_in_minibatch else None)

    def _learn(self, latest: TensorDictBase | None) -> torch.Tensor:
        sample = self.buffer.sample().reshape(self.batch_size, self.minibatch)
        if latest is not None:  # the newest transition of each run replaces its first draw
            sample[:, 0].update_(self.buffer._transform(latest.clone()))
        loss_BM = self.loss(sample)["loss"]
        loss_B = loss_BM.mean(-1)
        self.optimizer.zero_grad(set_to_none=False)
        loss_B.sum().backward()
        if self.max_grad_norm is not None:
            self._clip()
        self.optimizer.step()
        self.target_updater.step()
        self.updates += 1
        return loss_B.detach()

    def _clip(self) -> None:
        """Clips each run's gradient norm on its own (a global norm would couple the runs)."""
        grads = [p.grad for p in self.network.parameters() if p.grad is not None]
        total = torch.stack([g.flatten(1).square().sum(1) for g in grads]).sum(0).sqrt()  # [B]
        scale = (self.max_grad_norm / (total + 1e-6)).clamp(max=1.0)
        for g in grads:
            g.mul_(scale.view(-1, *([1] * (g.dim() - 1))))

    # -- checkpoints ----------------------------------------------------------------------
    def checkpoint_state(self) -> dict[str, Any]:
        """Everything a resumed run needs: networks (online and target, in ``state_dict``),
        the optimiser, the replay buffer, the streams' counters and the step counts."""
        return {
            "module": self.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "buffer": self.buffer.state_dict(),
            "target_updater": {"counter": getattr(self.target_updater, "counter", 0)},
        }

    def load_checkpoint_state(self, state: dict[str, Any]) -> None:
        self.load_state_dict(state["module"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.buffer.load_state_dict(state["buffer"])
        if hasattr(self.target_updater, "counter"):
            self.target_updater.counter = state["target_updater"]["counter"]

    def extra_repr(self) -> str:
        return f"batch_size={self.batch_size}, num_actions={self.num_actions}, features={self.feature_map!r}"
