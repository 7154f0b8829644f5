"""Tables 6 and 7 (block stacking) in the reproduction: protocols, shared runs, reports, and
`rfrl reproduce table6` / `recipes/table7.py` in real subprocesses."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

from rfrl.cli.reproduce import reproduce
from rfrl.reproduce.experiments import (
    BLOCK_CHOICES,
    BLOCK_RESULTS_VERSION,
    CHOICES,
    EXPERIMENTS,
    RESULTS_VERSION,
    TABLE7_N,
    TABLE7_STEPS,
    get_experiment,
)
from rfrl.reproduce.paper import PAPER, PAPER_TABLE7
from rfrl.reproduce.recipe import parse
from rfrl.reproduce.report import pick_and_place_seconds
from rfrl.results_store import ResultsStore

ROOT = Path(__file__).resolve().parents[2]
RFRL = str(Path(sys.executable).parent / "rfrl")


def _hashes(name: str) -> set[str]:
    return {ResultsStore.config_hash(c.config()) for c in get_experiment(name).cells}


def test_table6_protocol() -> None:
    t6 = get_experiment("table6")
    assert (t6.seeds, t6.family, t6.paper_table) == (20, "blocks", "table6")
    assert [c.label for c in t6.cells] == ["standard", "fp", "msr", "rfrl"]
    for c in t6.cells:
        s = c.spec
        assert c.env == "blocks" and c.kind == "tabular"
        assert (s.history_length, s.max_steps, s.epsilon, s.gamma, s.alpha, s.slip) == (3, 50, 0.1, 0.9, 0.2, 0.0)
    assert set(t6.metrics) == {"resets", "failures", "episodes", "total_steps"}
    for c in t6.cells:  # the paper's four numbers for every method
        assert set(PAPER[("table6", "blocks", c.label)]) == set(t6.metrics)


def test_table6_on_the_jaco_arm_is_table6_on_another_env() -> None:
    jaco, t6 = get_experiment("table6-jaco"), get_experiment("table6")
    assert (jaco.seeds, jaco.family, jaco.paper_table, jaco.metrics) == (20, "blocks", "table6", t6.metrics)
    assert [c.env for c in jaco.cells] == ["jaco-blocks"] * 4
    assert [(c.label, c.spec, c.episodes) for c in jaco.cells] == [(c.label, c.spec, c.episodes) for c in t6.cells]
    assert not _hashes("table6-jaco") & _hashes("table6")  # the env is part of the key


def test_table7_protocol_and_shared_runs() -> None:
    t7 = get_experiment("table7")
    assert (t7.seeds, t7.family) == (20, "blocks")
    grid = {(c.label, c.spec.history_length, c.spec.max_steps) for c in t7.cells}
    expected = {(m, n, 50) for m in ("msr", "rfrl") for n in TABLE7_N}
    expected |= {(m, 3, s) for m in ("msr", "rfrl") for s in TABLE7_STEPS}
    assert grid == expected and len(t7.cells) == len(expected) == 16  # (3, 50) is in both halves
    assert all(c.spec.alpha == 0.2 and c.env == "blocks" for c in t7.cells)
    assert set(PAPER_TABLE7) == {(n, s) for _, n, s in expected}  # every paper row has an MSR cell
    shared = _hashes("table6") & _hashes("table7")
    msr = next(c for c in get_experiment("table6").cells if c.label == "msr")
    rfrl = next(c for c in get_experiment("table6").cells if c.label == "rfrl")
    assert shared == {ResultsStore.config_hash(msr.config()), ResultsStore.config_hash(rfrl.config())}


def test_block_cells_leave_the_maze_results_alone() -> None:
    maze = [c for e in EXPERIMENTS.values() if e.family == "maze" for c in e.cells]
    blocks = [c for e in EXPERIMENTS.values() if e.family == "blocks" for c in e.cells]
    assert all(c.config()["version"] == RESULTS_VERSION for c in maze)
    assert all(c.config()["version"] == BLOCK_RESULTS_VERSION for c in blocks)
    assert {c.env for c in maze}.isdisjoint({c.env for c in blocks})
    assert not {c for c in get_experiment("maze-all").cells if c.env == "blocks"}
    keys = {"version", "kind", "env", "episodes", "total_steps_budget", "converge_k", "method", "history_length",
            "max_steps", "epsilon", "alpha", "gamma", "slip"}
    assert all(set(c.config()) == keys for c in maze + blocks)  # no new key changes a maze hash


@pytest.fixture(scope="module")
def reports(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Path], dict[str, Path]]:
    tmp = tmp_path_factory.mktemp("blocks-tables")
    store, out = tmp / "store.sqlite", tmp / "out"
    t6 = reproduce("table6", store=store, out=out, seeds=3)
    t7 = reproduce("table7", store=store, out=out, seeds=3)
    return tmp, t6, t7


def test_table6_report(reports) -> None:
    tmp, t6, _ = reports
    text = t6["table6"].read_text()
    assert "over 3 runs" in text
    assert "| env | method | resets | failures | episodes | total steps | converged |" in text
    for label, paper in (("standard", "(41.2)"), ("fp", "(11.6)"), ("msr", "(39.8)"), ("rfrl", "(2294)")):
        row = next(line for line in text.splitlines() if line.startswith(f"| blocks | {label} |"))
        assert paper in row and row.endswith("| 3/3 |")
    assert "holds: the number of resets is zero if MSR is used" in text
    assert "holds: failures equal resets for standard and FP" in text
    assert all(f"- {k}: {v}" in text for k, v in BLOCK_CHOICES.items())
    assert not any(f"- {k}: {v}" in text for k, v in CHOICES.items())  # the maze choices do not apply
    assert (tmp / "out" / "table6-blocks-curves.png").stat().st_size > 10_000
    assert "(table6.md)" in (tmp / "out" / "README.md").read_text()


def test_table7_report(reports) -> None:
    tmp, _, t7 = reports
    text = t7["table7"].read_text()
    assert "### MSR (the paper's Table 7)" in text and "### RFRL (no paper values)" in text
    rows = [line for line in text.splitlines() if line.startswith("| N (max steps 50) |")]
    assert len(rows) == 2 * len(TABLE7_N)
    assert "| 41.2 |" in rows[0] and "| 5.5 h |" in rows[0]
    steps_rows = [line for line in text.splitlines() if line.startswith("| max steps (N = 3) |")]
    assert len(steps_rows) == 2 * len(TABLE7_STEPS) and "| 28.4 |" in steps_rows[0]
    assert "holds: N = 3 and N = 4 recover every failure: no resets" in text
    seconds = pick_and_place_seconds()
    if seconds is None:
        assert "not available here" in text
    else:
        assert f"{seconds:.2f} s" in text and " h |" in rows[3]
        assert "of robot time for all 48 runs" in text  # 16 cells, 3 seeds
    assert (tmp / "out" / "table7-resets.png").stat().st_size > 10_000


def test_table7_reuses_table6_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    store, out = tmp_path / "s.sqlite", tmp_path / "out"
    reproduce("table6", store=store, out=out, seeds=2)
    capsys.readouterr()
    reproduce("table7", store=store, out=out, seeds=2)
    assert "28 of 32 runs to compute" in capsys.readouterr().out  # msr and rfrl at N 3, 50 steps
    reproduce("table7", store=store, out=out, seeds=2)
    assert "all 32 runs already in" in capsys.readouterr().out


def test_recipes_default_to_the_papers_20_runs() -> None:
    for name in ("table6", "table7"):
        spec = importlib.util.spec_from_file_location(f"recipe_{name}", ROOT / "recipes" / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)  # the recipe's work is under __main__: this only defines Args
        assert parse(module.Args, []).seeds == 20
        assert parse(module.Args, ["--seeds=4"]).seeds == 4
        assert f'reproduce("{name}", **vars(args))' in (ROOT / "recipes" / f"{name}.py").read_text()


def test_cli_defaults_to_the_papers_20_runs(tmp_path: Path) -> None:
    proc = subprocess.run(
        [RFRL, "reproduce", "table6", "--store", str(tmp_path / "s.sqlite"), "--out", str(tmp_path / "out")],
        capture_output=True, text=True, env=dict(os.environ, PYTHONUNBUFFERED="1"), cwd=tmp_path, timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "80 of 80 runs to compute" in proc.stdout
    assert "over 20 runs" in (tmp_path / "out" / "table6.md").read_text()
