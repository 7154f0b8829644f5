"""Tests for rfrl.stats: summarize and the Student-t critical values."""

from __future__ import annotations

import itertools
import math
import statistics

import pytest

from rfrl.stats import Summary, summarize, t_critical


def exact_t95(dof: int) -> float:
    """The exact two-sided 95% Student-t quantile (mpmath's regularized incomplete beta)."""
    mp = pytest.importorskip("mpmath")

    def upper_tail(t):
        return 0.5 * mp.betainc(dof / 2.0, 0.5, 0, dof / (dof + t * t), regularized=True) - 0.025

    return float(mp.findroot(upper_tail, 2.0))


def test_summarize_by_hand() -> None:
    s = summarize([1.0, 2.0, 3.0, 6.0])
    assert isinstance(s, Summary) and isinstance(s, tuple)
    assert s.mean == pytest.approx(3.0)
    assert s.std == pytest.approx(statistics.stdev([1, 2, 3, 6]))
    half = 3.182 * s.std / 2.0  # t(3) * std / sqrt(4)
    assert (s.low, s.high) == pytest.approx((3.0 - half, 3.0 + half))
    assert s.n == 4
    assert tuple(s) == (s.mean, s.std, s.low, s.high, s.n)


def test_summarize_single_value_has_zero_width() -> None:
    assert tuple(summarize([7.5])) == (7.5, 0.0, 7.5, 7.5, 1)


def test_summarize_constant_sample() -> None:
    s = summarize([2.0] * 5)
    assert (s.mean, s.std, s.low, s.high) == (2.0, 0.0, 2.0, 2.0)


def test_summarize_empty_raises() -> None:
    with pytest.raises(ValueError, match="empty"):
        summarize([])


def test_summarize_interval_is_symmetric_and_shrinks() -> None:
    small = summarize([0.0, 1.0] * 3)
    large = summarize([0.0, 1.0] * 30)
    for s in (small, large):
        assert s.mean - s.low == pytest.approx(s.high - s.mean)
    assert (large.high - large.low) < (small.high - small.low)


def test_summarize_many_values_uses_large_dof() -> None:
    values = [float(i % 7) for i in range(100)]
    s = summarize(values)
    half = t_critical(99) * statistics.stdev(values) / 10.0
    assert s.high - s.mean == pytest.approx(half)


@pytest.mark.parametrize(("dof", "value"), [(1, 12.706), (2, 4.303), (5, 2.571), (10, 2.228), (29, 2.045), (30, 2.042)])
def test_t_critical_table(dof: int, value: float) -> None:
    assert t_critical(dof) == value


def test_t_critical_table_is_exact_to_three_decimals() -> None:
    for dof in range(1, 31):
        assert t_critical(dof) == pytest.approx(exact_t95(dof), abs=5e-4), dof


def test_t_critical_beyond_table() -> None:
    for dof in (31, 35, 40, 50, 60, 100, 120, 500, 10_000):
        assert t_critical(dof) == pytest.approx(exact_t95(dof), abs=2.5e-3), dof
    assert t_critical(10**9) == pytest.approx(1.959964, abs=1e-6)


def test_t_critical_beyond_table_within_documented_1e4() -> None:
    for dof in range(31, 61):
        assert abs(t_critical(dof) - exact_t95(dof)) <= 1e-4, dof


def test_t_critical_decreases() -> None:
    values = [t_critical(d) for d in range(1, 300)]
    assert all(a > b for a, b in itertools.pairwise(values))
    assert all(v > 1.959964 for v in values)


@pytest.mark.parametrize("dof", [0, -1])
def test_t_critical_bad_dof(dof: int) -> None:
    with pytest.raises(ValueError, match="degrees of freedom"):
        t_critical(dof)


def test_summary_fields_are_read_only() -> None:
    s = summarize([1.0, 3.0])
    with pytest.raises(AttributeError):
        s.mean = 5.0  # type: ignore[misc]
    assert math.isfinite(s.low) and math.isfinite(s.high)
