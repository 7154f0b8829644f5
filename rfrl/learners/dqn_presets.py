"""Named DQN settings that the recipes, benchmarks and tests share."""

from __future__ import annotations

from typing import Any

__all__ = ["BLOCKS_DQN", "JACO_DQN", "MAZE_DQN", "MAZE_DQN_GAMMA", "PRESETS", "expand_preset"]

#: DQN on a maze's one-hot cell (``learner_options`` of :func:`rfrl.experiment.build_batch`):
#: a linear Q-network without biases (a table learned by DQN: no state's update moves another
#: state's values), plain SGD on the squared TD error with ``lr`` 0.5 over minibatches of 8
#: (each sampled transition moves its Q-value by 1/8 of its TD error, so even a minibatch that
#: holds one transition eight times does not overshoot its target), the newest transition in
#: every minibatch, an update every step and the target network copied after each update.
#: ``docs/semantics.md`` ("The maze network") says why each choice matters.
MAZE_DQN: dict[str, Any] = {
    "features": "one-hot",
    "hidden": (),
    "bias": False,
    "optimizer": "sgd",
    "loss_function": "l2",
    "lr": 0.5,
    "minibatch": 8,
    "learning_starts": 100,
    "train_every": 1,
    "target_update": 1,
    "buffer_size": 100_000,
}

#: The discount of the maze DQN runs: the paper's (and the tabular runs') 0.9.
MAZE_DQN_GAMMA = 0.9

#: DQN on block stacking's stack order (``recipes/dqn_blocks.py``): one hidden layer of 64,
#: Adam 3e-3, minibatches of 32 with the newest transition, a target copy every 50 updates,
#: random initial weights (with a zero start every standing stack's Q-values stay tied, and the
#: block env's check fails on ties).
BLOCKS_DQN: dict[str, Any] = {
    "features": "stack-order",
    "hidden": (64,),
    "lr": 3e-3,
    "minibatch": 32,
    "learning_starts": 200,
    "target_update": 50,
    "zero_init": False,
}

#: :data:`BLOCKS_DQN` on the JACO arm's continuous observations: the four blocks' poses in,
#: A_d keyed on the poses on a 0.02 grid (the block centres' heights 0.025 + 0.05 h then lie a
#: quarter cell from a border; 0.01 would put them on one).
JACO_DQN: dict[str, Any] = {**BLOCKS_DQN, "features": "poses", "danger_key": "block_poses", "resolution": 0.02}

#: Presets by name: ``learner_options={"preset": "maze", ...}`` (or ``rfrl train ... --learner dqn
#: --learner-options '{"preset": "maze"}'``) starts from these options; keys given beside it win.
PRESETS: dict[str, dict[str, Any]] = {"maze": MAZE_DQN, "blocks": BLOCKS_DQN, "jaco": JACO_DQN}


def expand_preset(options: dict[str, Any]) -> dict[str, Any]:
    """``options`` with its ``"preset"`` entry (if any) replaced by that preset's options
    (the other entries override the preset's)."""
    options = dict(options)
    name = options.pop("preset", None)
    if name is None:
        return options
    if name not in PRESETS:
        raise ValueError(f"unknown DQN preset {name!r}: choose from {', '.join(sorted(PRESETS))}")
    return {**PRESETS[name], **options}
