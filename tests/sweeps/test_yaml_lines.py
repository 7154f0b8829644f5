"""YAML loading that keeps lines: every key and item knows where it came from."""

from __future__ import annotations

import pytest

from rfrl.sweeps.yaml_lines import LineDict, LineList, YamlError, load_yaml


def test_lines_of_keys_and_items() -> None:
    text = "# a comment\nmethod: grid\nparameters:\n  seed:\n    values:\n      - 0\n      - 1\n"
    doc = load_yaml(text)
    assert isinstance(doc, LineDict) and isinstance(doc["parameters"]["seed"]["values"], LineList)
    assert doc.line_of("method") == 2 and doc.line_of("parameters") == 3
    assert doc["parameters"].line_of("seed") == 4
    assert doc["parameters"]["seed"].line_of("values") == 5
    assert doc["parameters"]["seed"]["values"].line_of(1) == 7
    assert doc == {"method": "grid", "parameters": {"seed": {"values": [0, 1]}}}


def test_repeated_key_names_both_lines() -> None:
    with pytest.raises(YamlError, match=r"sweep.yaml: line 4: key 'seed' repeats the key of line 2"):
        load_yaml("parameters:\n  seed: {value: 1}\n  env: {value: maze-4x4}\n  seed: {value: 2}\n", source="sweep.yaml")


def test_syntax_error_names_line_and_column() -> None:
    with pytest.raises(YamlError, match=r"^f.yaml:3:\d+: not valid YAML"):
        load_yaml("method: grid\nparameters:\n  seed: {values: [0, 1]]\nname: x\n", source="f.yaml")


def test_one_document_and_safe_types_only() -> None:
    with pytest.raises(YamlError, match="holds 2 YAML documents"):
        load_yaml("a: 1\n---\nb: 2\n")
    with pytest.raises(YamlError, match="not valid YAML"):
        load_yaml("a: !!python/object/apply:os.system ['true']\n")
    assert load_yaml("") is None
