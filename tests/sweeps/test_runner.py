"""run_sweep with a real SQLite store: computes what is missing, resumes, shares runs, tags them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rfrl.experiment import run_batch
from rfrl.results_store import ResultsStore
from rfrl.sweeps import RunArgs, SweepConfig, expand, run_sweep
from rfrl.sweeps.runner import run_label
from rfrl.sweeps.yaml_lines import load_yaml

SWEEP = """
name: small
method: grid
parameters:
  env: {value: maze-4x4}
  method: {values: [msr, rfrl]}
  history_length: {values: [1, 2]}
  max_steps: {values: [60, 120]}
  episodes: {value: 12}
  seed: {min: 0, max: 1}
"""


def _sweep(text: str = SWEEP) -> SweepConfig:
    return SweepConfig.from_dict(load_yaml(text), source="s.yaml")


def test_computes_every_run_once_and_resumes(tmp_path: Path) -> None:
    lines: list[str] = []
    with ResultsStore(tmp_path / "s.sqlite") as store:
        report = run_sweep(_sweep(), store, chunk=5, progress=False, log=lines.append)
        assert (report.runs, report.computed, report.stored, report.batches) == (16, 16, 0, 4)
        assert report.ok and len(store) == 16
        assert lines[0] == "sweep small: 16 of 16 runs to compute in 4 batch(es) (local)"
        assert sum("runs on maze-4x4" in line for line in lines) == 4
        tagged = store.experiment("sweep:small")
        assert len(tagged) == 16 and len({(ResultsStore.config_hash(c), s) for c, s, _ in tagged}) == 16
        again = run_sweep(_sweep(), store, chunk=5, progress=False, log=lines.append)
        assert (again.computed, again.stored, again.batches) == (0, 16, 0) and len(store) == 16
        assert "16 already stored" in again.summary()


def test_stored_numbers_are_the_runs_own(tmp_path: Path) -> None:
    sweep = _sweep()
    with ResultsStore(tmp_path / "s.sqlite") as store:
        run_sweep(sweep, store, chunk=3, progress=False, log=lambda _: None)
        run = expand(sweep)[5]
        alone = run_batch(run.env, [run.spec()], episodes=run.episodes)
        record, curve = store.get(run.store_config(), run.seed)
        assert record == alone.records[0]
        assert np.array_equal(curve, alone.curves[0].numpy())


def test_a_partial_store_computes_only_the_rest(tmp_path: Path) -> None:
    with ResultsStore(tmp_path / "s.sqlite") as store:
        first = run_sweep(_sweep(), store, count=6, progress=False, log=lambda _: None)
        assert first.computed == 6
        rest = run_sweep(_sweep(), store, progress=False, log=lambda _: None)
        assert (rest.computed, rest.stored) == (10, 6) and len(store) == 16


def test_runs_another_experiment_stored_are_shared_and_tagged(tmp_path: Path) -> None:
    sweep = _sweep()
    run = expand(sweep)[0]
    with ResultsStore(tmp_path / "s.sqlite") as store:
        store.put_many("fig6", [(run.store_config(), run.seed, {"resets": -1}, None)])
        report = run_sweep(sweep, store, progress=False, log=lambda _: None)
        assert (report.stored, report.computed) == (1, 15)
        assert store.get(run.store_config(), run.seed)[0] == {"resets": -1}  # kept, not recomputed
        assert len(store.experiment("sweep:small")) == 16 and len(store.experiment("fig6")) == 1


def test_labels_name_what_varies() -> None:
    run = RunArgs(method="msr", history_length=2, seed=7)
    assert run_label(run, ["history_length", "seed"]) == "history_length=2,seed=7"
    assert run_label(run, []) == "seed=7"


def test_an_invalid_sweep_computes_nothing(tmp_path: Path) -> None:
    sweep = _sweep("method: random\nparameters:\n  seed: {min: 0, max: 3}\n")
    with ResultsStore(tmp_path / "s.sqlite") as store, pytest.raises(ValueError, match="needs run_cap"):
        run_sweep(sweep, store, progress=False)
    with ResultsStore(tmp_path / "s.sqlite") as store:
        assert len(store) == 0
