"""RunArgs: the per-run arguments, and the argument forms of people and the W&B agent."""

from __future__ import annotations

import pytest

from rfrl.experiment import RunSpec
from rfrl.reproduce.experiments import Cell, get_experiment
from rfrl.sweeps.run_args import RUN_FIELDS, RunArgs, parse_args


@pytest.mark.parametrize(
    "argv",
    [
        ["--history_length=5", "--max_steps=400", "--alpha=0.25", "--total_steps=None"],  # the agent's ${args}
        ["--history-length", "5", "--max-steps", "400", "--alpha", "0.25"],
        ["--history_length", "5", "--max-steps=400", "--alpha=0.25", "--total_steps=null"],
    ],
)
def test_argument_forms(argv: list[str]) -> None:
    args = parse_args(RunArgs, argv)
    assert (args.history_length, args.max_steps, args.alpha, args.total_steps) == (5, 400, 0.25, None)


def test_booleans_as_the_agent_writes_them() -> None:
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class Args(RunArgs):
        track: bool = False

    for argv, expected in ([["--track=True"], True], [["--track=False"], False], [["--track"], True], [[], False]):
        assert parse_args(Args, argv).track is expected
    with pytest.raises(SystemExit):
        parse_args(Args, ["--track=maybe"])


def test_bad_values_are_errors(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        parse_args(RunArgs, ["--seed=1.5"])
    assert "invalid int value: '1.5'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parse_args(RunArgs, ["--history_len=3"])  # no abbreviations: a typo is an error
    with pytest.raises(ValueError, match="history length N must be >= 0"):
        parse_args(RunArgs, ["--history_length=-1"])
    with pytest.raises(ValueError, match="unknown method 'sac'"):
        RunArgs(method="sac")
    with pytest.raises(TypeError, match="total_steps must be an integer"):
        RunArgs(total_steps=2.5)  # type: ignore[arg-type]


def test_floats_are_normalised_so_one_run_has_one_key() -> None:
    assert RunArgs(alpha=1).store_config() == RunArgs(alpha=1.0).store_config()
    assert isinstance(RunArgs(slip=0).slip, float)


def test_store_key_is_the_reproductions() -> None:
    cell = next(c for c in get_experiment("fig6").cells if c.env == "maze-11x11")
    args = RunArgs(
        env=cell.env, method=cell.spec.method, history_length=cell.spec.history_length,
        max_steps=cell.spec.max_steps, episodes=cell.episodes, total_steps=cell.total_steps,
    )
    assert args.store_config() == cell.config()
    assert args.spec() == RunSpec("msr", history_length=cell.spec.history_length, max_steps=cell.spec.max_steps)
    assert RunArgs(env="maze-4x4").store_config() != Cell("rfrl", "maze-4x4", RunSpec("rfrl"), 299).config()


def test_fields() -> None:
    assert set(RUN_FIELDS) == {
        "env", "method", "seed", "history_length", "max_steps", "epsilon", "alpha", "gamma", "slip",
        "episodes", "total_steps",
    }
