"""Table 6 of the paper: block stacking with the four methods (the symbolic blocks env).

Protocol: the rules of section 4.3 (A at the bottom; D above C; D above B, not on it), rewards
goal +1, fall -1, else 0; N = 3, 50 steps an episode, ε 0.1, γ 0.9, α 0.2, 20 runs a method
(the paper's 20 robot runs), 200 episodes each. Writes learning curves too.

    python recipes/table6.py [--seeds 20] [--store rfrl-results.sqlite] [--out docs/results] [--track]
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
    reproduce("table6", **vars(args))
