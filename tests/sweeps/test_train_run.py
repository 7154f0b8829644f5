"""recipes/train_run.py run with exactly the command line the W&B agent builds for a sweep run.

The command is built by W&B's own functions (wandb.sdk.launch.sweeps.utils:
``create_sweep_command`` fills ``${envvar:...}``, ``create_sweep_command_args`` writes the
``${args}`` forms) and the macro substitution of ``wandb_agent.Agent._command_run``
(``${env}`` = /usr/bin/env, ``${interpreter}`` = python, ``${program}``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from rfrl.results_store import ResultsStore
from rfrl.sweeps import RunArgs, expand, load_sweep, plan_batches, run_job
from rfrl.sweeps.config import DEFAULT_COMMAND

sweep_utils = pytest.importorskip("wandb.sdk.launch.sweeps.utils")

ROOT = Path(__file__).resolve().parents[2]


def agent_command(command: list[str] | None, program: str, args: dict[str, Any]) -> list[str]:
    """The argv the W&B agent runs for one sweep run with parameters ``args``."""
    sweep_command = sweep_utils.create_sweep_command(list(command or DEFAULT_COMMAND))
    sweep_vars = sweep_utils.create_sweep_command_args({"args": {k: {"value": v} for k, v in args.items()}})
    sweep_vars.update(interpreter=["python"], program=[program], env=["/usr/bin/env"])
    argv: list[str] = []
    for item in map(str, sweep_command):  # as Agent._command_run expands the macros
        argv += sweep_vars.get(item[2:-1]) or [] if item.startswith("${") and item.endswith("}") else [item]
    return argv


def _run(argv: list[str], tmp_path: Path) -> dict[str, Any]:
    env = dict(os.environ, WANDB_MODE="offline", WANDB_DIR=str(tmp_path), PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}")
    env.pop("WANDB_API_KEY", None)
    for var in ("WANDB_DATA_DIR", "WANDB_CACHE_DIR", "WANDB_CONFIG_DIR"):
        env[var] = str(tmp_path / var.lower())
    proc = subprocess.run(argv, check=False, capture_output=True, text=True, timeout=300, cwd=ROOT, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_the_agents_command_line_for_a_fig6_run(tmp_path: Path) -> None:
    sweep = load_sweep(ROOT / "recipes" / "sweeps" / "fig6-maze-4x4.yaml")
    run = next(r for r in expand(sweep) if r.history_length == 2 and r.max_steps == 300 and r.seed == 4)
    params = {name: run.config()[name] for name in sweep.parameters}
    argv = agent_command(sweep.command, sweep.program, params)
    assert argv[:3] == ["/usr/bin/env", "python", "recipes/train_run.py"]
    assert "--history_length=2" in argv and "--seed=4" in argv and "--total_steps=10000" in argv
    out = _run(argv, tmp_path)
    assert RunArgs(**out["config"]) == run
    (job,) = plan_batches([run])
    assert out["record"] == run_job(job).records[0]  # the agent's run has rfrl sweep's numbers
    assert len(list((tmp_path / "wandb").glob("offline-run-*"))) == 1


def test_booleans_nulls_and_the_store_in_the_agents_forms(tmp_path: Path) -> None:
    params = {"env": "maze-4x4", "method": "msr", "episodes": 5, "total_steps": None, "seed": 1, "track": False}
    argv = agent_command(None, "recipes/train_run.py", params)
    assert "--track=False" in argv and "--total_steps=None" in argv
    run = RunArgs(env="maze-4x4", method="msr", episodes=5, seed=1)
    with ResultsStore(tmp_path / "s.sqlite") as store:  # a run stored before: read back, not recomputed
        store.put_many("before", [(run.store_config(), run.seed, {"resets": -7}, None)])
    out = _run([*argv, f"--store={tmp_path / 's.sqlite'}"], tmp_path)
    assert out["config"]["total_steps"] is None and RunArgs(**out["config"]) == run
    assert out["stored"] and out["record"] == {"resets": -7}
    assert not (tmp_path / "wandb").exists()  # --track=False: no W&B run
    with ResultsStore(tmp_path / "s.sqlite") as store:
        assert [tag for tag in ("before", "sweep:train_run") if store.experiment(tag)] == ["before", "sweep:train_run"]
