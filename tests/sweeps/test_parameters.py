"""Sweep parameters: W&B's forms, grid enumeration, sampling, and errors that name the key."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rfrl.sweeps.parameters import DISTRIBUTIONS, Parameter, SweepConfigError
from rfrl.sweeps.yaml_lines import load_yaml


def test_forms_without_a_distribution_key_are_inferred_as_wandb_does() -> None:
    assert Parameter.parse("seed", {"value": 3}).distribution == "constant"
    assert Parameter.parse("seed", {"values": [1, 2]}).distribution == "categorical"
    assert Parameter.parse("seed", {"min": 0, "max": 4}).distribution == "int_uniform"
    assert Parameter.parse("alpha", {"min": 0.1, "max": 1}).distribution == "uniform"


def test_grid_values() -> None:
    assert Parameter.parse("seed", {"distribution": "int_uniform", "min": 3, "max": 6}).grid() == [3, 4, 5, 6]
    # W&B's grid enumerates q_uniform as numpy.arange(min, max, q): max is left out
    steps = Parameter.parse("max_steps", {"distribution": "q_uniform", "min": 100, "max": 500, "q": 100})
    assert steps.grid() == [100, 200, 300, 400] and all(isinstance(v, int) for v in steps.grid())
    assert Parameter.parse("env", {"value": "maze-4x4"}).grid() == ["maze-4x4"]
    assert Parameter.parse("seed", {"values": [5, 1, 5]}).grid() == [5, 1, 5]


@pytest.mark.parametrize(
    ("raw", "low", "high"),
    [
        ({"distribution": "uniform", "min": 0.1, "max": 0.3}, 0.1, 0.3),
        ({"distribution": "int_uniform", "min": 2, "max": 4}, 2, 4),
        ({"distribution": "log_uniform_values", "min": 0.001, "max": 0.1}, 0.001, 0.1),
        ({"distribution": "inv_log_uniform_values", "min": 0.01, "max": 1.0}, 0.01, 1.0),
        ({"distribution": "q_uniform", "min": 0.0, "max": 1.0, "q": 0.25}, 0.0, 1.0),
        ({"distribution": "q_log_uniform_values", "min": 1, "max": 1000, "q": 10}, 0, 1000),
        ({"distribution": "log_uniform", "min": -3.0, "max": 0.0}, math.exp(-3), 1.0),
        ({"distribution": "beta", "a": 2.0, "b": 5.0}, 0.0, 1.0),
    ],
)
def test_samples_stay_in_their_support(raw: dict, low: float, high: float) -> None:
    p = Parameter.parse("x", raw)
    rng = np.random.default_rng(1)
    draws = [p.sample(rng) for _ in range(2000)]
    assert min(draws) >= low - 1e-12 and max(draws) <= high + 1e-12
    assert len(set(draws)) > 1


def test_log_uniform_values_is_uniform_in_log_space() -> None:
    p = Parameter.parse("alpha", {"distribution": "log_uniform_values", "min": 1e-4, "max": 1.0})
    rng = np.random.default_rng(0)
    logs = np.log10([p.sample(rng) for _ in range(4000)])
    assert abs(float(np.mean(logs < -2)) - 0.5) < 0.04  # half the mass below the geometric middle


def test_quantised_draws_are_multiples_of_q() -> None:
    rng = np.random.default_rng(0)
    ints = Parameter.parse("max_steps", {"distribution": "q_uniform", "min": 100, "max": 1000, "q": 100})
    draws = {ints.sample(rng) for _ in range(500)}
    assert draws <= set(range(100, 1001, 100)) and all(isinstance(v, int) for v in draws)
    assert ints.integral


def test_categorical_probabilities() -> None:
    p = Parameter.parse("method", {"values": ["msr", "rfrl"], "probabilities": [1, 3]})
    rng = np.random.default_rng(0)
    share = np.mean([p.sample(rng) == "rfrl" for _ in range(4000)])
    assert abs(share - 0.75) < 0.03
    with pytest.raises(SweepConfigError, match="probabilities: not allowed in a grid search"):
        p.grid()


@settings(max_examples=50, deadline=None)
@given(low=st.integers(-50, 50), width=st.integers(0, 50), seed=st.integers(0, 2**32 - 1))
def test_int_uniform_is_inclusive_both_ways(low: int, width: int, seed: int) -> None:
    p = Parameter.parse("seed", {"min": low, "max": low + width})
    assert p.grid() == list(range(low, low + width + 1))
    assert low <= p.sample(np.random.default_rng(seed)) <= low + width


def test_every_wandb_distribution_is_known() -> None:
    assert {"constant", "categorical", "uniform", "int_uniform", "q_uniform", "log_uniform_values"} <= set(DISTRIBUTIONS)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("alpha:\n  distribution: unifrom\n  min: 0.1\n  max: 0.5\n", r"s.yaml:2: parameters.alpha.distribution: unknown distribution 'unifrom'"),
        ("alpha:\n  distribution: uniform\n  min: 0.1\n  maxx: 0.5\n", r"s.yaml:4: parameters.alpha.maxx: not a key of a W&B parameter"),
        ("alpha:\n  distribution: uniform\n  min: 0.1\n  max: 0.5\n  q: 0.1\n", r"s.yaml:5: parameters.alpha.q: not a key of a uniform parameter"),
        ("alpha:\n  min: 0.5\n  max: 0.1\n", r"s.yaml:2: parameters.alpha.min: min 0.5 is above max 0.1"),
        ("alpha:\n  distribution: log_uniform_values\n  min: 0\n  max: 1\n", r"s.yaml:3: parameters.alpha.min: log_uniform_values needs min > 0"),
        ("alpha:\n  values: []\n", r"s.yaml:2: parameters.alpha.values: must be a non-empty list"),
        ("alpha:\n  distribution: uniform\n  min: low\n  max: 1\n", r"s.yaml:3: parameters.alpha.min: must be a number"),
        ("alpha: 0.5\n", r"s.yaml:1: parameters.alpha: a parameter must be a mapping"),
        ("alpha:\n  parameters:\n    x: {value: 1}\n", r"s.yaml:2: parameters.alpha.parameters: nested parameters"),
        ("alpha:\n  distribution: normal\n  sigma: -1\n", r"s.yaml:3: parameters.alpha.sigma: must be >= 0"),
    ],
)
def test_errors_name_file_line_and_key(text: str, message: str) -> None:
    doc = load_yaml(text)
    name = next(iter(doc))
    with pytest.raises(SweepConfigError, match=message):
        Parameter.parse(name, doc[name], source="s.yaml", line=doc.line_of(name))


def test_grid_refuses_continuous_distributions() -> None:
    doc = load_yaml("alpha:\n  distribution: uniform\n  min: 0.1\n  max: 0.5\n")
    p = Parameter.parse("alpha", doc["alpha"], source="s.yaml", line=1)
    with pytest.raises(SweepConfigError, match=r"s.yaml:2: parameters.alpha.distribution: a grid search cannot enumerate a uniform"):
        p.grid()
