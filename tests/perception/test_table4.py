from __future__ import annotations

import pytest
import torch

from rfrl.experiment import RunSpec
from rfrl.perception.known_maze import predictor_for
from rfrl.perception.table4 import (
    PAPER_TABLE4,
    build_batch_with_predictor,
    format_table4,
    run_table4,
)
from rfrl.training.loop import train


def test_the_predictor_prior_enters_the_danger_set_before_any_failure():
    specs = [RunSpec("rfrl", seed=0, max_steps=50), RunSpec("fp", seed=1, max_steps=50)]
    batch = build_batch_with_predictor("maze-4x4", specs)
    result = train(batch.env, batch.learner, counter=batch.counter, convergence=batch.convergence, episodes=3)
    table = predictor_for("maze-4x4").table
    start = torch.tensor([0, 0])
    assert torch.equal(batch.danger_set.lookup(start), table[start])
    assert result.unsafe is not None
    assert ((result.unsafe | table) == result.unsafe).any(dim=(1, 2)).all()


def test_run_table4_reports_cells_beside_the_paper():
    out = run_table4(runs=2, mazes=("maze-4x4",), episodes={"maze-4x4": 4})
    assert set(out["cells"]) == {"maze-4x4/fp", "maze-4x4/rfrl"}
    assert all(len(r) == 2 for r in out["records"].values())
    text = format_table4(out)
    assert f"{PAPER_TABLE4[('maze-4x4', 'fp')]['episodes']:g}" in text and "precision" in text


def test_slippery_specs_are_refused():
    with pytest.raises(ValueError, match="deterministic"):
        build_batch_with_predictor("maze-4x4", [RunSpec("fp", slip=0.2)])


def test_write_table4_writes_the_report(tmp_path):
    from rfrl.perception.table4 import write_table4

    path, result = write_table4(tmp_path, runs=2, mazes=("maze-4x4",))
    assert path == tmp_path / "table4.md"
    text = path.read_text()
    assert text.startswith("# Table 4") and "rfrl reproduce table4 --seeds 2" in text
    assert set(result["cells"]) == {"maze-4x4/fp", "maze-4x4/rfrl"}


def test_reproduce_table4_refuses_store_options():
    from rfrl.cli import main

    assert main(["reproduce", "table4", "--track"]) == 2
