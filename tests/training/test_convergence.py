"""Tests for rfrl.training.convergence.GreedyPathCheck and the convergence records of run_batch."""

from __future__ import annotations

import pytest
import torch

from rfrl.danger_set import DangerSet
from rfrl.envs import MazeEnv
from rfrl.experiment import RunSpec, run_batch
from rfrl.training.loop import CURVE_FIELDS

N, S, E, W = range(4)
SUCCESS = CURVE_FIELDS.index("success")

# maze-4x4:  S...   optimal route E, E, S, S, S, E: 0 -> 1 -> 2 -> 6 -> 10 -> 14 -> 15
#            .#.#   a longer safe route (8 moves): 0 E 1 E 2 S 6 S 10 W 9 S 13 E 14 E 15
#            ...#
#            #..G
OPTIMAL = {0: E, 1: E, 2: S, 6: S, 10: S, 14: E}
LONGER = {0: E, 1: E, 2: S, 6: S, 10: W, 9: S, 13: E, 14: E}


def q_from_policy(policy: dict[int, int], batch: int = 1, num_states: int = 16) -> torch.Tensor:
    q = torch.zeros(batch, num_states, 4)
    for s, a in policy.items():
        q[:, s, a] = 1.0
    return q


def check_for(q: torch.Tensor, *, masks: list[bool], stochastic: list[bool], danger: DangerSet | None = None,
              layout: str = "maze-4x4"):
    from rfrl.training.convergence import GreedyPathCheck

    b = q.shape[0]
    env = MazeEnv(layout)
    n = env.num_states
    danger = danger or DangerSet(batch_size=b, num_states=n, num_actions=4)
    check = GreedyPathCheck(
        env.nominal_model(), batch_size=b, danger_set=danger,
        masks=torch.tensor(masks), slip=torch.tensor([0.2 if x else 0.0 for x in stochastic]),
    )
    for s in range(n):  # refresh every state's greedy action
        check.refresh(q, torch.full((b,), s))
    return check


def test_untrained_policy_fails() -> None:
    check = check_for(torch.zeros(1, 16, 4), masks=[False], stochastic=[False])
    assert check.walk().tolist() == [False]


def test_optimal_policy_succeeds() -> None:
    check = check_for(q_from_policy(OPTIMAL), masks=[False], stochastic=[False])
    assert check.walk().tolist() == [True]


def test_policy_into_obstacle_fails() -> None:
    policy = {**OPTIMAL, 1: S}  # from cell 1 south into the obstacle at 5
    for stochastic in (False, True):
        check = check_for(q_from_policy(policy), masks=[False], stochastic=[stochastic])
        assert check.walk().tolist() == [False]


def test_looping_policy_fails() -> None:
    policy = {**OPTIMAL, 2: W}  # 1 -> 2 -> 1 -> ...
    check = check_for(q_from_policy(policy), masks=[False], stochastic=[True])
    assert check.walk().tolist() == [False]


def test_longer_path_fails_the_deterministic_form() -> None:
    check = check_for(q_from_policy(LONGER), masks=[False], stochastic=[False])
    assert check.walk().tolist() == [False]


def test_mask_redirects_greedy_choice() -> None:
    """Q prefers the obstacle move at 1 (S), E second: with A_d(1) = {S} and masking, the
    greedy walk takes E and succeeds; without masking it fails."""
    q = q_from_policy(OPTIMAL, batch=2)
    q[:, 1, S] = 2.0
    danger = DangerSet(batch_size=2, num_states=16, num_actions=4)
    danger.record(torch.tensor([1, 1]), torch.tensor([S, S]), torch.tensor([True, True]))
    check = check_for(q, masks=[True, False], stochastic=[False, False], danger=danger)
    assert check.walk().tolist() == [True, False]


def test_walk_only_updates_requested_rows() -> None:
    q = q_from_policy(OPTIMAL, batch=2)
    check = check_for(q, masks=[False, False], stochastic=[False, False])
    assert check.walk(torch.tensor([True, False])).tolist() == [True, False]
    assert check.walk().tolist() == [True, True]


