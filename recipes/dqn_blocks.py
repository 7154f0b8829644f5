"""DQN with the four methods on block stacking (the paper's Table 6 with a deep learner).

Protocol: the symbolic blocks env (rules of section 4.3), N = 3, 50 steps an episode, ε 0.1,
γ 0.9 (the paper's), 10 runs a method, 200 episodes each; the network reads the stack order
(which block sits at each height); A_d is a keyed DangerSet on the state. The network starts
from random weights: with a zero start every standing stack's Q-values stay exactly tied
for long (the rewards are 0 there), and the block env's check fails on ties (``strict_ties``).
Writes the blocks section of docs/results/dqn.md.

``--env jaco-blocks`` runs the same protocol on the PyBullet JACO arm (fast mode, needs
``rfrl[sim]``) with continuous observations: the network reads the four blocks' poses
(``[4, 7]`` positions and quaternions, flattened) and A_d is keyed on the poses, discretised
on a grid of ``--resolution`` metres (docs/semantics.md, "The keyed DangerSet"). The
convergence check evaluates the network on the poses of every stack
(``JacoBlocksEnv.state_observations``).

    python recipes/dqn_blocks.py [--seeds 10] [--episodes 200] [--out docs/results]
    python recipes/dqn_blocks.py --env jaco-blocks
"""

from dataclasses import dataclass

import torch

from rfrl.learners.dqn_presets import BLOCKS_DQN, JACO_DQN
from rfrl.learners.dqn_results import run_methods, write_section
from rfrl.reproduce.recipe import parse


@dataclass
class Args:
    """Arguments of the DQN block-stacking recipe."""

    env: str = "blocks"
    """blocks (the symbolic task) or jaco-blocks (the PyBullet arm, pose observations)"""
    seeds: int = 10
    """runs a method"""
    episodes: int = 200
    """episode budget of a run"""
    out: str = "docs/results"
    """where dqn.md goes"""
    lr: float = BLOCKS_DQN["lr"]
    """Adam learning rate"""
    hidden: int = BLOCKS_DQN["hidden"][0]
    """units of the hidden layer"""
    resolution: float = JACO_DQN["resolution"]
    """jaco-blocks: the grid side (metres, and quaternion units) of the pose keys of A_d"""
    threads: int = 1
    """torch intra-op threads (small matrices: 1 is fastest)"""


if __name__ == "__main__":
    args = parse(Args, description=__doc__)
    torch.set_num_threads(args.threads)
    # -- the DQN's settings (rfrl.learners.dqn_presets: "blocks", and "jaco" with the poses) ----------
    if args.env not in ("blocks", "jaco-blocks"):
        raise SystemExit(f"--env must be blocks or jaco-blocks, got {args.env!r}")
    preset = BLOCKS_DQN if args.env == "blocks" else {**JACO_DQN, "resolution": args.resolution}
    options = {**preset, "lr": args.lr, "hidden": (args.hidden,)}
    # -- all four methods, every seed, one batch ----------------------------------------------
    runs = run_methods(args.env, seeds=args.seeds, episodes=args.episodes, max_total_steps=None,
                                max_steps=50, gamma=0.9, epsilon=0.1, history_length=3, options=options)
    # -- the table ----------------------------------------------------------------------------
    inputs = ("stack-order features" if args.env == "blocks" else
              f"the blocks' poses as features (28 floats), A_d keyed on the poses on a {args.resolution} grid, "
              "fast mode")
    settings = (f"{args.env}: N = 3, 50 steps an episode, ε 0.1, γ 0.9, {args.episodes} episodes a run; DQN: {inputs}, "
                f"one hidden layer of {args.hidden}, Adam {args.lr}, minibatch 32 (the newest transition in it), "
                "target copy every 50 updates")
    print(f"wrote {write_section(f'{args.out}/dqn.md', args.env, runs, settings=settings)}")
