"""Plugins found through entry points: envs, perception (failure predictors) and learners.

Three entry-point groups (:data:`GROUPS`): ``rfrl.envs`` (env factories: ``factory(*,
batch_size, **kwargs) -> EnvBase``), ``rfrl.perception`` (unsafe-action predictors) and
``rfrl.learners`` (learner classes). rfrl's own plugins register through exactly the same
groups as a third-party package's (see ``pyproject.toml``). A group is read on its first
lookup and an entry is imported only when it is asked for, so a plugin that fails to import
breaks only itself. ``RFRL_PLUGINS`` (a comma-separated list of distribution names) restricts
which distributions' plugins load; rfrl's own always do.
"""

from __future__ import annotations

import difflib
import os
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path
from typing import Any

__all__ = [
    "ENV_GROUP",
    "GROUPS",
    "LEARNER_GROUP",
    "PERCEPTION_GROUP",
    "PluginInfo",
    "PluginLoadError",
    "UnknownPluginError",
    "env_names",
    "load",
    "make_env",
    "names",
    "plugins",
    "register",
    "unregister",
]

ENV_GROUP = "rfrl.envs"
PERCEPTION_GROUP = "rfrl.perception"
LEARNER_GROUP = "rfrl.learners"
GROUPS: tuple[str, ...] = (ENV_GROUP, PERCEPTION_GROUP, LEARNER_GROUP)
#: The environment variable that restricts which distributions' plugins load.
ALLOW_VARIABLE = "RFRL_PLUGINS"
_OWN = "rfrl"

_cache: dict[str, dict[str, EntryPoint]] = {}
_extra: dict[str, dict[str, Callable[..., Any]]] = {}


class UnknownPluginError(LookupError):
    """A plugin name that no installed (or allowed) distribution registers."""


class PluginLoadError(ImportError):
    """A registered plugin whose module fails to import (the others keep working)."""


@dataclass(frozen=True)
class PluginInfo:
    """One registered plugin, as ``rfrl plugins`` lists it."""

    group: str
    name: str
    target: str
    distribution: str


def _distribution(ep: EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    return dist.metadata["Name"] if dist is not None else "?"


def _allowed() -> set[str] | None:
    raw = os.environ.get(ALLOW_VARIABLE, "").strip()
    if not raw:
        return None
    return {_OWN, *(part.strip() for part in raw.split(",") if part.strip())}


def _group(group: str) -> dict[str, EntryPoint]:
    allowed = _allowed()
    key = f"{group}|{sorted(allowed) if allowed else ''}"
    if key not in _cache:
        found: dict[str, EntryPoint] = {}
        for ep in entry_points(group=group):
            if allowed is None or _distribution(ep) in allowed:
                found.setdefault(ep.name, ep)
        _cache[key] = found
    return _cache[key]


def register(group: str, name: str, factory: Callable[..., Any]) -> None:
    """Registers ``factory`` under ``name`` in ``group`` for this process (tests, notebooks)."""
    _extra.setdefault(group, {})[name] = factory


def unregister(group: str, name: str) -> None:
    """Removes a name added with :func:`register`."""
    _extra.get(group, {}).pop(name, None)


def names(group: str) -> list[str]:
    """Every name registered in ``group``."""
    return sorted({*_group(group), *_extra.get(group, {})})


def plugins() -> list[PluginInfo]:
    """Every plugin of every group, with the distribution that registers it."""
    out = []
    for group in GROUPS:
        for name, ep in sorted(_group(group).items()):
            out.append(PluginInfo(group, name, ep.value, _distribution(ep)))
        for name, factory in sorted(_extra.get(group, {}).items()):
            target = f"{getattr(factory, '__module__', '?')}:{getattr(factory, '__qualname__', repr(factory))}"
            out.append(PluginInfo(group, name, target, "(registered in this process)"))
    return out


def load(group: str, name: str) -> Callable[..., Any]:
    """The object registered as ``name`` in ``group``.

    Raises:
        UnknownPluginError: no allowed distribution registers ``name`` (with close matches).
        PluginLoadError: the plugin is registered but its module fails to import.
    """
    extra = _extra.get(group, {})
    if name in extra:
        return extra[name]
    eps = _group(group)
    if name not in eps:
        known = names(group)
        close = difflib.get_close_matches(name, known, n=3)
        hint = f"; did you mean {', '.join(map(repr, close))}?" if close else ""
        kind = group.split(".")[-1]
        restricted = f" ({ALLOW_VARIABLE} restricts plugins to {sorted(_allowed() or [])})" if _allowed() else ""
        raise UnknownPluginError(
            f"unknown {kind.removesuffix('s')} {name!r}{hint} "
            f"(registered: {', '.join(known) or 'none'}){restricted}"
        )
    ep = eps[name]
    try:
        return ep.load()
    except Exception as err:  # a broken plugin must not take the others down
        raise PluginLoadError(
            f"plugin {name!r} ({group}, {ep.value}) from distribution {_distribution(ep)!r} "
            f"failed to import: {type(err).__name__}: {err}"
        ) from err


def env_names() -> list[str]:
    """Names of every registered env."""
    return names(ENV_GROUP)


def make_env(name: str, **kwargs: Any) -> Any:
    """Builds the env registered as ``name`` (a maze layout file path works too)."""
    if name not in names(ENV_GROUP) and Path(name).suffix == ".txt":
        from rfrl.envs.maze import MazeEnv

        if not Path(name).is_file():
            raise FileNotFoundError(f"maze layout file {name!r} does not exist")
        return MazeEnv(name, **kwargs)
    return load(ENV_GROUP, name)(**kwargs)
