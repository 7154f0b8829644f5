"""Sweep files: the paper's sweeps load, and a malformed file is an error naming line and key."""

from __future__ import annotations

from pathlib import Path

import pytest

from rfrl.registry import ENV_GROUP, names
from rfrl.sweeps import SweepConfig, SweepConfigError, expand, load_sweep

ROOT = Path(__file__).resolve().parents[2]
SWEEPS = sorted((ROOT / "recipes" / "sweeps").glob("*.yaml"))


def _sweep(tmp_path: Path, text: str) -> SweepConfig:
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return load_sweep(path)


@pytest.mark.parametrize("path", SWEEPS, ids=[p.stem for p in SWEEPS])
def test_the_papers_sweeps_load(path: Path) -> None:
    if "blocks" in path.read_text() and "blocks" not in names(ENV_GROUP):
        pytest.skip("the blocks env is not registered here")
    sweep = load_sweep(path)
    assert sweep.method == "grid" and sweep.program == "recipes/train_run.py"
    assert (ROOT / sweep.program).is_file()
    runs = expand(sweep)
    expected = {"fig6": 3500, "fig6-maze-4x4": 3500, "fig7": 3500, "table7": 800}[sweep.name]
    assert len(runs) == expected
    assert len({(r.seed, tuple(sorted(r.config().items()))) for r in runs}) == expected


def test_figures_6_and_7_are_one_set_of_runs() -> None:
    fig6, fig7 = (expand(load_sweep(ROOT / "recipes" / "sweeps" / f"{n}.yaml")) for n in ("fig6", "fig7"))
    assert {r.store_config()["history_length"] for r in fig6} == set(range(1, 8))
    assert sorted(map(repr, fig6)) == sorted(map(repr, fig7))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("method: grid\nparameters:\n  seed: {value: 1}\nrun_caps: 3\n", r"s.yaml:4: run_caps: not a W&B sweep key"),
        ("method: grid\nparameters:\n  seed: {value: 1}\n  histroy_length: {values: [1, 2]}\n",
         r"s.yaml:4: parameters.histroy_length: not an argument of recipes/train_run.py"),
        ("method: bayes\nparameters:\n  seed: {value: 1}\n", r"s.yaml:1: method: rfrl runs grid and random sweeps, got 'bayes'; W&B's server"),
        ("parameters:\n  seed: {value: 1}\n", r"the sweep needs a method"),
        ("method: grid\nparameters: {}\n", r"s.yaml:2: parameters: needs at least one parameter"),
        ("method: grid\nrun_cap: 0\nparameters:\n  seed: {value: 1}\n", r"s.yaml:2: run_cap: must be an integer >= 1"),
        ("method: grid\nparameters:\n  alpha:\n    value: 1e-3\n", r"s.yaml:4: parameters.alpha.value: must be a number, got '1e-3'"),
        ("method: grid\nparameters:\n  max_steps:\n    distribution: uniform\n    min: 10\n    max: 20.5\n",
         r"s.yaml:4: parameters.max_steps.distribution: max_steps is an integer"),
        ("method: grid\nparameters:\n  seed:\n    values: [0, 1.5]\n", r"s.yaml:4: parameters.seed.values: seed must be an integer, got 1.5"),
        ("method: grid\nparameters:\n  env:\n    value: maze-5x5\n", r"s.yaml:4: parameters.env.value: unknown env 'maze-5x5'"),
        ("method: grid\nparameters:\n  method:\n    values: [msr, sac]\n", r"s.yaml:4: parameters.method.values: unknown method 'sac'"),
        ("method: grid\nparameters:\n  epsilon:\n    values: [0.1, 1.5]\n", r"s.yaml:4: parameters.epsilon.values: epsilon must lie in \[0, 1\]"),
        ("method: grid\ncommand: [python, '${program}', '${argz}']\nparameters:\n  seed: {value: 1}\n",
         r"s.yaml:2: command\[2\]: unknown macro"),
        ("method: grid\nname: ''\nparameters:\n  seed: {value: 1}\n", r"s.yaml:2: name: must be a non-empty string"),
        ("method: grid\nparameters:\n  seed: {value: 1}\n  seed: {value: 2}\n", r"s.yaml: line 4: key 'seed' repeats the key of line 3"),
        ("method: grid\nparameters:\n  seed: {value: [1\n", r"s.yaml:\d+:\d+: not valid YAML"),
        ("- method: grid\n", r"a sweep file is a mapping"),
    ],
)
def test_malformed_files_name_line_and_key(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(SweepConfigError, match=message):
        _sweep(tmp_path, text)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="no sweep file"):
        load_sweep(tmp_path / "nope.yaml")


def test_defaults_and_names(tmp_path: Path) -> None:
    sweep = _sweep(tmp_path, "method: random\nrun_cap: 4\nparameters:\n  seed: {min: 0, max: 9}\n")
    assert (sweep.name, sweep.project, sweep.command, sweep.run_cap) == ("s", "rfrl", None, 4)
    named = _sweep(tmp_path, "name: mine\nproject: p\nmethod: grid\nmetric: {name: final/resets}\nparameters:\n  seed: {value: 1}\n")
    assert (named.name, named.project) == ("mine", "p")


def test_table7_runs_on_the_blocks_env() -> None:
    if "blocks" not in names(ENV_GROUP):
        pytest.skip("the blocks env is not registered here")
    from rfrl.sweeps import plan_batches, run_job

    runs = expand(load_sweep(ROOT / "recipes" / "sweeps" / "table7.yaml"))
    pick = [r for r in runs if r.seed == 0 and r.max_steps == 50 and r.history_length in (0, 3)]
    assert {(r.method, r.history_length) for r in pick} == {("msr", 0), ("msr", 3), ("rfrl", 0), ("rfrl", 3)}
    (job,) = plan_batches(pick)
    result = run_job(job)
    by = {(r.method, r.history_length): rec for r, rec in zip(job.runs, result.records)}
    assert by[("msr", 3)]["budget_resets"] == 0 and by[("rfrl", 3)]["budget_resets"] == 0  # N = 3 recovers all
    assert by[("msr", 0)]["budget_resets"] == by[("msr", 0)]["budget_failures"] > 0  # N = 0: each failure a reset
