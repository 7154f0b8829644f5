"""A W&B sweep file read and checked: :class:`SweepConfig` and :func:`load_sweep`.

The file is W&B's sweep configuration, unchanged, so ``wandb sweep FILE`` takes it too.
rfrl reads ``method`` (``grid`` or ``random``), ``parameters``, ``name``, ``project``,
``program``, ``command`` and ``run_cap``, and accepts W&B's other keys (``metric``,
``description``, ``entity``, ``early_terminate``, ...). Every parameter is an argument of
:class:`~rfrl.sweeps.RunArgs` (so of ``recipes/train_run.py``); its seeds are a ``seed``
parameter like any other. Errors name the file, line and key.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rfrl.sweeps.parameters import Parameter, SweepConfigError
from rfrl.sweeps.run_args import RUN_FIELDS, RunArgs
from rfrl.sweeps.yaml_lines import LineDict, YamlError, load_yaml

__all__ = ["COMMAND_MACROS", "DEFAULT_COMMAND", "SweepConfig", "load_sweep"]

#: W&B's top-level keys; rfrl uses the first seven, and checks the types of all it knows.
TOP_LEVEL_KEYS = (
    "method", "parameters", "name", "project", "program", "command", "run_cap",
    "description", "entity", "metric", "metrics", "early_terminate", "apiVersion", "kind",
    "controller", "job", "image_uri", "scheduler",
)
METHODS = ("grid", "random")
#: The macros the W&B agent expands in ``command``.
COMMAND_MACROS = (
    "env", "interpreter", "program", "args", "args_no_hyphens", "args_no_equals",
    "args_no_boolean_flags", "args_json", "args_json_file", "args_append_hydra", "args_override_hydra",
)
#: The command the W&B agent runs when a sweep gives none.
DEFAULT_COMMAND = ("${env}", "${interpreter}", "${program}", "${args}")
_MACRO = re.compile(r"^\$\{([a-z_]+)\}$")
_ENVVAR = re.compile(r"\$\{envvar:[A-Z0-9_]*\}")
_STRINGS = ("name", "project", "program", "description", "entity")


@dataclass(frozen=True)
class SweepConfig:
    """A checked sweep: its search method, parameters and what W&B needs to run it.

    Args:
        name: the sweep's name (``name:``, else the file's stem), the W&B group of its runs
            and the results store's experiment tag ``sweep:<name>``.
        method: ``"grid"`` or ``"random"``.
        parameters: the parameters by name, each an argument of :class:`~rfrl.sweeps.RunArgs`.
        source: the file read (named in error messages).
        project: the W&B project (``project:``, else ``"rfrl"``).
        program: the program the W&B agent runs.
        command: the W&B agent's command (None: W&B's default).
        run_cap: W&B's cap on the sweep's runs.
        raw: the whole file as loaded.

    Example:
        >>> sweep = SweepConfig.from_dict({
        ...     "method": "grid", "program": "recipes/train_run.py",
        ...     "parameters": {"env": {"value": "maze-4x4"}, "seed": {"values": [0, 1]}},
        ... })
        >>> sweep.method, sorted(sweep.parameters), sweep.name
        ('grid', ['env', 'seed'], 'sweep')
    """

    name: str
    method: str
    parameters: Mapping[str, Parameter]
    source: str = "<sweep>"
    project: str = "rfrl"
    program: str | None = None
    command: list[str] | None = None
    run_cap: int | None = None
    raw: Mapping[str, Any] = field(default_factory=dict, repr=False)

    @classmethod
    def from_dict(cls, doc: Any, *, source: str = "<sweep>", name: str = "sweep") -> SweepConfig:
        """Checks a loaded sweep document (a :class:`~rfrl.sweeps.yaml_lines.LineDict` gives lines).

        Keyword Args:
            source: the file, named in error messages.
            name: the sweep's name when the document has no ``name:``.

        Raises:
            SweepConfigError: ``"<source>:<line>: <key>: <problem>"``.
        """

        def line(mapping: Any, key: Any) -> int:
            return mapping.line_of(key) if isinstance(mapping, LineDict) else 0

        def fail(key: str, message: str, mapping: Any = doc) -> SweepConfigError:
            return SweepConfigError(f"{source}:{line(mapping, key.split('.')[-1])}: {key}: {message}")

        if not isinstance(doc, Mapping):
            raise SweepConfigError(f"{source}: a sweep file is a mapping of W&B sweep keys, got {type(doc).__name__}")
        for key in doc:
            if key not in TOP_LEVEL_KEYS:
                raise fail(str(key), f"not a W&B sweep key (choose from {', '.join(TOP_LEVEL_KEYS)})")
        for key in _STRINGS:
            if key in doc and not (isinstance(doc[key], str) and doc[key]):
                raise fail(key, f"must be a non-empty string, got {doc[key]!r}")
        if "method" not in doc:
            raise SweepConfigError(f"{source}: the sweep needs a method: ({' or '.join(METHODS)})")
        method = doc["method"]
        if method not in METHODS:
            hint = "; W&B's server runs bayes sweeps: wandb sweep FILE" if method in ("bayes", "custom") else ""
            raise fail("method", f"rfrl runs {' and '.join(METHODS)} sweeps, got {method!r}{hint}")
        run_cap = doc.get("run_cap")
        if run_cap is not None and (isinstance(run_cap, bool) or not isinstance(run_cap, int) or run_cap < 1):
            raise fail("run_cap", f"must be an integer >= 1, got {run_cap!r}")
        command = doc.get("command")
        if command is not None:
            command = _command(command, source, line(doc, "command"))
        raw_params = doc.get("parameters")
        if not isinstance(raw_params, Mapping) or not raw_params:
            raise fail("parameters", f"needs at least one parameter, got {raw_params!r}")
        parameters = {}
        for key, raw in raw_params.items():
            if key not in RUN_FIELDS:
                raise fail(
                    f"parameters.{key}", f"not an argument of recipes/train_run.py (choose from {', '.join(RUN_FIELDS)})",
                    raw_params,
                )
            parameter = Parameter.parse(key, raw, source=source, line=line(raw_params, key))
            _check_values(parameter)
            parameters[key] = parameter
        return cls(
            name=doc.get("name", name), method=method, parameters=parameters, source=source,
            project=doc.get("project", "rfrl"), program=doc.get("program"), command=command,
            run_cap=run_cap, raw=doc,
        )


def _command(command: Any, source: str, line: int) -> list[str]:
    """W&B's ``command`` list, its macros checked."""

    def fail(message: str, i: int) -> SweepConfigError:
        at = command.line_of(i) if hasattr(command, "line_of") else line
        return SweepConfigError(f"{source}:{at}: command[{i}]: {message}")

    if not isinstance(command, list) or not command:
        raise SweepConfigError(f"{source}:{line}: command: must be a non-empty list, got {command!r}")
    for i, item in enumerate(command):
        if not isinstance(item, (str, int, float)) or isinstance(item, bool):
            raise fail(f"must be a string, got {item!r}", i)
        match = _MACRO.match(str(item))
        if match and match.group(1) not in COMMAND_MACROS:
            raise fail(f"unknown macro {item!r} (W&B's: {', '.join('${' + m + '}' for m in COMMAND_MACROS)})", i)
        if "${" in str(item) and not match and not _ENVVAR.search(str(item)):
            raise fail(f"a macro must be a whole item, like ${{args}}, got {item!r}", i)
    return [str(item) for item in command]


