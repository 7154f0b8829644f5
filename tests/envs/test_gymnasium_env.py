"""GymnasiumEnv: Gymnasium envs through TorchRL's GymWrapper, restorable, with all four methods."""

from __future__ import annotations

import gymnasium as gym
import minigrid  # noqa: F401
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from rfrl.envs.gymnasium_env import GymnasiumEnv, gym_env_factory
from rfrl.experiment import RunSpec, run_batch
from rfrl.methods import METHODS
from rfrl.registry import ENV_GROUP, register, unregister


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [("FrozenLake-v1", {"failure_on_terminate": True}), ("CliffWalking-v1", {"failure_reward": -100.0}),
     ("MiniGrid-LavaGapS5-v0", {"failure_on_terminate": True})],
)
def test_check_env_specs(env_id, kwargs):
    env = GymnasiumEnv(env_id, batch_size=3, **kwargs)
    check_env_specs(env)
    assert env._supports_set_state and "gym_state" in env.state_spec


def test_restore_puts_chosen_rows_back_exactly():
    env = GymnasiumEnv("MiniGrid-LavaGapS5-v0", batch_size=2, failure_on_terminate=True)
    td = env.reset()
    for a in ([1, 1], [2, 0]):  # row 0: face south, walk to (1, 2); row 1: turn and turn back
        td["action"] = torch.tensor(a)
        td = env.step(td)["next"]
    saved = td.clone()
    for a in ([0, 1], [1, 1]):
        td["action"] = torch.tensor(a)
        td = env.step(td)["next"]
    assert not td["failure"].any()
    assert not torch.equal(td["gym_state"], saved["gym_state"])
    target = saved.select("gym_state")
    target["_reset"] = torch.tensor([[True], [False]])
    out = env.reset(target, set_state=True)
    assert torch.equal(out["gym_state"][0], saved["gym_state"][0])
    assert out["observation"][0] == saved["observation"][0]
    # the other row's copy did not move (TorchRL fills its output row from the input)
    assert env._env.envs[1].current_observation()["gym_state"].tolist() == td["gym_state"][1].tolist()


def test_restore_wins_over_the_envs_own_reaction_to_a_failure():
    """CliffWalking sends the agent to the start after the cliff; recovery puts it back."""
    from torchrl.envs import TransformedEnv

    from rfrl.danger_set import DangerSet
    from rfrl.transforms import MultiStateRecovery

    base = GymnasiumEnv("CliffWalking-v1", batch_size=1, failure_reward=-100.0)
    danger = DangerSet(batch_size=1, num_states=base.num_states, num_actions=base.num_actions)
    env = TransformedEnv(base, MultiStateRecovery(danger, history_length=3))
    td = env.reset()
    for a in (0, 1):  # up to 24, right to 25
        td["action"] = torch.tensor([a])
        td = env.step(td)["next"]
    assert td["observation"].item() == 25
    td["action"] = torch.tensor([2])  # down: into the cliff; the env moves the agent to 36
    td = env.step(td)["next"]
    assert td["failure"].item() and td["recovered"].item() and not td["done"].item()
    # θ(25) = 3 after recording the cliff move, θ(24) = 4: back one step to 24, not to the start
    assert td["observation"].item() == 24 and td["recovery_steps"].item() == 1
    assert base._env.envs[0].unwrapped.s == 24
    assert bool(danger.unsafe[0, 25, 2])


def _register(name, **kwargs):
    register(ENV_GROUP, name, gym_env_factory(name.removeprefix("gym:"), **kwargs))
    return name


def _specs(methods, seeds, **kw):
    return [RunSpec(m, seed=s, max_steps=kw.get("max_steps", 100), alpha=0.5) for m in methods for s in seeds]


def test_batch_invariance_and_same_seed_same_numbers():
    name = _register("gym:FrozenLake-v1", failure_on_terminate=True)
    try:
        specs = _specs(["rfrl", "fp"], range(2))  # slippery: each run's own random stream
        batch = run_batch(name, specs, episodes=25).records
        alone = run_batch(name, [specs[3]], episodes=25).records
        assert alone[0] == batch[3]
        assert run_batch(name, specs, episodes=25).records == batch
    finally:
        unregister(ENV_GROUP, name)


