"""The paper's experiments as data: cells (env, method, settings) run over 50 (mazes) or 20
(block stacking) seeds.

Every experiment is a list of :class:`Cell` s. A cell is one configuration; its runs are the
seeds ``0..seeds-1``. Two experiments that share a configuration share its runs in the
results store (Table 1 is Table 2's 4x4 half plus the reset-policy baseline; Table 3 reports
Table 2's failures; Figures 6 and 7 are two views of one N x step-limit grid; Table 7's
MSR at N = 3 and 50 steps is Table 6's MSR row).

Choices where the paper is silent are in :data:`CHOICES` (mazes) and :data:`BLOCK_CHOICES`
(block stacking), printed with every table.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from rfrl.experiment import RunSpec

__all__ = [
    "BLOCK_CHOICES", "BLOCK_RESULTS_VERSION", "CHOICES", "EXPERIMENTS", "RESULTS_VERSION", "TABLE7_N", "TABLE7_STEPS", "Cell", "Experiment",
    "get_experiment",
]

#: Bumped whenever a change alters the numbers a configuration produces, so stored results
#: from an older rfrl are not mixed with new ones.
RESULTS_VERSION = 2
#: The same for the block-stacking cells (Tables 6-7), bumped on its own so that a change that
#: only alters block results leaves the maze results in the store valid.
BLOCK_RESULTS_VERSION = 2

METHODS = ("standard", "fp", "msr", "rfrl")
MAZES = ("maze-4x4", "maze-11x11")
MAX_STEPS = {"maze-4x4": 200, "maze-11x11": 1000}
EPISODES = {"maze-4x4": 300, "maze-11x11": 600}
EPISODES_SLIP = {"maze-4x4": 500, "maze-11x11": 1000}
GRID_N = tuple(range(1, 8))
GRID_STEPS = tuple(range(100, 1001, 100))
GRID_EPISODES = {"maze-4x4": 150, "maze-11x11": 300}
#: step budgets of a run (its budget ends with the episode that reaches them), where
#: episodes alone would let a few stuck runs hold the whole batch
STEPS_SLIP = {"maze-4x4": 15_000, "maze-11x11": 30_000}
STEPS_GRID = {"maze-4x4": 10_000, "maze-11x11": 20_000}

CHOICES: dict[str, str] = {
    "max_steps": "200 steps an episode on maze-4x4 (Table 1's limit) and 1000 on maze-11x11 "
    "(the paper gives none for its 11x11 tables; 1000 is Figure 7's largest)",
    "budget": "300 episodes a run on maze-4x4 and 600 on maze-11x11; with slips 500 and 1000 "
    "episodes or 15,000 and 30,000 steps, whichever comes first; the Figure 6-7 grid 150 and 300 "
    "episodes or 10,000 and 20,000 steps; every run plays its whole budget",
    "N": "N = 3 in every table (as the paper's Table 1 states for its methods)",
    "seeds": "50 runs a cell, seeds 0-49, the same seeds for every method",
    "convergence": "converged at episode e = the first of 5 consecutive episodes after each of "
    "which the greedy policy (masked where the method masks) walks the slip-free maze on a "
    "shortest path; with slips, its exact expected return is within 0.02 of the optimum. "
    "Resets, failures, episodes and total steps count up to e (the budget if never converged)",
    "reset-policy": "the reset-policy row (Eysenbach et al. 2018) is rfrl's tabular Leave No "
    "Trace, measured on the same maze and budget (rfrl/baselines/leave_no_trace.py)",
}


@dataclass(frozen=True)
class Cell:
    """One configuration of an experiment.

    Attributes:
        label: the method's name in tables (``standard``, ``fp``, ``msr``, ``rfrl`` or
            ``reset-policy``).
        env: the env name.
        spec: the run settings (its seed is replaced by each run's seed).
        episodes: the episode budget of each run.
        kind: ``"tabular"`` (rfrl's pipeline) or ``"leave-no-trace"`` (the baseline).
        total_steps: an optional step budget of each run (its budget ends with the episode
            that reaches it).
        version: the results version of the cell's family (:data:`RESULTS_VERSION` for the
            mazes, :data:`BLOCK_RESULTS_VERSION` for block stacking).
    """

    label: str
    env: str
    spec: RunSpec
    episodes: int
    kind: str = "tabular"
    total_steps: int | None = None
    version: int = RESULTS_VERSION

    def config(self) -> dict[str, Any]:
        """What determines the cell's numbers (the results store's key, with the seed)."""
        spec = {k: v for k, v in self.spec.config().items() if k != "seed"}
        if self.kind != "tabular":
            spec["method"] = self.label
        return {
            "version": self.version,
            "kind": self.kind,
            "env": self.env,
            "episodes": self.episodes,
            "total_steps_budget": self.total_steps,
            "converge_k": 5,
            **spec,
        }


@dataclass(frozen=True)
class Experiment:
    """A reproduction target: a table or figure of the paper.

    Attributes:
        name: what ``rfrl reproduce`` calls it.
        title: the report's heading.
        cells: its configurations.
        metrics: the record fields of its table (empty for the grids of Figures 6-7 and Table 7).
        parts: the experiments a combined target (``maze-all``) reports.
        seeds: runs a cell (the paper's: 50 simulated, 20 real-robot runs).
        family: ``"maze"`` or ``"blocks"`` (which choices and report layout apply).
        paper: the paper table whose numbers go beside the cells (default: ``name``).
    """

    name: str
    title: str
    cells: tuple[Cell, ...]
    metrics: tuple[str, ...] = ()
    parts: tuple[str, ...] = field(default_factory=tuple)
    seeds: int = 50
    family: str = "maze"
    paper: str = ""

    @property
    def paper_table(self) -> str:
        """The key of the paper's numbers in :data:`~rfrl.reproduce.paper.PAPER`."""
        return self.paper or self.name


def _methods(env: str, *, methods: tuple[str, ...] = METHODS, slip: float = 0.0) -> tuple[Cell, ...]:
    episodes = (EPISODES_SLIP if slip else EPISODES)[env]
    steps = STEPS_SLIP[env] if slip else None
    return tuple(
        Cell(m, env, RunSpec(m, history_length=3, max_steps=MAX_STEPS[env], slip=slip), episodes, total_steps=steps)
        for m in methods
    )


def _grid(env: str) -> tuple[Cell, ...]:
    return tuple(
        Cell("msr", env, RunSpec("msr", history_length=n, max_steps=steps), GRID_EPISODES[env], total_steps=STEPS_GRID[env])
        for n in GRID_N
        for steps in GRID_STEPS
    )


_TABLE1 = (
    Cell("reset-policy", "maze-4x4", RunSpec("standard", max_steps=200), EPISODES["maze-4x4"], kind="leave-no-trace"),
    *_methods("maze-4x4", methods=("fp", "msr", "rfrl")),
)

EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (
        Experiment("table1", "Table 1: comparison with the reset policy (maze-4x4)", _TABLE1, ("resets", "total_steps")),
        Experiment(
            "table2", "Table 2: resets, episodes and total steps to converge",
            _methods("maze-4x4") + _methods("maze-11x11"), ("resets", "episodes", "total_steps"),
        ),
        Experiment(
            "table3", "Table 3: total failures", _methods("maze-4x4") + _methods("maze-11x11"), ("failures",),
        ),
        Experiment(
            "table5", "Table 5: stochastic dynamics (0.8 intended, 0.1 each side)",
            _methods("maze-4x4", slip=0.2) + _methods("maze-11x11", slip=0.2),
            ("resets", "failures", "episodes", "total_steps"),
        ),
        Experiment("fig6", "Figure 6: manual resets against the recovery limit N (MSR)", _grid("maze-4x4") + _grid("maze-11x11")),
        Experiment("fig7", "Figure 7: manual resets against the step limit of an episode (MSR)", _grid("maze-4x4") + _grid("maze-11x11")),
    )
}
# -- block stacking (Tables 6-7) --------------------------------------------------------------
BLOCK_SEEDS = 20
BLOCK_EPISODES = 200
BLOCK_MAX_STEPS = 50
BLOCK_ALPHA = 0.2
TABLE7_N = (0, 1, 2, 3, 4)
TABLE7_STEPS = (10, 20, 50, 100)
TABLE7_METHODS = ("msr", "rfrl")

