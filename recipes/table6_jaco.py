"""Table 6 of the paper on the simulated JACO arm: the four methods on ``jaco-blocks``.

Protocol: Table 6's (N = 3, 50 steps an episode, ε 0.1, γ 0.9, α 0.2, 20 runs a method, 200
episodes each) on the PyBullet JACO2 arm in its fast mode (blocks set kinematically on the
stack, the physics settling briefly), the paper's numbers beside. Needs PyBullet (rfrl[sim]).

    python recipes/table6_jaco.py [--seeds 20] [--store rfrl-results.sqlite] [--out docs/results] [--track]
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
    reproduce("table6-jaco", **vars(args))
