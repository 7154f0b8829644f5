"""docs/results/dqn.md: a section an env, replaced in place on a rerun, with its learning-curve picture."""

from __future__ import annotations

from pathlib import Path

from rfrl.learners.dqn_results import METHODS, run_methods, write_section

OPTIONS = {"hidden": (), "bias": False, "learning_starts": 10, "minibatch": 4, "target_update": 1}


def test_sections_pictures_and_reruns(tmp_path: Path) -> None:
    runs = run_methods("maze-4x4", seeds=2, episodes=6, max_total_steps=None, max_steps=40, gamma=0.9, epsilon=0.1,
                       history_length=3, options=OPTIONS)
    assert set(runs.records) == set(METHODS) and all(len(r) == 2 for r in runs.records.values())
    assert runs.curves["rfrl"].shape[:2] == (2, 6) and runs.wall > 0
    path = tmp_path / "dqn.md"
    write_section(path, "maze-4x4", runs, settings="SETTINGS-ONE")
    write_section(path, "blocks-like", runs, settings="other env")
    write_section(path, "maze-4x4", runs, settings="SETTINGS-TWO")
    text = path.read_text()
    assert text.count("<!-- maze-4x4 -->") == 1 and "SETTINGS-TWO" in text and "SETTINGS-ONE" not in text
    assert text.index("<!-- maze-4x4 -->") < text.index("<!-- blocks-like -->")  # replaced where it was
    assert (tmp_path / "dqn-maze-4x4-curves.png").stat().st_size > 1000
    assert "](dqn-maze-4x4-curves.png)" in text
    index = (tmp_path / "README.md").read_text()
    assert "(dqn.md)" in index and "  - [dqn-maze-4x4-curves](dqn-maze-4x4-curves.png)" in index
    rfrl_row = next(line for line in text.splitlines() if line.startswith("| rfrl |"))
    assert rfrl_row.endswith("/2 |")  # converged out of 2 runs
