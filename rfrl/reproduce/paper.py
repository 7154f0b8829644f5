"""The paper's reported numbers (means over 50 simulated or 20 real-robot runs), for
side-by-side tables.

Keys: ``(table, env, method) -> {metric: value}``. Metrics use rfrl's record names
(``resets``, ``failures``, ``episodes``, ``total_steps``). Figures 6 and 7 report no
numbers, only curves, so only their claims are checked. Table 7 (MSR on the real robot) is
keyed by its two parameters: :data:`PAPER_TABLE7` ``(N, max_steps) -> {metric: value}``,
with the total training time in hours as ``training_hours``.
"""

from __future__ import annotations

__all__ = ["PAPER", "PAPER_TABLE7"]

_M4, _M11, _BLOCKS = "maze-4x4", "maze-11x11", "blocks"

PAPER: dict[tuple[str, str, str], dict[str, float]] = {
    # Table 1: comparison with the reset policy of Eysenbach et al. (maze-4x4, N 3, 200 steps)
    ("table1", _M4, "reset-policy"): {"resets": 55, "total_steps": 6200},
    ("table1", _M4, "fp"): {"resets": 9, "total_steps": 1720},
    ("table1", _M4, "msr"): {"resets": 0, "total_steps": 1738},
    ("table1", _M4, "rfrl"): {"resets": 0, "total_steps": 1694},
    # Table 2: resets, episodes and total steps to converge
    ("table2", _M4, "standard"): {"resets": 33.5, "episodes": 243.0, "total_steps": 1796},
    ("table2", _M4, "fp"): {"resets": 9.0, "episodes": 217.6, "total_steps": 1720},
    ("table2", _M4, "msr"): {"resets": 0.0, "episodes": 211.8, "total_steps": 1738},
    ("table2", _M4, "rfrl"): {"resets": 0.0, "episodes": 207.8, "total_steps": 1694},
    ("table2", _M11, "standard"): {"resets": 345.5, "episodes": 524.0, "total_steps": 10610},
    ("table2", _M11, "fp"): {"resets": 95.1, "episodes": 327.6, "total_steps": 10658},
    ("table2", _M11, "msr"): {"resets": 0.9, "episodes": 234.2, "total_steps": 9887},
    ("table2", _M11, "rfrl"): {"resets": 0.7, "episodes": 235.0, "total_steps": 9709},
    # Table 3: total failures
    ("table3", _M4, "standard"): {"failures": 33.5},
    ("table3", _M4, "fp"): {"failures": 9.0},
    ("table3", _M4, "msr"): {"failures": 32.1},
    ("table3", _M4, "rfrl"): {"failures": 10.0},
    ("table3", _M11, "standard"): {"failures": 345.5},
    ("table3", _M11, "fp"): {"failures": 95.1},
    ("table3", _M11, "msr"): {"failures": 333.2},
    ("table3", _M11, "rfrl"): {"failures": 114.7},
    # Table 5: stochastic dynamics (0.8 intended, 0.1 each side)
    ("table5", _M4, "standard"): {"resets": 38.8, "failures": 38.8, "episodes": 284.6, "total_steps": 2156},
    ("table5", _M4, "fp"): {"resets": 10.0, "failures": 10.0, "episodes": 261.2, "total_steps": 2068},
    ("table5", _M4, "msr"): {"resets": 0.0, "failures": 37.8, "episodes": 256.3, "total_steps": 2059},
    ("table5", _M4, "rfrl"): {"resets": 0.0, "failures": 10.8, "episodes": 248.3, "total_steps": 2030},
    ("table5", _M11, "standard"): {"resets": 413.7, "failures": 413.7, "episodes": 620.9, "total_steps": 12584},
    ("table5", _M11, "fp"): {"resets": 108.4, "failures": 108.4, "episodes": 376.6, "total_steps": 12316},
    ("table5", _M11, "msr"): {"resets": 1.0, "failures": 382.1, "episodes": 265.2, "total_steps": 11580},
    ("table5", _M11, "rfrl"): {"resets": 0.9, "failures": 129.6, "episodes": 265.5, "total_steps": 11017},
    # Table 6: block stacking on the JACO arm, 20 runs, N 3, 50 steps an episode
    ("table6", _BLOCKS, "standard"): {"resets": 41.2, "failures": 41.2, "episodes": 157.0, "total_steps": 3824},
    ("table6", _BLOCKS, "fp"): {"resets": 11.6, "failures": 11.6, "episodes": 133.2, "total_steps": 2516},
    ("table6", _BLOCKS, "msr"): {"resets": 0.0, "failures": 39.8, "episodes": 124.3, "total_steps": 2681},
    ("table6", _BLOCKS, "rfrl"): {"resets": 0.0, "failures": 12.2, "episodes": 120.7, "total_steps": 2294},
}

#: Table 7: manual resets and total training time (hours) of block stacking, by ``(N, max
#: steps of an episode)``: N = 0..4 at 50 steps, then 10, 20, 50 and 100 steps at N = 3.
PAPER_TABLE7: dict[tuple[int, int], dict[str, float]] = {
    (0, 50): {"resets": 41.2, "training_hours": 5.5},
    (1, 50): {"resets": 22.5, "training_hours": 4.8},
    (2, 50): {"resets": 10.8, "training_hours": 4.4},
    (3, 50): {"resets": 0.0, "training_hours": 3.6},
    (4, 50): {"resets": 0.0, "training_hours": 3.9},
    (3, 10): {"resets": 28.4, "training_hours": 5.2},
    (3, 20): {"resets": 11.1, "training_hours": 4.5},
    (3, 100): {"resets": 0.0, "training_hours": 3.6},
}
