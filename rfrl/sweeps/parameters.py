"""A sweep parameter: :class:`Parameter`, one entry of a W&B sweep file's ``parameters``.

W&B's forms: ``value`` (a constant), ``values`` (categorical, with optional
``probabilities`` in random search), and ``distribution`` with its bounds. Without a
``distribution`` key, ``min``/``max`` mean ``int_uniform`` when both are integers, else
``uniform`` (as W&B infers). Grid search takes constants, categoricals, ``int_uniform``
(``min..max``, both included) and ``q_uniform`` (as W&B's grid: ``numpy.arange(min, max, q)``,
``max`` excluded).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rfrl.sweeps.yaml_lines import LineDict

__all__ = ["DISTRIBUTIONS", "GRID_DISTRIBUTIONS", "Parameter", "SweepConfigError"]


class SweepConfigError(ValueError):
    """A malformed sweep file; the message names the file, line and key."""


Sampler = Callable[[np.random.Generator, Mapping[str, Any]], Any]


def _q(value: float, spec: Mapping[str, Any]) -> float | int:
    q = spec.get("q", 1)
    out = float(np.round(value / q) * q)
    return round(out) if isinstance(q, int) and not isinstance(q, bool) else out


def _log(rng: np.random.Generator, low: float, high: float) -> float:
    return float(np.exp(rng.uniform(math.log(low), math.log(high))))


#: Every W&B distribution: its keys (required, optional with defaults) and a sampler.
DISTRIBUTIONS: dict[str, tuple[tuple[str, ...], dict[str, float], Sampler]] = {
    "constant": (("value",), {}, lambda rng, s: s["value"]),
    "categorical": (("values",), {}, lambda rng, s: s["values"][int(rng.choice(len(s["values"]), p=s.get("p")))]),
    "int_uniform": (("min", "max"), {}, lambda rng, s: int(rng.integers(s["min"], s["max"] + 1))),
    "uniform": (("min", "max"), {}, lambda rng, s: float(rng.uniform(s["min"], s["max"]))),
    "q_uniform": (("min", "max"), {"q": 1}, lambda rng, s: _q(rng.uniform(s["min"], s["max"]), s)),
    "log_uniform": (("min", "max"), {}, lambda rng, s: float(np.exp(rng.uniform(s["min"], s["max"])))),
    "log_uniform_values": (("min", "max"), {}, lambda rng, s: _log(rng, s["min"], s["max"])),
    "q_log_uniform": (("min", "max"), {"q": 1}, lambda rng, s: _q(np.exp(rng.uniform(s["min"], s["max"])), s)),
    "q_log_uniform_values": (("min", "max"), {"q": 1}, lambda rng, s: _q(_log(rng, s["min"], s["max"]), s)),
    "inv_log_uniform": (("min", "max"), {}, lambda rng, s: float(np.exp(-rng.uniform(s["min"], s["max"])))),
    "inv_log_uniform_values": (("min", "max"), {}, lambda rng, s: 1.0 / _log(rng, 1.0 / s["max"], 1.0 / s["min"])),
    "normal": ((), {"mu": 0.0, "sigma": 1.0}, lambda rng, s: float(rng.normal(s["mu"], s["sigma"]))),
    "q_normal": ((), {"mu": 0.0, "sigma": 1.0, "q": 1}, lambda rng, s: _q(rng.normal(s["mu"], s["sigma"]), s)),
    "log_normal": ((), {"mu": 0.0, "sigma": 1.0}, lambda rng, s: float(rng.lognormal(s["mu"], s["sigma"]))),
    "q_log_normal": ((), {"mu": 0.0, "sigma": 1.0, "q": 1}, lambda rng, s: _q(rng.lognormal(s["mu"], s["sigma"]), s)),
    "beta": ((), {"a": 1.0, "b": 1.0}, lambda rng, s: float(rng.beta(s["a"], s["b"]))),
    "q_beta": ((), {"a": 1.0, "b": 1.0, "q": 1}, lambda rng, s: _q(rng.beta(s["a"], s["b"]), s)),
}
#: The distributions a grid search enumerates.
GRID_DISTRIBUTIONS = ("constant", "categorical", "int_uniform", "q_uniform")
_INTEGER_OUTPUT = ("int_uniform",)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


@dataclass(frozen=True)
class Parameter:
    """One parameter of a sweep: a constant, a list of values or a distribution.

    Args:
        name: the parameter's name.
        distribution: a key of :data:`DISTRIBUTIONS`.
        spec: the distribution's keys (``value``, ``values``, ``min``, ``max``, ``q``, ...),
            defaults filled in; categorical probabilities are normalised into ``p``.
        source: the sweep file, named in errors.
        lines: the line of each key of the parameter (``""``: of its name).

    Example:
        >>> p = Parameter.parse("max_steps", {"distribution": "q_uniform", "min": 100, "max": 1000, "q": 100})
        >>> p.grid()
        [100, 200, 300, 400, 500, 600, 700, 800, 900]
        >>> rng = np.random.default_rng(0)
        >>> Parameter.parse("alpha", {"distribution": "log_uniform_values", "min": 0.01, "max": 1.0}).sample(rng) < 1
        True
        >>> Parameter.parse("seed", {"min": 0, "max": 2}).grid()
        [0, 1, 2]
    """

    name: str
    distribution: str
    spec: Mapping[str, Any]
    source: str = "<sweep>"
    lines: Mapping[str, int] = field(default_factory=dict)

    def error(self, message: str, key: str | None = None) -> SweepConfigError:
        """A :class:`SweepConfigError` naming the file, the line of ``key`` and the parameter."""
        line = self.lines.get(key or "", self.lines.get("", 0))
        dotted = f"parameters.{self.name}" + (f".{key}" if key else "")
        return SweepConfigError(f"{self.source}:{line}: {dotted}: {message}")

    @classmethod
    def parse(cls, name: str, raw: Any, *, source: str = "<sweep>", line: int = 0) -> Parameter:
        """Reads the W&B form ``raw`` (a mapping) of parameter ``name``.

        Args:
            name: the parameter's name.
            raw: the parameter's mapping from the sweep file.

        Keyword Args:
            source: the file, named in error messages.
            line: the line of the parameter's name.

        Raises:
            SweepConfigError: naming the parameter and the key that is wrong.
        """
        lines = {"": line}
        if isinstance(raw, LineDict):
            lines.update({str(k): raw.line_of(k) for k in raw})
        this = cls(name, "constant", {}, source, lines)

        def fail(message: str, key: str | None = None) -> SweepConfigError:
            return this.error(message, key)

        if not isinstance(raw, Mapping):
            raise fail(f"a parameter must be a mapping (value:, values: or distribution:), got {raw!r}")
        if "parameters" in raw:
            raise fail("nested parameters are not supported: rfrl's run arguments are flat", "parameters")
        known = {"distribution", "probabilities", "parameters"} | {k for d in DISTRIBUTIONS.values() for k in (*d[0], *d[1])}
        for key in raw:
            if key not in known:
                raise fail(f"not a key of a W&B parameter (choose from {', '.join(sorted(known - {'parameters'}))})", str(key))
        distribution = raw.get("distribution")
        if distribution is None:
            if "value" in raw:
                distribution = "constant"
            elif "values" in raw:
                distribution = "categorical"
            elif "min" in raw and "max" in raw:
                distribution = "int_uniform" if _is_int(raw["min"]) and _is_int(raw["max"]) else "uniform"
            else:
                raise fail("needs value:, values:, or min: and max: (or a distribution:)")
        if distribution == "categorical_w_probabilities":
            distribution = "categorical"
        if distribution not in DISTRIBUTIONS:
            raise fail(f"unknown distribution {distribution!r}; choose from {', '.join(DISTRIBUTIONS)}", "distribution")
        required, optional, _ = DISTRIBUTIONS[distribution]
        allowed = {"distribution", *required, *optional} | ({"probabilities"} if distribution == "categorical" else set())
        for key in raw:
            if key not in allowed:
                raise fail(f"not a key of a {distribution} parameter (it takes {', '.join(sorted(allowed))})", str(key))
        for key in required:
            if key not in raw:
                raise fail(f"a {distribution} parameter needs {key}:")
        spec = {**optional, **{k: v for k, v in raw.items() if k != "distribution"}}
        for key in (*optional, "min", "max"):
            if key in spec and not _is_number(spec[key]):
                raise fail(f"must be a number, got {spec[key]!r}", key)
        if "q" in spec and spec["q"] <= 0:
            raise fail(f"must be > 0, got {spec['q']}", "q")
        if "sigma" in spec and spec["sigma"] < 0:
            raise fail(f"must be >= 0, got {spec['sigma']}", "sigma")
        if "min" in spec:
            if spec["min"] > spec["max"]:
                raise fail(f"min {spec['min']} is above max {spec['max']}", "min")
            if distribution == "int_uniform" and not (_is_int(spec["min"]) and _is_int(spec["max"])):
                raise fail(f"int_uniform needs integer min and max, got {spec['min']!r} and {spec['max']!r}", "min")
            if distribution.endswith("_values") and spec["min"] <= 0:
                raise fail(f"{distribution} needs min > 0, got {spec['min']}", "min")
        if distribution == "categorical":
            values = spec["values"]
            if not isinstance(values, list) or not values:
                raise fail(f"must be a non-empty list, got {values!r}", "values")
            probabilities = spec.pop("probabilities", None)
            if probabilities is not None:
                if not isinstance(probabilities, list) or len(probabilities) != len(values):
                    raise fail(f"needs one probability for each of the {len(values)} values", "probabilities")
                if not all(_is_number(p) and p >= 0 for p in probabilities) or sum(probabilities) <= 0:
                    raise fail(f"must be numbers >= 0 with a positive sum, got {probabilities}", "probabilities")
                total = math.fsum(probabilities)
                spec["p"] = [p / total for p in probabilities]
        return cls(name, distribution, spec, source, lines)

    @property
    def integral(self) -> bool:
        """Whether every value this parameter yields is an integer."""
        if self.distribution == "constant":
            return _is_int(self.spec["value"])
        if self.distribution == "categorical":
            return all(_is_int(v) for v in self.spec["values"])
        if self.distribution in _INTEGER_OUTPUT:
            return True
        return self.distribution.startswith("q_") and _is_int(self.spec.get("q"))

    def candidates(self) -> list[Any]:
        """Values worth checking before a sweep starts: every listed value, or the bounds."""
        if self.distribution == "constant":
            return [self.spec["value"]]
        if self.distribution == "categorical":
            return list(self.spec["values"])
        if self.distribution in ("uniform", "int_uniform", "log_uniform_values", "inv_log_uniform_values"):
            return [self.spec["min"], self.spec["max"]]
        return []

    def grid(self) -> list[Any]:
        """The values a grid search enumerates, in order.

        Raises:
            SweepConfigError: for a distribution a grid cannot enumerate, or categorical
                probabilities (W&B refuses both).
        """
        d, s = self.distribution, self.spec
        if d == "constant":
            return [s["value"]]
        if d == "categorical":
            if "p" in s:
                raise self.error("not allowed in a grid search", "probabilities")
            return list(s["values"])
        if d == "int_uniform":
            return list(range(s["min"], s["max"] + 1))
        if d == "q_uniform":
            values = np.arange(s["min"], s["max"], s["q"]).tolist()
            return [int(v) for v in values] if self.integral and _is_int(s["min"]) else values
        raise self.error(
            f"a grid search cannot enumerate a {d} distribution (use values:, value:, int_uniform or "
            "q_uniform, or method: random)",
            "distribution" if "distribution" in self.lines else None,
        )

    def sample(self, rng: np.random.Generator) -> Any:
        """One value drawn with ``rng``."""
        return DISTRIBUTIONS[self.distribution][2](rng, self.spec)
