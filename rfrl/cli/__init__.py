"""The ``rfrl`` command line."""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from collections.abc import Sequence

from rfrl import __version__

__all__ = ["main"]

#: Subcommands, each a module ``rfrl.cli.NAME`` with ``add_parser(sub)`` and ``run(args)``.
COMMAND_NAMES: tuple[str, ...] = ("train", "reproduce", "render", "plugins", "sweep", "perception")
_COMMANDS = {name: importlib.import_module(f"rfrl.cli.{name}") for name in COMMAND_NAMES}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rfrl", description="Reset-free reinforcement learning on TorchRL."
    )
    parser.add_argument("--version", action="version", version=f"rfrl {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for module in _COMMANDS.values():
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``rfrl`` console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    # TorchRL logs INFO lines (replay-buffer storage, spec checks) to stdout: keep stdout for
    # rfrl's own output (one JSON document with --json)
    logging.getLogger("torchrl").setLevel(logging.WARNING)
    try:
        return int(_COMMANDS[args.command].run(args) or 0)
    except KeyboardInterrupt:
        print("rfrl: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `rfrl train ... | head`: the reader left, nothing to report
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - silence the flush at exit
        return 0
    except (ValueError, LookupError, OSError, ImportError) as err:
        print(f"rfrl {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
