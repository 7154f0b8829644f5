"""DQN on the rfrl pipeline: plugin, batch invariance, learning semantics, both stepping paths,
failure prevention with the keyed DangerSet on block stacking."""

from __future__ import annotations

import random

import pytest
import torch
from tensordict import TensorDict

from rfrl.envs.blocks import block_tables
from rfrl.experiment import RunSpec, build_batch, run_batch
from rfrl.keyed_danger_set import KeyedDangerSet
from rfrl.learners.dqn import DQN, TERMINAL_KEY
from rfrl.registry import LEARNER_GROUP, load
from rfrl.training import train
from rfrl.transforms.feature_maps import OneHot

FAST = {"learning_starts": 20, "buffer_size": 2000, "minibatch": 8, "target_update": 25, "hidden": (8,), "train_every": 2}


def _specs(n: int, seed: int) -> list[RunSpec]:
    rng = random.Random(seed)
    return [
        RunSpec(rng.choice(["standard", "fp", "msr", "rfrl"]), seed=rng.randrange(1000), history_length=rng.choice([0, 2, 3]),
                max_steps=rng.choice([15, 30]), epsilon=rng.choice([0.1, 0.3]), gamma=rng.choice([0.9, 0.99]))
        for _ in range(n)
    ]


def test_dqn_is_a_learner_plugin() -> None:
    assert load(LEARNER_GROUP, "dqn") is DQN


def test_run_alone_equals_run_inside_a_batch() -> None:
    specs = _specs(6, 1)
    batch = run_batch("maze-4x4", specs, episodes=10, learner="dqn", learner_options=FAST)
    for k in (1, 4):
        alone = run_batch("maze-4x4", [specs[k]], episodes=10, learner="dqn", learner_options=FAST)
        assert alone.records[0] == batch.records[k]
        assert torch.equal(alone.curves[0], batch.curves[k])
    assert batch.env_steps > FAST["learning_starts"]  # it did learn


def test_networks_after_a_fixed_number_of_steps_do_not_depend_on_the_batch() -> None:
    # (a batch keeps every run acting until the last budget ends, so compare at a fixed step)
    specs = _specs(5, 3)
    nets = []
    for group in (specs, specs[2:3]):
        b = build_batch("maze-4x4", group, learner="dqn", learner_options=FAST)
        train(b.env, b.learner, counter=b.counter, convergence=b.convergence, episodes=50, stop_after=200)
        nets.append(b.learner.q)
    assert torch.equal(nets[1][0], nets[0][2])
    assert not torch.equal(nets[0][2], torch.zeros_like(nets[0][2]))


def test_failure_is_terminal_and_masks_never_empty() -> None:
    dqn = DQN(batch_size=2, num_actions=3, feature_map=OneHot(4), **FAST)
    td = TensorDict(
        observation=torch.tensor([0, 1]), action_mask=torch.ones(2, 3, dtype=torch.bool), action=torch.tensor([1, 2]),
        next=TensorDict(
            observation=torch.tensor([2, 3]), action_mask=torch.tensor([[False] * 3, [True, False, False]]),
            reward=torch.tensor([[-5.0], [0.0]]), done=torch.tensor([[False], [False]]),
            terminated=torch.tensor([[False], [False]]), failure=torch.tensor([[True], [False]]), batch_size=[2],
        ),
        batch_size=[2],
    )
    stored = dqn._stored(td)
    assert stored["next", TERMINAL_KEY].flatten().tolist() == [True, False]  # recovered failure: still terminal
    assert stored["next", "action_mask"].tolist() == [[True] * 3, [True, False, False]]


def test_failure_targets_do_not_bootstrap() -> None:
    """Only failing transitions into a state whose value is large: Q(s, a) must go to r(failure)."""
    dqn = DQN(batch_size=1, num_actions=2, feature_map=OneHot(2), hidden=(), lr=0.05, learning_starts=1,
              minibatch=16, target_update=5, gamma=0.99, zero_init=False)
    with torch.no_grad():
        dqn.network.biases[0].fill_(0.0)
        dqn.network.weights[0][0, 1].fill_(50.0)  # Q(state 1, .) = 50: a bootstrap would show
    td = TensorDict(
        observation=torch.tensor([0]), action_mask=torch.ones(1, 2, dtype=torch.bool), action=torch.tensor([0]),
        next=TensorDict(
            observation=torch.tensor([1]), action_mask=torch.ones(1, 2, dtype=torch.bool), reward=torch.tensor([[-5.0]]),
            done=torch.tensor([[False]]), terminated=torch.tensor([[False]]), failure=torch.tensor([[True]]), batch_size=[1],
        ),
        batch_size=[1],
    )
    for _ in range(400):
        dqn.update(td.clone())
    assert abs(float(dqn.q[0, 0, 0]) + 5.0) < 0.1
    assert torch.isfinite(dqn.q).all()


def test_sgd_on_a_linear_one_hot_network_is_the_tabular_update() -> None:
    """optimizer="sgd", the l2 loss, a linear network without biases, one sample a minibatch (the
    newest): each step is Q(s, a) += alpha * (r + gamma * max Q(s') - Q(s, a)), alpha = 2 lr / M."""
    alpha, gamma = 0.5, 0.9
    dqn = DQN(batch_size=1, num_actions=2, feature_map=OneHot(3), hidden=(), bias=False, optimizer="sgd",
              loss_function="l2", lr=alpha / 2, minibatch=1, learning_starts=1, target_update=1, gamma=gamma)
    table = torch.zeros(3, 2, dtype=torch.float64)
    path = [(0, 1, 1, -0.02), (1, 0, 2, -0.02), (2, 1, 0, 1.0), (0, 1, 1, -0.02), (1, 1, 1, -0.02), (1, 0, 2, -0.02)]
    for s, a, s2, r in path:
        td = TensorDict(
            observation=torch.tensor([s]), action_mask=torch.ones(1, 2, dtype=torch.bool), action=torch.tensor([a]),
            next=TensorDict(
                observation=torch.tensor([s2]), action_mask=torch.ones(1, 2, dtype=torch.bool),
                reward=torch.tensor([[r]]), done=torch.tensor([[False]]), terminated=torch.tensor([[False]]),
                failure=torch.tensor([[False]]), batch_size=[1],
            ),
            batch_size=[1],
        )
        dqn.update(td)
        table[s, a] += alpha * (r + gamma * table[s2].max() - table[s, a])
        assert torch.allclose(dqn.q[0].double(), table, atol=1e-6)
    assert table.abs().sum() > 0


