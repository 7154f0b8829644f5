"""docs/results/README.md: every report linked once, each picture under the report it belongs to."""

from __future__ import annotations

from pathlib import Path

from rfrl.reproduce.report import RECIPE_TITLES, write_index


def test_a_picture_goes_to_the_longest_report_name_it_starts_with(tmp_path: Path) -> None:
    for name in ("table6.md", "table6-jaco.md", "dqn.md", "table6-blocks-curves.png",
                 "table6-jaco-jaco-blocks-curves.png", "table4.md", "table4_queries.png", "stray.png"):
        (tmp_path / name).write_text("x")
    text = write_index(tmp_path, {}, {"table6": "Table 6", "table6-jaco": "Table 6 on JACO"}).read_text()
    lines = text.splitlines()
    assert text.count("table6-jaco-jaco-blocks-curves.png") == 1
    jaco = lines.index("- [Table 6 on JACO](table6-jaco.md)")
    assert lines[jaco + 1] == "  - [table6-jaco-jaco-blocks-curves](table6-jaco-jaco-blocks-curves.png)"
    six = lines.index("- [Table 6](table6.md)")
    assert lines[six + 1] == "  - [table6-blocks-curves](table6-blocks-curves.png)" and lines[six + 2].startswith("- [")
    assert f"- [{RECIPE_TITLES['dqn']}](dqn.md)" in lines
    assert "  - [table4_queries](table4_queries.png)" in lines
    assert "stray" not in text