BLOCK_CHOICES: dict[str, str] = {
    "env": "`blocks` is the symbolic task (the paper's rules, no arm): one pick-and-place is one "
    "step, a recovery of d states costs d steps (d placements reversed); a failure leaves the "
    "stack as it was before the falling block",
    "budget": f"{BLOCK_EPISODES} episodes a run (the paper gives none; its largest count is 157 "
    "episodes, and every run converges well within it); every run plays its whole budget",
    "seeds": f"{BLOCK_SEEDS} runs a cell, seeds 0-{BLOCK_SEEDS - 1} (the paper's 20 real-robot runs), "
    "the same seeds for every method",
    "hyper-parameters": f"ε 0.1, γ 0.9, α {BLOCK_ALPHA}, {BLOCK_MAX_STEPS} steps an episode and "
    "N = 3 unless Table 7 varies them (the paper's)",
    "table7-method": "Table 7 varies N and the step limit of MSR: its N = 0 row (41.2 resets, "
    "5.5 h) is Table 6's standard Q-learning (41.2), which is MSR without recovery, while RFRL "
    "without recovery would be FP (11.6); and its N = 1 story (the robot keeps stacking D on "
    "A-C-B) is MSR's, whose exploration is not masked. The text says 'on RFRL', so RFRL's "
    "numbers are measured too, without paper values",
    "training-time": "Table 7's total training time is robot time: total steps (placements and "
    "recovery moves) times the simulated seconds of one full pick-and-place of the JACO arm "
    "(rfrl.envs.jaco.timing.PICK_AND_PLACE_SECONDS); manual resets take a person's time and are "
    "not included. The wall time of the symbolic runs is printed below each report",
    "convergence": "converged at episode e = the first of 5 consecutive episodes after each of "
    "which the greedy policy (masked where the method masks) stacks A-B-C-D from the empty "
    "target in 4 placements, with a unique best Q-value at each of them (strict ties: with "
    "ties to the lowest block, A, B, C, D being actions 0-3, an untrained Q-table would "
    "stack the goal at once); counts run up to e (the budget if never)",
}