def test_sgd_runs_do_not_depend_on_the_batch() -> None:
    options = {**FAST, "optimizer": "sgd", "lr": 0.2, "loss_function": "l2"}
    specs = _specs(4, 5)
    batch = run_batch("maze-4x4", specs, episodes=8, learner="dqn", learner_options=options)
    alone = run_batch("maze-4x4", [specs[2]], episodes=8, learner="dqn", learner_options=options)
    assert alone.records[0] == batch.records[2]
    assert torch.equal(alone.curves[0], batch.curves[2])


class _Manual(torch.nn.Module):
    """The DQN without its collector: the loop then acts and steps by hand."""

    approximate = True

    def __init__(self, dqn: DQN) -> None:
        super().__init__()
        self.dqn = dqn

    def forward(self, td):
        return self.dqn(td)

    def update(self, td):
        return self.dqn.update(td)

    @property
    def q(self):
        return self.dqn.q


def test_collector_path_equals_acting_in_the_loop() -> None:
    specs = _specs(3, 2)
    a = build_batch("maze-4x4", specs, learner="dqn", learner_options=FAST)
    b = build_batch("maze-4x4", specs, learner="dqn", learner_options=FAST)
    via_collector = train(a.env, a.learner, counter=a.counter, convergence=a.convergence, episodes=8)
    by_hand = train(b.env, _Manual(b.learner), counter=b.counter, convergence=b.convergence, episodes=8)
    assert via_collector.records == by_hand.records
    assert torch.equal(via_collector.curves, by_hand.curves)


def test_blocks_failure_prevention_with_the_keyed_set() -> None:
    methods = ("standard", "fp", "msr", "rfrl")
    specs = [RunSpec(m, seed=s, max_steps=50) for m in methods for s in range(2)]
    batch = build_batch("blocks", specs, learner="dqn", learner_options=FAST)
    assert isinstance(batch.danger_set, KeyedDangerSet)
    result = train(batch.env, batch.learner, counter=batch.counter, convergence=batch.convergence, episodes=30)
    _, failure, _, _ = block_tables()
    pairs = int(failure.sum())
    for k, (spec, rec) in enumerate(zip(specs, result.records)):
        # (fp may fail again in the dead end A-C-B, whose one action always fails)
        assert int(result.unsafe[k].sum()) <= pairs
        if spec.method in ("msr", "rfrl"):
            assert rec["budget_recoveries"] == rec["budget_failures"]
    std = sum(r["budget_failures"] for s, r in zip(specs, result.records) if s.method == "standard")
    fp = sum(r["budget_failures"] for s, r in zip(specs, result.records) if s.method == "fp")
    assert std > fp
    assert batch.danger_set.num_rows <= len(specs) * 65
    assert not (result.unsafe & ~failure).any()  # A_d holds only true failures


def test_bad_options() -> None:
    with pytest.raises(ValueError, match="minibatch"):
        DQN(batch_size=1, num_actions=2, feature_map=OneHot(2), minibatch=0)
    with pytest.raises(ValueError, match="optimizer must be one of"):
        DQN(batch_size=1, num_actions=2, feature_map=OneHot(2), optimizer="lbfgs")
    with pytest.raises(TypeError, match="FeatureMap"):
        DQN(batch_size=1, num_actions=2, feature_map=3)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="unexpected keyword"):
        build_batch("maze-4x4", [RunSpec("rfrl")], learner="dqn", learner_options={"depth": 3})
    with pytest.raises(ValueError, match="takes no learner_options"):
        build_batch("maze-4x4", [RunSpec("rfrl")], learner_options={"lr": 0.1})


@pytest.mark.slow
def test_learns_the_4x4_maze() -> None:
    specs = [RunSpec("rfrl", seed=s, max_steps=100) for s in range(3)]
    result = run_batch("maze-4x4", specs, episodes=200, max_total_steps=6000, learner="dqn",
                       learner_options={"lr": 1e-2, "hidden": (), "bias": False, "learning_starts": 100, "target_update": 1})
    assert sum(r["converged"] for r in result.records) >= 2


@pytest.mark.slow
def test_maze_preset_reaches_the_shortest_path_with_no_manual_reset() -> None:
    """The issue's target in small: DQN-rfrl with MAZE_DQN on maze-11x11, no manual reset."""
    from rfrl.learners.dqn_presets import MAZE_DQN, MAZE_DQN_GAMMA

    specs = [RunSpec("rfrl", seed=s, max_steps=1000, gamma=MAZE_DQN_GAMMA) for s in range(3)]
    result = run_batch("maze-11x11", specs, episodes=10_000, max_total_steps=6000, learner="dqn",
                       learner_options=dict(MAZE_DQN))
    for rec in result.records:
        assert rec["converged"] and rec["resets"] == 0
        assert rec["failures"] >= 90  # it learned the maze's unsafe pairs by failing once each (104 in all)