def test_refresh_tracks_q_changes() -> None:
    q = q_from_policy(OPTIMAL)
    check = check_for(q, masks=[False], stochastic=[False])
    assert check.walk().tolist() == [True]
    q[0, 6, W] = 5.0  # 6 now prefers the obstacle at 5
    check.refresh(q, torch.tensor([6]))
    assert check.walk().tolist() == [False]
    q[0, 6, W] = -5.0
    check.refresh(q, torch.tensor([6]))
    assert check.walk().tolist() == [True]


# -- convergence in runs --------------------------------------------------------------------
SPECS = [RunSpec(m, seed=s, max_steps=100) for m in ("standard", "fp", "msr", "rfrl") for s in range(5)]


@pytest.fixture(scope="module")
def by_k():
    return {k: run_batch("maze-4x4", SPECS, episodes=120, converge_k=k) for k in (1, 3, 5, 12)}


def first_streak(success: list[int], k: int) -> int | None:
    for e in range(len(success) - k + 1):
        if all(success[e : e + k]):
            return e + 1
    return None


def test_converged_records_are_within_budget(by_k) -> None:
    result = by_k[5]
    assert any(r["converged"] for r in result.records)
    for rec in result.records:
        if rec["converged"]:
            assert 1 <= rec["episodes_to_converge"] <= rec["budget_episodes"] == 120
            assert rec["steps_to_converge"] <= rec["budget_total_steps"]
            assert rec["resets"] <= rec["budget_resets"]
            assert rec["failures"] <= rec["budget_failures"]


def test_episodes_to_converge_is_first_k_streak(by_k) -> None:
    for k, result in by_k.items():
        for b, rec in enumerate(result.records):
            success = result.curves[b, :, SUCCESS].tolist()
            assert rec["episodes_to_converge"] == first_streak(success, k), (k, b)


def test_larger_k_converges_no_earlier(by_k) -> None:
    ks = sorted(by_k)
    for b in range(len(SPECS)):
        previous = 0
        for k in ks:
            rec = by_k[k].records[b]
            if rec["converged"]:
                assert rec["episodes_to_converge"] >= previous
                previous = rec["episodes_to_converge"]
            else:
                previous = float("inf")  # a larger k cannot converge either
        # converging with a larger k implies converging with every smaller k
        flags = [by_k[k].records[b]["converged"] for k in ks]
        assert flags == sorted(flags, reverse=True)


def test_converge_k_does_not_change_training(by_k) -> None:
    base = by_k[1]
    for result in by_k.values():
        assert torch.equal(result.curves, base.curves)
        for a, b in zip(result.records, base.records):
            for name in ("budget_resets", "budget_failures", "budget_recoveries", "budget_total_steps"):
                assert a[name] == b[name]


def test_deterministic_converged_policy_is_optimal() -> None:
    """After convergence on the deterministic maze the final greedy walk is a shortest path."""
    specs = [RunSpec("rfrl", seed=s, max_steps=100, epsilon=0.0 if s == 0 else 0.1) for s in range(4)]
    result = run_batch("maze-4x4", specs, episodes=80, converge_k=5)
    assert all(r["converged"] for r in result.records)
    # once converged, the greedy walk keeps succeeding (Q only sharpens on a deterministic maze)
    late = result.curves[:, -20:, SUCCESS].double().mean(-1)
    assert (late >= 0.8).all(), late


def test_stochastic_records_follow_the_definition() -> None:
    specs = [RunSpec(m, seed=s, max_steps=60, slip=0.2) for m in ("standard", "msr") for s in range(3)]
    result = run_batch("maze-4x4", specs, episodes=60, converge_k=2)
    for b, rec in enumerate(result.records):
        assert rec["episodes_to_converge"] == first_streak(result.curves[b, :, SUCCESS].tolist(), 2)


