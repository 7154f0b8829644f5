"""Summary statistics over seeds: mean, sample standard deviation, 95% confidence interval."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Self

__all__ = ["Summary", "summarize", "t_critical"]

# two-sided 95% Student-t critical values for 1..30 degrees of freedom
_T95 = (
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
    2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
)


def t_critical(dof: int) -> float:
    """The two-sided 95% Student-t critical value for ``dof`` degrees of freedom."""
    if dof < 1:
        raise ValueError(f"degrees of freedom must be >= 1, got {dof}")
    if dof <= len(_T95):
        return _T95[dof - 1]
    # Cornish-Fisher expansion around the normal quantile: within 1e-4 beyond 30
    z = 1.959964
    return (
        z
        + (z**3 + z) / (4 * dof)
        + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * dof**2)
        + (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / (384 * dof**3)
    )


class Summary(tuple):
    """``(mean, std, ci_low, ci_high, n)`` of a sample."""

    __slots__ = ()

    def __new__(cls, mean: float, std: float, low: float, high: float, n: int) -> Self:
        return super().__new__(cls, (mean, std, low, high, n))

    mean = property(lambda self: self[0])
    std = property(lambda self: self[1])
    low = property(lambda self: self[2])
    high = property(lambda self: self[3])
    n = property(lambda self: self[4])


def summarize(values: Sequence[float]) -> Summary:
    """Mean, sample std and the 95% t-interval of the mean (a single value: zero width).

    Example:
        >>> s = summarize([1.0, 2.0, 3.0])
        >>> round(s.mean, 3), round(s.std, 3), round(s.low, 3), round(s.high, 3)
        (2.0, 1.0, -0.484, 4.484)
    """
    n = len(values)
    if n == 0:
        raise ValueError("cannot summarize an empty sample")
    mean = sum(values) / n
    if n == 1:
        return Summary(mean, 0.0, mean, mean, 1)
    std = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    half = t_critical(n - 1) * std / math.sqrt(n)
    return Summary(mean, std, mean - half, mean + half, n)