def _check_semantics(result, specs, *, deterministic):
    by = {m: [(r, u) for r, u, s in zip(result.records, result.unsafe, specs) if s.method == m] for m in METHODS}
    for m in ("msr", "rfrl"):
        for rec, _ in by[m]:
            assert rec["budget_failures"] == rec["budget_recoveries"], (m, rec)  # every failure recovered
    for rec, unsafe in by["fp"]:
        pairs = int(unsafe.sum())
        if deterministic:  # fp fails at most once per unsafe (state, action) pair
            assert rec["budget_failures"] == pairs, rec
        else:
            assert rec["budget_failures"] >= pairs
    for rec, _ in by["standard"]:
        assert rec["resets"] >= rec["failures"]
    # masking helps: fp and rfrl fail less than standard and msr
    mean = {m: sum(r["budget_failures"] for r, _ in by[m]) / len(by[m]) for m in METHODS}
    assert mean["fp"] < mean["standard"] and mean["rfrl"] < mean["msr"]


@pytest.mark.parametrize("slippery", [False, True])
def test_frozenlake_all_four_methods(slippery):
    name = _register("gym:FrozenLake-v1", failure_on_terminate=True, env_kwargs={"is_slippery": slippery})
    try:
        specs = _specs(list(METHODS), range(3), max_steps=300 if slippery else 1000)
        result = run_batch(name, specs, episodes=120 if slippery else 150)
    finally:
        unregister(ENV_GROUP, name)
    _check_semantics(result, specs, deterministic=not slippery)
    rfrl = [r for r, s in zip(result.records, specs) if s.method == "rfrl"]
    if not slippery:
        assert all(r["resets"] == 0 and r["converged"] for r in rfrl)  # rfrl needs no manual reset
    assert all(r["budget_failures"] > 0 for r in result.records)


def test_minigrid_lavagap_all_four_methods():
    name = _register("gym:MiniGrid-LavaGapS5-v0", failure_on_terminate=True, env_kwargs={"max_steps": 1000})
    try:
        specs = _specs(list(METHODS), range(3), max_steps=1000)
        result = run_batch(name, specs, episodes=100)
    finally:
        unregister(ENV_GROUP, name)
    _check_semantics(result, specs, deterministic=True)
    for rec, spec in zip(result.records, specs):
        assert rec["converged"], (spec, rec)
        if spec.method == "rfrl":
            assert rec["resets"] == 0


class _Pit(gym.Env):
    """Three cells, a pit at the left, the goal at the right; no state protocol."""

    def __init__(self) -> None:
        self.observation_space = gym.spaces.Discrete(3)
        self.action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = 1
        return self.pos, {}

    def step(self, action):
        self.pos += 1 if action == 1 else -1
        return self.pos, float(self.pos == 2), self.pos != 1, False, {}


def test_an_env_without_state_protocol_trains_fp_and_refuses_msr():
    gym.register(id="rfrl-test/Pit-v0", entry_point=_Pit)
    try:
        factory = gym_env_factory("rfrl-test/Pit-v0", failure_on_terminate=True)
        assert not factory.supports_recovery
        register(ENV_GROUP, "gym:pit", factory)
        result = run_batch("gym:pit", _specs(["fp", "standard"], range(2), max_steps=10), episodes=20)
        assert all(r["converged"] for r in result.records)
        assert [r["budget_failures"] for r in result.records[:2]] == [1, 1]  # fp: once, then masked
        with pytest.raises(RuntimeError, match="cannot restore"):
            run_batch("gym:pit", _specs(["msr"], range(1)), episodes=2)
        from rfrl.cli import main

        assert main(["train", "gym:rfrl-test/Pit-v0", "--failure-on-terminate", "--method", "msr"]) == 2
    finally:
        unregister(ENV_GROUP, "gym:pit")
        unregister(ENV_GROUP, "gym:rfrl-test/Pit-v0")
        gym.registry.pop("rfrl-test/Pit-v0", None)
