"""Tests for ``rfrl train``: the console script in real subprocesses."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from rfrl.cli.train import summarize_runs
from rfrl.experiment import RunSpec, run_batch

RFRL = Path(sys.executable).parent / "rfrl"
METHODS = ("standard", "fp", "msr", "rfrl")
RECORD_KEYS = {"resets", "failures", "recoveries", "episodes", "total_steps", "converged"}

pytestmark = pytest.mark.skipif(not RFRL.exists(), reason=f"console script not installed at {RFRL}")

# Every subprocess pays ~4 s of torch/torchrl imports, so the module starts them all at once
# (as many at a time as there are CPUs) and each test waits for its own.
BAD_LAYOUT = "S..\n.x.\n..G\n"
GOOD_LAYOUT = "S.#\n...\n#.G\n"
INVOCATIONS: dict[str, list[str]] = {
    "json": ["train", "maze-4x4", "--seeds", "3", "--episodes", "100", "--json"],
    "table": ["train", "maze-4x4", "--seeds", "2", "--episodes", "30"],
    "msr": [
        "train", "maze-4x4", "--method", "msr", "--seeds", "2", "--seed", "7", "--episodes", "15",
        "--max-steps", "12", "--epsilon", "0.5", "--N", "2", "--json",
    ],
    "layout": ["train", "{good}", "--method", "rfrl", "--seeds", "2", "--episodes", "10", "--slip", "0.1", "--json"],
    "unknown_env": ["train", "maze-4x5", "--seeds", "1", "--episodes", "2"],
    "bad_N": ["train", "maze-4x4", "--seeds", "1", "--episodes", "2", "--N", "-1"],
    "bad_epsilon": ["train", "maze-4x4", "--seeds", "1", "--episodes", "2", "--epsilon", "1.5"],
    "bad_alpha": ["train", "maze-4x4", "--seeds", "1", "--episodes", "2", "--alpha", "0"],
    "bad_layout": ["train", "{bad}", "--seeds", "1", "--episodes", "2"],
    "gym_json": [
        "train", "gym:FrozenLake-v1", "--env-kwargs", '{{"is_slippery": false}}', "--failure-on-terminate",
        "--seeds", "2", "--episodes", "40", "--json",
    ],
    "gym_no_rule": ["train", "gym:FrozenLake-v1", "--seeds", "1", "--episodes", "2"],
    "gym_bad_json": ["train", "gym:FrozenLake-v1", "--failure-on-terminate", "--env-kwargs", "{{oops"],
    "gym_bad_kwargs": ["train", "gym:FrozenLake-v1", "--failure-on-terminate", "--env-kwargs", '{{"slippery": 1}}'],
    "gym_unknown": ["train", "gym:FrozenLak-v1", "--failure-on-terminate"],
    "gym_slip": ["train", "gym:FrozenLake-v1", "--failure-on-terminate", "--slip", "0.2", "--episodes", "2"],
    "rule_on_maze": ["train", "maze-4x4", "--failure-reward", "-5", "--episodes", "2"],
    "dqn": [
        "train", "maze-4x4", "--learner", "dqn", "--learner-options", '{{"features": "row-col"}}', "--method", "rfrl",
        "--seeds", "2", "--episodes", "5", "--json",
    ],
    "dqn_preset": [
        "train", "maze-11x11", "--learner", "dqn", "--method", "rfrl",  # the env's default: the maze preset
        "--seeds", "2", "--episodes", "60", "--max-steps", "1000", "--json",
    ],
    "bad_preset": ["train", "maze-4x4", "--learner", "dqn", "--learner-options", '{{"preset": "mze"}}', "--episodes", "2"],
    "bad_learner": ["train", "maze-4x4", "--learner", "dqm", "--episodes", "2"],
    "bad_learner_options": ["train", "maze-4x4", "--learner-options", '{{"lr": 1}}', "--episodes", "2"],
}


def _run(args: list[str]) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    return subprocess.run([str(RFRL), *args], capture_output=True, text=True, timeout=180, env=env, check=False)


@pytest.fixture(scope="module")
def procs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cli")
    (tmp / "bad_maze.txt").write_text(BAD_LAYOUT)
    (tmp / "tiny.txt").write_text(GOOD_LAYOUT)
    paths = {"bad": str(tmp / "bad_maze.txt"), "good": str(tmp / "tiny.txt")}
    jobs = {k: [a.format(**paths) for a in v] for k, v in INVOCATIONS.items()}
    mixed = _mixed_convergence_args()
    if mixed is not None:
        jobs["mixed"] = ["train", "maze-4x4", *mixed, "--json"]
    pool = ThreadPoolExecutor(max_workers=max(2, os.cpu_count() or 2))
    futures = {k: pool.submit(_run, v) for k, v in jobs.items()}
    futures["_paths"] = paths
    yield futures
    pool.shutdown(wait=True)


def result(procs, key: str) -> subprocess.CompletedProcess:
    return procs[key].result()


def assert_clean_error(proc: subprocess.CompletedProcess, *patterns: str) -> None:
    assert proc.returncode != 0, proc.stdout
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.stdout.strip() == ""
    for pattern in patterns:
        assert pattern in proc.stderr, (pattern, proc.stderr)


@pytest.fixture(scope="module")
def json_document(procs) -> dict:
    proc = result(procs, "json")
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    return json.loads(proc.stdout)  # exactly one JSON document on stdout


def test_json_document(json_document: dict) -> None:
    doc = json_document
    assert {"env", "config", "methods"} <= set(doc)
    assert doc["env"] == "maze-4x4"
    cfg = doc["config"]
    assert cfg["seeds"] == 3 and cfg["episodes"] == 100
    assert cfg["max_steps"] == 200  # the env's default (Table 1)
    assert cfg["history_length"] == 3 and cfg["epsilon"] == 0.1 and cfg["alpha"] == 0.5 and cfg["gamma"] == 0.9
    assert list(doc["methods"]) == list(METHODS)
    for name, res in doc["methods"].items():
        assert {"mean", "std", "runs"} <= set(res)
        runs = res["runs"]
        assert len(runs) == 3
        assert [r["seed"] for r in runs] == [0, 1, 2]
        for rec in runs:
            assert RECORD_KEYS <= set(rec), set(rec)
            assert isinstance(rec["converged"], bool)
            assert rec["episodes"] <= 100
        for key in ("resets", "failures", "recoveries", "episodes", "total_steps"):
            values = [r[key] for r in runs]
            assert res["mean"][key] == pytest.approx(sum(values) / 3)
            assert res["std"][key] >= 0
        if name in ("msr", "rfrl"):
            assert all(r["recoveries"] == r["failures"] for r in runs)
            assert all(r["budget_resets"] == 0 for r in runs)
        else:
            assert all(r["recoveries"] == 0 for r in runs)


def test_json_matches_run_batch(json_document: dict) -> None:
    """The CLI reports exactly what run_batch computes for the same specs."""
    specs = [RunSpec(m, seed=s) for m in METHODS for s in range(3)]
    res = run_batch("maze-4x4", specs, episodes=100)
    for spec, rec in zip(specs, res.records):
        cli = json_document["methods"][spec.method]["runs"][spec.seed]
        assert cli == dict(rec, seed=spec.seed)


def test_table_output(procs) -> None:
    proc = result(procs, "table")
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    for name in METHODS:
        assert any(line.startswith(name) for line in out.splitlines()), name
    assert "95% CI" in out
    assert "resets" in out and "converged" in out
    with pytest.raises(json.JSONDecodeError):
        json.loads(out)


def test_single_method_and_options(procs) -> None:
    proc = result(procs, "msr")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert list(doc["methods"]) == ["msr"]
    cfg = doc["config"]
    assert cfg["methods"] == ["msr"]
    assert (cfg["max_steps"], cfg["epsilon"], cfg["history_length"], cfg["first_seed"]) == (12, 0.5, 2, 7)
    runs = doc["methods"]["msr"]["runs"]
    assert [r["seed"] for r in runs] == [7, 8]
    for rec in runs:
        # N = 2: a recovery moves back at most one state, so an episode costs < 12 + 2 steps
        assert rec["budget_total_steps"] < 15 * (12 + 2)
        assert rec["budget_recoveries"] == rec["budget_failures"]


def test_layout_file(procs) -> None:
    proc = result(procs, "layout")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["env"] == procs["_paths"]["good"]
    assert doc["config"]["slip"] == 0.1
    assert doc["config"]["max_steps"] == 200  # a layout file has no default of its own
    runs = doc["methods"]["rfrl"]["runs"]
    assert len(runs) == 2
    assert all(r["budget_recoveries"] == r["budget_failures"] for r in runs)


# -- bad input ---------------------------------------------------------------------------------
def test_unknown_env(procs) -> None:
    proc = result(procs, "unknown_env")
    assert_clean_error(proc, "maze-4x5", "did you mean", "'maze-4x4'")


@pytest.mark.parametrize(
    ("key", "patterns"),
    [
        ("bad_N", ("--N", "-1")),
        ("bad_epsilon", ("--epsilon", "1.5")),
        ("bad_alpha", ("--alpha", "(0, 1]")),
        ("bad_layout", ("bad_maze", "'x'", "row 2", "column 2")),
    ],
)
def test_bad_input(procs, key: str, patterns: tuple[str, ...]) -> None:
    assert_clean_error(result(procs, key), *patterns)


# -- Gymnasium envs -----------------------------------------------------------------------------
def test_gym_env_json(procs) -> None:
    proc = result(procs, "gym_json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["env"] == "gym:FrozenLake-v1"
    assert doc["gym"] == {"failure": "termination without a positive reward", "state_protocol": "toy-text",
                          "env_kwargs": {"is_slippery": False}}
    assert doc["config"]["max_steps"] == 100  # FrozenLake's own limit
    assert list(doc["methods"]) == list(METHODS)
    for name in ("msr", "rfrl"):
        assert all(r["budget_recoveries"] == r["budget_failures"] for r in doc["methods"][name]["runs"])
    assert all(r["budget_failures"] > 0 for r in doc["methods"]["standard"]["runs"])


@pytest.mark.parametrize(
    ("key", "patterns"),
    [
        ("gym_no_rule", ("--failure-reward", "--failure-on-terminate")),
        ("gym_bad_json", ("--env-kwargs", "not valid JSON", "{oops")),
        ("gym_bad_kwargs", ("--env-kwargs", "slippery")),
        ("gym_unknown", ("FrozenLak-v1", "FrozenLake-v1")),
        ("gym_slip", ("--slip", "mazes only")),
        ("rule_on_maze", ("gym:ENV_ID",)),
    ],
)
def test_gym_bad_input(procs, key: str, patterns: tuple[str, ...]) -> None:
    assert_clean_error(result(procs, key), *patterns)


# -- learners ----------------------------------------------------------------------------------
def test_dqn_learner(procs) -> None:
    proc = result(procs, "dqn")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["config"]["learner"] == "dqn"
    assert doc["config"]["learner_options"] == {"preset": "maze", "features": "row-col"}  # over the env's default
    runs = doc["methods"]["rfrl"]["runs"]
    assert len(runs) == 2 and all(r["budget_recoveries"] == r["budget_failures"] for r in runs)
    assert all(r["budget_episodes"] == 5 for r in runs)


def test_dqn_maze_preset_reaches_the_shortest_path_with_no_reset(procs) -> None:
    proc = result(procs, "dqn_preset")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["config"]["learner_options"] == {"preset": "maze"}
    runs = doc["methods"]["rfrl"]["runs"]
    assert len(runs) == 2 and all(r["converged"] and r["resets"] == 0 for r in runs)


@pytest.mark.parametrize(
    ("key", "patterns"),
    [("bad_learner", ("dqm", "did you mean", "'dqn'")), ("bad_learner_options", ("tabular-q", "lr")),
     ("bad_preset", ("unknown DQN preset", "'mze'", "maze"))],
)
def test_bad_learner(procs, key: str, patterns: tuple[str, ...]) -> None:
    assert_clean_error(result(procs, key), *patterns)


# -- mixed convergence -------------------------------------------------------------------------
MIXED_BUG = (
    "BUG: rfrl.cli.train.summarize_runs picks its numeric fields from the FIRST record only; "
    "when that run converged (episodes_to_converge / steps_to_converge are ints) and a later "
    "one did not (they are None), float(None) raises TypeError, which main() does not catch: "
    "`rfrl train` crashes with a traceback"
)



def test_summarize_runs_first_converged_then_not() -> None:
    base = {"resets": 0, "failures": 3, "recoveries": 3, "recovery_steps": 1, "total_steps": 50,
            "budget_resets": 0, "budget_failures": 3, "budget_recoveries": 3, "budget_total_steps": 90,
            "budget_episodes": 20}
    converged = dict(base, episodes=8, converged=True, episodes_to_converge=8, steps_to_converge=50)
    not_converged = dict(base, episodes=20, converged=False, episodes_to_converge=None, steps_to_converge=None)
    out = summarize_runs([converged, not_converged])
    assert out["mean"]["converged_fraction"] == 0.5
    assert out["mean"]["episodes_to_converge"] == 8


def test_summarize_runs_first_not_converged() -> None:
    base = {"resets": 1, "failures": 1, "recoveries": 0, "total_steps": 10, "episodes": 4}
    out = summarize_runs([
        dict(base, converged=False, episodes_to_converge=None),
        dict(base, converged=True, episodes_to_converge=2, failures=3),
    ])
    assert out["mean"]["converged_fraction"] == 0.5
    assert out["mean"]["episodes_to_converge"] == 2
    assert out["mean"]["failures"] == 2.0
    assert out["ci95"]["resets"] == [1.0, 1.0]


def _mixed_convergence_args() -> list[str] | None:
    """CLI arguments whose first run converges and a later one does not (found in-process,
    with the same run_batch the CLI calls)."""
    for first in range(0, 60, 3):
        for episodes in (6, 8, 10, 12):
            specs = [RunSpec("rfrl", seed=first + i) for i in range(4)]
            flags = [r["converged"] for r in run_batch("maze-4x4", specs, episodes=episodes).records]
            if flags[0] and not all(flags):
                return ["--method", "rfrl", "--seeds", "4", "--seed", str(first), "--episodes", str(episodes)]
    return None



def test_cli_mixed_convergence_does_not_crash(procs) -> None:
    if "mixed" not in procs:
        pytest.skip("found no configuration with a converged first run and a non-converged later one")
    proc = result(procs, "mixed")
    assert "Traceback" not in proc.stderr, proc.stderr[-800:]
    assert proc.returncode == 0
    runs = json.loads(proc.stdout)["methods"]["rfrl"]["runs"]
    assert runs[0]["converged"] and not all(r["converged"] for r in runs)
