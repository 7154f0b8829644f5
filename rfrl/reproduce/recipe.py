"""What the reproduction recipes in ``recipes/`` share: their arguments and how they parse.

Arguments are a plain dataclass; ``parse`` reads ``--name value`` and ``--name=value`` (the
form the W&B agent passes), booleans also as ``--flag``, ``--flag=True`` or ``--flag=false``.
"""

from __future__ import annotations

import argparse
import dataclasses
import typing
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeVar

__all__ = ["ReproduceArgs", "parse", "parse_bool"]

T = TypeVar("T")


@dataclass
class ReproduceArgs:
    """Arguments of every reproduction recipe."""

    seeds: int = 50
    """runs a cell (the paper's 50)"""
    store: str = "rfrl-results.sqlite"
    """the SQLite results store: finished runs are kept and not recomputed"""
    out: str = "docs/results"
    """where the Markdown tables and PNG figures go"""
    chunk: int | None = None
    """at most this many runs in one batched env (default: all of a batch)"""
    track: bool = False
    """log the experiment to W&B (offline when no API key is set)"""
    wandb_dir: str = "."
    """where W&B writes its run directories"""


def parse_bool(text: str) -> bool:
    """An argparse ``type`` for booleans: ``1/true/yes/on`` and ``0/false/no/off``, any case
    (the forms a shell user and W&B's agent write)."""
    lowered = text.strip().lower()
    if lowered in ("1", "true", "yes", "on"):
        return True
    if lowered in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected a boolean (true/false), got {text!r}")


def parse(cls: type[T], argv: Sequence[str] | None = None, *, description: str | None = None) -> T:
    """Parses ``argv`` into the dataclass ``cls`` (field docstrings are not needed: help shows
    the defaults)."""
    parser = argparse.ArgumentParser(description=description)
    hints = typing.get_type_hints(cls)
    for field in dataclasses.fields(cls):  # type: ignore[arg-type]
        flag = "--" + field.name.replace("_", "-")
        kind = hints[field.name]
        if kind is bool:
            parser.add_argument(flag, nargs="?", const=True, default=field.default, type=parse_bool)
            continue
        base = next((a for a in typing.get_args(kind) if a is not type(None)), kind)
        parser.add_argument(flag, type=base, default=field.default, help=f"default {field.default!r}")
    return cls(**vars(parser.parse_args(argv)))
