"""DQN with the four methods on block stacking (the paper's Table 6 with a deep learner).

Protocol: the symbolic blocks env (rules of section 4.3), N = 3, 50 steps an episode, ε 0.1,
γ 0.9 (the paper's), 10 runs a method, 200 episodes each; the network reads the stack order
(which block sits at each height); A_d is a keyed DangerSet on the state. The network starts
from random weights: with a zero start every standing stack's Q-values stay exactly tied
for long (the rewards are 0 there), and the block env's check fails on ties (``strict_ties``).
Writes the blocks section of docs/results/dqn.md.

    python recipes/dqn_blocks.py [--seeds 10] [--episodes 200] [--out docs/results]
"""

from dataclasses import dataclass

import torch

from rfrl.learners.dqn_results import run_methods, write_section
from rfrl.reproduce.recipe import parse


@dataclass
class Args:
    """Arguments of the DQN block-stacking recipe."""

    seeds: int = 10
    """runs a method"""
    episodes: int = 200
    """episode budget of a run"""
    out: str = "docs/results"
    """where dqn.md goes"""
    lr: float = 3e-3
    """Adam learning rate"""
    hidden: int = 64
    """units of the hidden layer"""
    threads: int = 1
    """torch intra-op threads (small matrices: 1 is fastest)"""


if __name__ == "__main__":
    args = parse(Args, description=__doc__)
    torch.set_num_threads(args.threads)
    # -- the DQN's settings -----------------------------------------------------------------
    options = {"lr": args.lr, "hidden": (args.hidden,), "minibatch": 32, "learning_starts": 200,
               "target_update": 50, "zero_init": False, "features": "stack-order"}
    # -- all four methods, every seed, one batch ----------------------------------------------
    records, wall = run_methods("blocks", seeds=args.seeds, episodes=args.episodes, max_total_steps=None,
                                max_steps=50, gamma=0.9, epsilon=0.1, history_length=3, options=options)
    # -- the table ----------------------------------------------------------------------------
    settings = (f"blocks: N = 3, 50 steps an episode, ε 0.1, γ 0.9, {args.episodes} episodes a run; DQN: stack-order "
                f"features, one hidden layer of {args.hidden}, Adam {args.lr}, minibatch 32 (the newest transition in it), "
                "target copy every 50 updates")
    print(f"wrote {write_section(f'{args.out}/dqn.md', 'blocks', records, settings=settings, wall=wall)}")
