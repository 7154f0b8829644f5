"""Table 4 of the paper: fp and rfrl with the few-shot failure predictor on both known mazes.

Protocol: the mazes of Table 2 (200 and 1000 steps an episode, 300 and 600 episodes, N = 3,
ε 0.1, α 0.5, γ 0.9), 50 runs a cell, with the shipped relation network predicting the unsafe
actions from the four views of each cell of a PyBullet scene of the maze (obstacles hold objects
of the five test categories).

    python recipes/table4.py [--seeds=50] [--out=docs/results]
"""

from dataclasses import dataclass

from rfrl.perception.table4 import write_table4
from rfrl.reproduce.recipe import parse


@dataclass
class Args:
    """Table 4's arguments."""

    seeds: int = 50
    """runs a cell"""
    out: str = "docs/results"
    """where table4.md goes"""


if __name__ == "__main__":
    args = parse(Args, description=__doc__)
    path, _ = write_table4(args.out, runs=args.seeds, command=f"python recipes/table4.py --seeds={args.seeds}")
    print(f"wrote {path}")
