"""One sweep run's arguments: :class:`RunArgs`, what a sweep's ``parameters`` may set.

The same dataclass is parsed by ``recipes/train_run.py`` (the program a W&B agent calls) and
filled by ``rfrl sweep``, so a sweep file means the same thing run either way. ``parse``
reads the forms the W&B agent passes (``--key=value``, ``--flag=True``, ``--key=None``) as
well as ``--key value`` and hyphenated names.
"""

from __future__ import annotations

import argparse
import dataclasses
import typing
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from rfrl.experiment import RunSpec
from rfrl.reproduce.recipe import parse_bool

__all__ = ["RUN_FIELDS", "RunArgs", "parse_args"]


@dataclass(frozen=True)
class RunArgs:
    """The arguments of one run: the env, a :class:`~rfrl.experiment.RunSpec` and a budget.

    Attributes:
        env: a registered env (``maze-4x4``, ``maze-11x11``, ``blocks``, ...).
        method: ``standard``, ``fp``, ``msr`` or ``rfrl``.
        seed: the run's seed.
        history_length: ``N``, states kept for recovery.
        max_steps: step limit of an episode.
        epsilon: exploration rate ε.
        alpha: learning rate α.
        gamma: discount γ.
        slip: slip probability of the dynamics.
        episodes: the run's episode budget.
        total_steps: an optional step budget (the run ends with the episode reaching it).

    Raises:
        TypeError, ValueError: naming the argument, as :class:`~rfrl.experiment.RunSpec` does.

    Example:
        >>> args = RunArgs(env="maze-4x4", method="msr", seed=3, history_length=2)
        >>> args.spec().history_length, args.batch_key()
        (2, ('maze-4x4', 300, None))
        >>> RunArgs(episodes=0)
        Traceback (most recent call last):
        ...
        ValueError: episodes must be >= 1, got 0
    """

    env: str = "maze-4x4"
    method: str = "rfrl"
    seed: int = 0
    history_length: int = 3
    max_steps: int = 200
    epsilon: float = 0.1
    alpha: float = 0.5
    gamma: float = 0.9
    slip: float = 0.0
    episodes: int = 300
    total_steps: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.env, str) or not self.env:
            raise ValueError(f"env must be a non-empty env name, got {self.env!r}")
        for name in ("episodes", "total_steps"):
            value = getattr(self, name)
            if value is None and name == "total_steps":
                continue
            if isinstance(value, bool) or not isinstance(value, int):
                raise TypeError(f"{name} must be an integer, got {value!r}")
            if value < 1:
                raise ValueError(f"{name} must be >= 1, got {value}")
        for name in ("epsilon", "alpha", "gamma", "slip"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise TypeError(f"{name} must be a number, got {value!r}")
            object.__setattr__(self, name, float(value))  # 1 and 1.0 are one configuration
        self.spec()  # RunSpec checks the rest

    def spec(self) -> RunSpec:
        """The run's :class:`~rfrl.experiment.RunSpec`."""
        return RunSpec(
            method=self.method, seed=self.seed, history_length=self.history_length,
            max_steps=self.max_steps, epsilon=self.epsilon, alpha=self.alpha, gamma=self.gamma,
            slip=self.slip,
        )

    def batch_key(self) -> tuple[str, int, int | None]:
        """What runs batched in one vectorised env must share: env and budget."""
        return (self.env, self.episodes, self.total_steps)

    def store_config(self) -> dict[str, Any]:
        """The results store's key of the run (with :attr:`seed`).

        It is the configuration ``rfrl reproduce`` stores for the same run, so a sweep and a
        reproduction share the runs they have in common.
        """
        from rfrl.reproduce import experiments  # the reproduction's key, reused

        # block stacking results carry their own version (rfrl.reproduce.experiments)
        version = experiments.BLOCK_RESULTS_VERSION if self.env == "blocks" else experiments.RESULTS_VERSION
        cell = experiments.Cell(
            self.method, self.env, self.spec(), self.episodes, total_steps=self.total_steps, version=version
        )
        return cell.config()

    def config(self) -> dict[str, Any]:
        """The arguments as a plain dict (the W&B run config)."""
        return dataclasses.asdict(self)


#: The names a sweep's ``parameters`` may set, with their types.
RUN_FIELDS: dict[str, Any] = typing.get_type_hints(RunArgs)


def _optional(kind: type) -> Any:
    def convert(text: str) -> Any:
        return None if text.strip() in ("None", "null", "") else kind(text)

    convert.__name__ = f"{kind.__name__} or None"
    return convert


def parse_args(cls: type[Any], argv: Sequence[str] | None = None, *, description: str | None = None) -> Any:
    """Parses ``argv`` into the dataclass ``cls``.

    Every field ``some_name`` is ``--some_name`` and ``--some-name``, given as ``--x=v`` or
    ``--x v``; a bool is also ``--flag`` alone or ``--flag=True``/``False`` (W&B's form); an
    optional field (``int | None``) takes ``None`` as W&B writes a null value.

    Example:
        >>> parse_args(RunArgs, ["--history_length=5", "--total_steps=None", "--method", "msr"])
        RunArgs(env='maze-4x4', method='msr', seed=0, history_length=5, max_steps=200, epsilon=0.1, alpha=0.5, gamma=0.9, slip=0.0, episodes=300, total_steps=None)
    """
    parser = argparse.ArgumentParser(description=description, allow_abbrev=False)
    hints = typing.get_type_hints(cls)
    for field in dataclasses.fields(cls):
        flags = dict.fromkeys([f"--{field.name}", f"--{field.name.replace('_', '-')}"])
        kind = hints[field.name]
        default = field.default if field.default is not dataclasses.MISSING else None
        if kind is bool:
            parser.add_argument(*flags, dest=field.name, nargs="?", const=True, default=default, type=parse_bool)
            continue
        args = [a for a in typing.get_args(kind) if a is not type(None)]
        convert = _optional(args[0]) if args else kind
        parser.add_argument(*flags, dest=field.name, type=convert, default=default, help=f"default {default!r}")
    return cls(**vars(parser.parse_args(argv)))