def _check_values(parameter: Parameter) -> None:
    """Checks the parameter's listed values (or bounds) one by one, naming the bad one."""
    kind = RUN_FIELDS[parameter.name]
    integer = kind in (int, int | None)
    listed = parameter.distribution in ("constant", "categorical")
    if integer and not listed and not parameter.integral:
        raise parameter.error(
            f"{parameter.name} is an integer: use value:, values: of integers, int_uniform, or q_uniform "
            f"with an integer q (got a {parameter.distribution} distribution)",
            "distribution" if "distribution" in parameter.lines else None,
        )
    key = {"constant": "value", "categorical": "values"}.get(parameter.distribution, "min")
    for value in parameter.candidates():
        if kind is str and not isinstance(value, str):
            raise parameter.error(f"must be a string, got {value!r}", key)
        if kind is float and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise parameter.error(f"must be a number, got {value!r} (YAML reads 1e-3 as a string: write 1.0e-3)", key)
        try:
            RunArgs(**{parameter.name: value})
        except (TypeError, ValueError) as exc:
            raise parameter.error(str(exc), key) from None
        if parameter.name == "env":
            _check_env(parameter, value, key)


def _check_env(parameter: Parameter, name: str, key: str) -> None:
    from rfrl.registry import ENV_GROUP, load, names

    if name not in names(ENV_GROUP) and name.endswith(".txt"):
        if not Path(name).is_file():
            raise parameter.error(f"maze layout file {name!r} does not exist", key)
        return
    try:
        load(ENV_GROUP, name)
    except (LookupError, ImportError) as exc:
        raise parameter.error(str(exc), key) from None


def load_sweep(path: str | os.PathLike[str]) -> SweepConfig:
    """Reads and checks the sweep file at ``path``.

    Raises:
        FileNotFoundError: when there is no such file.
        SweepConfigError: for bad YAML or a bad key, naming the line.
    """
    file = Path(path)
    if not file.is_file():
        raise FileNotFoundError(f"no sweep file at {str(file)!r}")
    try:
        doc = load_yaml(file.read_text(encoding="utf-8"), source=str(file))
    except YamlError as exc:
        raise SweepConfigError(str(exc)) from None
    return SweepConfig.from_dict(doc, source=str(file), name=file.stem)
