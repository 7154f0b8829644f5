"""The jaco-blocks plugin: registered through the entry point, a clear error without PyBullet."""

from __future__ import annotations

import subprocess
import sys

from rfrl.envs.jaco import JacoBlocksEnv
from rfrl.envs.jaco.plugin import jaco_blocks
from rfrl.registry import ENV_GROUP, env_names, load, make_env


def test_registered_as_an_env_plugin():
    assert "jaco-blocks" in env_names()
    factory = load(ENV_GROUP, "jaco-blocks")
    assert factory is jaco_blocks
    assert (factory.default_max_steps, factory.default_alpha) == (50, 0.2)
    env = make_env("jaco-blocks", batch_size=2, mode="fast")
    try:
        assert isinstance(env, JacoBlocksEnv) and tuple(env.batch_size) == (2,) and env.mode == "fast"
    finally:
        env.close()


def test_without_pybullet_the_import_error_says_how_to_install():
    code = (
        "import sys; sys.modules['pybullet'] = None\n"
        "try:\n"
        "    import rfrl.envs.jaco.plugin\n"
        "except ImportError as err:\n"
        "    print(err)\n"
        "from rfrl.registry import ENV_GROUP, load\n"
        "try:\n"
        "    load(ENV_GROUP, 'jaco-blocks')\n"
        "except ImportError as err:\n"
        "    print(type(err).__name__, err)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    lines = out.stdout.strip().splitlines()
    assert len(lines) == 2, out.stdout + out.stderr
    assert "pip install rfrl[sim]" in lines[0]
    assert lines[1].startswith("PluginLoadError") and "pip install rfrl[sim]" in lines[1]
