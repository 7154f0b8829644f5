"""Third-party plugins for real: installed into a temporary site directory, used in subprocesses."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RFRL = str(Path(sys.executable).parent / "rfrl")


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A site directory holding the example plugin (pip-installed) and a broken plugin."""
    target = tmp_path_factory.mktemp("site")
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
         "--target", str(target), str(ROOT / "examples" / "rfrl-example-plugin")],
        check=True, capture_output=True, text=True, timeout=300,
    )
    dist = target / "broken_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[rfrl.envs]\nbroken-env = broken_plugin_mod:factory\n")
    (target / "broken_plugin_mod.py").write_text("raise ImportError('this plugin needs a missing library')\n")
    return target


def _run(site: Path, *args: str, **env: str) -> subprocess.CompletedProcess:
    environ = dict(os.environ, PYTHONPATH=str(site), **env)
    return subprocess.run([RFRL, *args], capture_output=True, text=True, timeout=300, env=environ, check=False)


def test_train_on_a_third_party_env(site: Path) -> None:
    proc = _run(site, "train", "spiral-7x7", "--seeds", "2", "--episodes", "40", "--method", "rfrl", "--json")
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.loads(proc.stdout)
    assert doc["env"] == "spiral-7x7" and doc["config"]["max_steps"] == 300  # the plugin's default
    runs = doc["methods"]["rfrl"]["runs"]
    assert len(runs) == 2 and all(r["resets"] == 0 for r in runs)


def test_plugins_lists_distributions_and_reports_a_broken_one(site: Path) -> None:
    proc = _run(site, "plugins", "--check")
    assert proc.returncode == 1  # one plugin fails to import
    lines = proc.stdout.splitlines()
    spiral = next(line for line in lines if "spiral-7x7" in line)
    assert "rfrl-example-plugin" in spiral and spiral.rstrip().endswith("ok")
    broken = next(line for line in lines if "broken-env" in line)
    assert "broken-plugin" in broken and "FAILED" in broken and "missing library" in broken
    assert any("maze-11x11" in line and line.rstrip().endswith("ok") for line in lines)


def test_a_broken_plugin_breaks_only_itself(site: Path) -> None:
    ok = _run(site, "train", "maze-4x4", "--seeds", "2", "--episodes", "20", "--method", "fp", "--json")
    assert ok.returncode == 0, ok.stderr[-2000:]
    bad = _run(site, "train", "broken-env", "--seeds", "2")
    assert bad.returncode == 2
    assert "broken-plugin" in bad.stderr and "failed to import" in bad.stderr and "missing library" in bad.stderr
    assert "Traceback" not in bad.stderr


def test_environment_variable_restricts_plugins(site: Path) -> None:
    proc = _run(site, "train", "spiral-7x7", "--seeds", "2", RFRL_PLUGINS="broken-plugin")
    assert proc.returncode == 2
    assert "unknown env 'spiral-7x7'" in proc.stderr and "RFRL_PLUGINS" in proc.stderr
    allowed = _run(site, "plugins", RFRL_PLUGINS="rfrl-example-plugin")
    assert "spiral-7x7" in allowed.stdout and "broken-env" not in allowed.stdout
    assert "maze-4x4" in allowed.stdout  # rfrl's own always load


def test_unknown_env_lists_close_matches(site: Path) -> None:
    proc = _run(site, "train", "spiral-7x8")
    assert proc.returncode == 2 and "did you mean 'spiral-7x7'" in proc.stderr
