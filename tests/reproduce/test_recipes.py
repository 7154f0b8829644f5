"""Recipes run as scripts with the argument forms people and the W&B agent use."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from rfrl.reproduce.recipe import ReproduceArgs, parse

ROOT = Path(__file__).resolve().parents[2]


def test_every_experiment_has_a_recipe() -> None:
    from rfrl.reproduce.experiments import EXPERIMENTS

    for name in EXPERIMENTS:
        recipe = ROOT / "recipes" / f"{name.replace('-', '_')}.py"
        assert recipe.is_file(), recipe
        assert f'reproduce("{name}"' in recipe.read_text()


@pytest.mark.parametrize(
    ("argv", "track"),
    [([], False), (["--track"], True), (["--track=True"], True), (["--track=false"], False), (["--track", "yes"], True)],
)
def test_boolean_forms(argv: list[str], track: bool) -> None:
    assert parse(ReproduceArgs, argv).track is track


def test_key_value_forms() -> None:
    args = parse(ReproduceArgs, ["--seeds=7", "--chunk", "3", "--wandb-dir=/tmp/x"])
    assert (args.seeds, args.chunk, args.wandb_dir) == (7, 3, "/tmp/x")
    assert parse(ReproduceArgs, []).chunk is None


def test_bad_values_are_errors(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        parse(ReproduceArgs, ["--track=maybe"])
    assert "expected a boolean" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parse(ReproduceArgs, ["--seeds=many"])


def test_subclass_fields_parse() -> None:
    @dataclass
    class Args(ReproduceArgs):
        layout: str = "maze-4x4"

    assert parse(Args, ["--layout=maze-11x11", "--seeds", "3"]).layout == "maze-11x11"


def test_recipe_runs_as_a_script(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, str(ROOT / "recipes" / "table1.py"), "--seeds=2", f"--store={tmp_path / 's.sqlite'}",
         f"--out={tmp_path / 'out'}", "--track=False"],
        capture_output=True, text=True, timeout=300, cwd=tmp_path, check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "8 runs computed" in proc.stdout
    assert "| maze-4x4 | rfrl |" in (tmp_path / "out" / "table1.md").read_text()