def _blocks(env: str = "blocks", *, methods: tuple[str, ...] = METHODS, n: int = 3,
            max_steps: int = BLOCK_MAX_STEPS, episodes: int = BLOCK_EPISODES) -> tuple[Cell, ...]:
    return tuple(
        Cell(m, env, RunSpec(m, history_length=n, max_steps=max_steps, alpha=BLOCK_ALPHA), episodes,
             version=BLOCK_RESULTS_VERSION)
        for m in methods
    )


def _table7(env: str = "blocks") -> tuple[Cell, ...]:
    """N = 0..4 at 50 steps, then the step limits at N = 3 (its 50-step cell is shared)."""
    by_n = tuple(c for n in TABLE7_N for c in _blocks(env, methods=TABLE7_METHODS, n=n))
    by_steps = tuple(
        c for steps in TABLE7_STEPS if steps != BLOCK_MAX_STEPS
        for c in _blocks(env, methods=TABLE7_METHODS, max_steps=steps)
    )
    return by_n + by_steps


EXPERIMENTS["maze-all"] = Experiment(
    "maze-all", "All maze experiments", tuple(c for e in list(EXPERIMENTS.values()) for c in e.cells),
    parts=("table1", "table2", "table3", "table5", "fig6", "fig7"),
)
TABLE6_METRICS = ("resets", "failures", "episodes", "total_steps")
EXPERIMENTS["table6"] = Experiment(
    "table6", "Table 6: block stacking, four methods (symbolic blocks env)", _blocks(),
    TABLE6_METRICS, seeds=BLOCK_SEEDS, family="blocks",
)
EXPERIMENTS["table7"] = Experiment(
    "table7", "Table 7: block stacking, manual resets and training time against N and the step limit",
    _table7(), seeds=BLOCK_SEEDS, family="blocks",
)
EXPERIMENTS["table6-jaco"] = Experiment(
    "table6-jaco", "Table 6 again on the simulated JACO arm (jaco-blocks, PyBullet, fast mode)",
    _blocks("jaco-blocks"), TABLE6_METRICS, seeds=BLOCK_SEEDS, family="blocks", paper="table6",
)


def get_experiment(name: str) -> Experiment:
    """The experiment called ``name``; a clear error with the choices otherwise."""
    try:
        return EXPERIMENTS[name]
    except KeyError:
        raise ValueError(f"unknown experiment {name!r}: choose from {', '.join(EXPERIMENTS)}") from None
