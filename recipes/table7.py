"""Table 7 of the paper: block stacking, manual resets and training time against the recovery
limit N (0-4, 50 steps an episode) and the step limit (10, 20, 50, 100 at N = 3).

Protocol: Table 6's (ε 0.1, γ 0.9, α 0.2, 20 runs a cell, 200 episodes each), for MSR (the
paper's rows) and RFRL. Training time is robot time: total steps times the simulated seconds of
one JACO pick-and-place. Writes a figure of the resets against N and the step limit.

    python recipes/table7.py [--seeds 20] [--store rfrl-results.sqlite] [--out docs/results] [--track]
"""

from dataclasses import dataclass

from rfrl.cli.reproduce import reproduce
from rfrl.reproduce.recipe import ReproduceArgs, parse


@dataclass
class Args(ReproduceArgs):
    """The common reproduction arguments, with the paper's 20 runs a cell."""

    seeds: int = 20
    """runs a cell (the paper's 20 robot runs)"""


if __name__ == "__main__":
    args = parse(Args, description=__doc__)
    reproduce("table7", **vars(args))
