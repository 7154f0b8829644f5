"""Tests for rfrl.experiment: RunSpec validation and run_batch's inputs and outputs."""

from __future__ import annotations

from typing import Any

import pytest
import torch

from rfrl.experiment import RunSpec, run_batch
from rfrl.registry import UnknownPluginError
from rfrl.training.loop import CURVE_FIELDS, TrainResult


def test_run_spec_defaults_are_the_papers() -> None:
    spec = RunSpec("rfrl")
    # DESIGN.md: eps 0.1, gamma 0.9, alpha 0.5 for the mazes; N = 3; Table 1's 200 steps
    assert (spec.epsilon, spec.gamma, spec.alpha) == (0.1, 0.9, 0.5)
    assert (spec.history_length, spec.max_steps, spec.slip, spec.seed) == (3, 200, 0.0, 0)


def test_run_batch_result_shape() -> None:
    specs = [RunSpec("standard", seed=1), RunSpec("rfrl", seed=2, history_length=1, max_steps=30)]
    result = run_batch("maze-4x4", specs, episodes=12)
    assert isinstance(result, TrainResult)
    assert len(result.records) == 2
    assert result.curves.shape == (2, 12, len(CURVE_FIELDS))
    assert result.curves.dtype == torch.int64
    assert result.env_steps >= 12
    for rec in result.records:
        assert rec["budget_episodes"] == 12
        for key in ("resets", "failures", "recoveries", "recovery_steps", "total_steps", "episodes",
                    "converged", "episodes_to_converge", "steps_to_converge", "budget_resets",
                    "budget_failures", "budget_recoveries", "budget_total_steps"):
            assert key in rec, key


def test_run_batch_accepts_layout_file(tmp_path) -> None:
    path = tmp_path / "corridor.txt"
    path.write_text("S...\n...G\n")
    result = run_batch(str(path), [RunSpec("rfrl", max_steps=20), RunSpec("standard", max_steps=20)], episodes=5)
    assert result.curves.shape[:2] == (2, 5)


# -- bad input ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"method": "rfrl", "history_length": -1}, r"N must be >= 0.*-1"),
        ({"method": "rfrl", "epsilon": 1.5}, r"epsilon must lie in \[0, 1\].*1.5"),
        ({"method": "rfrl", "epsilon": -0.01}, r"epsilon"),
        ({"method": "rfrl", "epsilon": float("nan")}, r"epsilon"),
        ({"method": "rfrl", "alpha": 0.0}, r"alpha must lie in \(0, 1\]"),
        ({"method": "rfrl", "alpha": 1.2}, r"alpha"),
        ({"method": "rfrl", "gamma": 1.5}, r"gamma"),
        ({"method": "rfrl", "slip": -0.2}, r"slip"),
        ({"method": "rfrl", "max_steps": 0}, r"max_steps must be >= 1"),
        ({"method": "rfrll"}, r"unknown method 'rfrll'.*standard, fp, msr, rfrl"),
        ({"method": "RFRL"}, r"unknown method"),
    ],
)
def test_bad_run_spec(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        RunSpec(**kwargs)


def test_run_spec_config() -> None:
    spec = RunSpec("msr", seed=4, history_length=2)
    cfg = spec.config()
    assert cfg["method"] == "msr" and cfg["seed"] == 4 and cfg["history_length"] == 2
    assert set(cfg) == {"method", "seed", "history_length", "max_steps", "epsilon", "alpha", "gamma", "slip"}


def test_run_batch_unknown_env_lists_close_matches() -> None:
    with pytest.raises(UnknownPluginError, match=r"unknown env 'maze-4x5'.*did you mean.*'maze-4x4'") as info:
        run_batch("maze-4x5", [RunSpec("rfrl")], episodes=1)
    assert isinstance(info.value, LookupError)
    assert "maze-11x11" in str(info.value)


def test_run_batch_bad_arguments() -> None:
    with pytest.raises(ValueError, match="at least one"):
        run_batch("maze-4x4", [], episodes=5)
    with pytest.raises(ValueError, match="episodes"):
        run_batch("maze-4x4", [RunSpec("fp")], episodes=0)
    with pytest.raises(ValueError, match="converge_k"):
        run_batch("maze-4x4", [RunSpec("fp")], episodes=3, converge_k=0)


@pytest.mark.parametrize("kwargs", [{"max_steps": 2.5}, {"history_length": 2.5}], ids=["max_steps", "N"])
def test_run_spec_rejects_non_integer_counts(kwargs: dict[str, Any]) -> None:
    with pytest.raises((TypeError, ValueError), match="max_steps|N|history"):
        RunSpec("rfrl", **kwargs)


def test_build_batch_feeds_a_predictor_to_failure_prevention():
    """A predictor's unsafe actions are masked from the first step: a run of fp whose
    predictor marks every obstacle move never fails."""

    from rfrl.envs.maze import MazeEnv
    from rfrl.experiment import RunSpec, build_batch, run_batch

    blocked = MazeEnv("maze-4x4").blocked_SA

    def oracle(states, tensordict):
        return blocked[states]

    specs = [RunSpec("fp", seed=s) for s in range(3)]
    batch = build_batch("maze-4x4", specs, predictor=oracle)
    assert batch.env.transform[1].predictor is oracle
    plain = run_batch("maze-4x4", specs, episodes=30)
    assert all(r["budget_failures"] > 0 for r in plain.records)
    from rfrl.training.loop import train

    result = train(batch.env, batch.learner, counter=batch.counter, convergence=batch.convergence, episodes=30)
    assert all(r["budget_failures"] == 0 for r in result.records)
    # the prior is recorded in A_d for the states the run visited, and nothing else is
    assert bool(result.unsafe[0].any()) and not bool((result.unsafe[0] & ~blocked).any())
    with pytest.raises(TypeError, match="callable"):
        build_batch("maze-4x4", specs, predictor=3)