def optimal_q_for_slip(env: MazeEnv, slip: float, gamma: float = 0.9) -> torch.Tensor:
    """Q* of the maze with the paper's slip dynamics, by value iteration (failure and goal
    terminal; rewards +1 / -5 / -0.02)."""
    model = env.nominal_model()
    perpendicular = ((W, E), (E, W), (N, S), (S, N))
    q = torch.zeros(env.num_states, 4, dtype=torch.float64)
    for _ in range(300):
        v = q.max(-1).values
        new = torch.zeros_like(q)
        for s in range(env.num_states):
            if env.layout.is_obstacle(s) or s == model.goal:
                continue
            for a in range(4):
                for move, p in ((a, 1 - slip), (perpendicular[a][0], slip / 2), (perpendicular[a][1], slip / 2)):
                    t = int(model.next_state[s, move])
                    if model.failure[s, move]:
                        new[s, a] += p * -5.0
                    elif t == model.goal:
                        new[s, a] += p * 1.0
                    else:
                        new[s, a] += p * (-0.02 + gamma * v[t])
        q = new
    return q.float()


def test_slip_free_optimal_q_passes_the_deterministic_form_only() -> None:
    """Q* without slips walks the shortest path; under slip 0.2 that route is too risky."""
    env = MazeEnv("maze-4x4")
    q = optimal_q_for_slip(env, 0.0).unsqueeze(0).repeat(2, 1, 1)
    check = check_for(q, masks=[False, False], stochastic=[False, True])
    assert check.walk().tolist() == [True, False]


@pytest.mark.parametrize("layout", ["maze-4x4", "maze-11x11"])
def test_stochastic_optimal_q_passes_stochastic_form(layout: str) -> None:
    """Q* of the slipping maze (which relies on slips) reaches the goal with at least
    SUCCESS_FRACTION of the best reach probability, so an optimal learner converges."""
    env = MazeEnv(layout)
    q = optimal_q_for_slip(env, 0.2).unsqueeze(0)
    check = check_for(q, masks=[False], stochastic=[True], layout=layout)
    assert check.walk().tolist() == [True]


def test_stochastic_form_rejects_a_risky_shortest_path() -> None:
    """The slip-free shortest route of maze-4x4 runs beside the holes: under slip 0.2 its
    value is far below the optimal value, so it does not count as converged."""

    check = check_for(q_from_policy(OPTIMAL), masks=[False], stochastic=[True])
    assert check.walk().tolist() == [False]
    assert float(check.optimal_value[0]) > -0.2  # better than bumping in place forever


def test_strict_ties_refuse_a_walk_through_a_coin_toss():
    """Two actions from the start both reach the goal region; with strict ties an untrained
    (all-tied) Q-table never counts as converged, and breaking the tie makes it succeed."""
    import dataclasses

    import torch

    from rfrl.danger_set import DangerSet
    from rfrl.training.convergence import GreedyPathCheck, NominalModel

    # states 0 -> 1 (action 0) or 0 -> 2 (action 1, a failure); 1 -> goal 3 (either action)
    next_state = torch.tensor([[1, 0], [3, 3], [2, 2], [3, 3]])
    failure = torch.tensor([[False, True], [False, False], [False, False], [False, False]])
    model = NominalModel(next_state=next_state, failure=failure, valid=torch.ones(4, 2, dtype=torch.bool),
                         start=0, goal=3, shortest_path=2)
    for strict in (False, True):
        m = dataclasses.replace(model, strict_ties=strict)
        danger = DangerSet(batch_size=1, num_states=4, num_actions=2)
        check = GreedyPathCheck(m, batch_size=1, danger_set=danger, masks=torch.tensor([False]), slip=torch.zeros(1))
        # the lowest-action rule walks 0 -> 1 -> 3 on an all-zero table; strict ties refuse it
        assert bool(check.walk()[0]) is (not strict)
        q = torch.zeros(1, 4, 2)
        q[0, 0, 0] = 0.5
        q[0, 1, 1] = 0.5
        for s in (0, 1):
            check.refresh(q, torch.tensor([s]))
        assert bool(check.walk()[0])
