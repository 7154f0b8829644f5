"""DQN with the four methods on maze-11x11 (the paper's Table 2 with a deep learner).

Protocol: maze-11x11, N = 3, 1000 steps an episode, the paper's ε 0.1 and γ 0.9, 10 runs a
method, a budget of ``--episodes`` episodes or ``--steps`` env steps a run, whichever comes
first; the network reads the one-hot cell (``--features row-col`` for (row, col)); A_d is a
keyed DangerSet on the cell. The DQN settings are ``rfrl.learners.dqn_presets.MAZE_DQN``: a
linear Q-network without biases (on one-hot cells that is a table learned by DQN), plain SGD
with a step of 1/8 of each sampled TD error, minibatches of 8 with the newest transition in
each. Adam, larger steps, or a hidden layer make the early episodes time out
(docs/semantics.md, "The maze network"; ``--optimizer``/``--lr``/``--hidden`` show it).
Writes the maze-11x11 section of docs/results/dqn.md.

    python recipes/dqn_maze.py [--seeds 10] [--steps 30000] [--out docs/results]
"""

from dataclasses import dataclass

import torch

from rfrl.learners.dqn_presets import MAZE_DQN, MAZE_DQN_GAMMA
from rfrl.learners.dqn_results import run_methods, write_section
from rfrl.reproduce.recipe import parse


@dataclass
class Args:
    """Arguments of the DQN maze recipe."""

    seeds: int = 10
    """runs a method"""
    episodes: int = 600
    """episode budget of a run"""
    steps: int = 30_000
    """env-step budget of a run (its budget ends with the episode that reaches it)"""
    features: str = "one-hot"
    """the network's input: one-hot or row-col"""
    out: str = "docs/results"
    """where dqn.md goes"""
    optimizer: str = MAZE_DQN["optimizer"]
    """sgd or adam"""
    lr: float = MAZE_DQN["lr"]
    """learning rate"""
    minibatch: int = MAZE_DQN["minibatch"]
    """transitions a run per update"""
    hidden: int = 0
    """units of a hidden layer (0: a linear Q-network, which on one-hot cells is a table)"""
    bias: bool = False
    """biases in the network (with biases every update moves every state's values)"""
    gamma: float = MAZE_DQN_GAMMA
    """discount"""
    threads: int = 1
    """torch intra-op threads (small matrices: 1 is fastest)"""


if __name__ == "__main__":
    args = parse(Args, description=__doc__)
    torch.set_num_threads(args.threads)
    # -- the DQN's settings (benchmarks/dqn_maze.py uses the same preset) ------------------------
    options = {**MAZE_DQN, "optimizer": args.optimizer, "lr": args.lr, "minibatch": args.minibatch,
               "hidden": (args.hidden,) if args.hidden else (), "bias": args.bias, "features": args.features}
    # -- all four methods, every seed, one batch ----------------------------------------------
    runs = run_methods("maze-11x11", seeds=args.seeds, episodes=args.episodes, max_total_steps=args.steps,
                                max_steps=1000, gamma=args.gamma, epsilon=0.1, history_length=3, options=options)
    # -- the table ----------------------------------------------------------------------------
    network = f"one hidden layer of {args.hidden}" if args.hidden else "a linear network"
    settings = (f"maze-11x11: N = 3, 1000 steps an episode, ε 0.1, γ {args.gamma}, budget {args.episodes} episodes or "
                f"{args.steps} steps a run; DQN: {args.features} features, {network}, "
                f"{'with' if args.bias else 'no'} biases, {args.optimizer.upper() if args.optimizer == 'sgd' else 'Adam'} "
                f"{args.lr} on the squared TD error, minibatch {args.minibatch} (the newest transition in it), "
                "an update every step, target copied every update")
    print(f"wrote {write_section(f'{args.out}/dqn.md', 'maze-11x11', runs, settings=settings)}")
