# Figure 6 of the paper: MSR's manual resets against the recovery limit N, on maze-4x4.
# N = 1..7 x step limit 100..1000 (step 100) x 50 seeds = 3,500 runs, budget 150 episodes or
# 10,000 steps a run (the budget of `rfrl reproduce fig6`, which shares these runs in the store).
#
#   rfrl sweep recipes/sweeps/fig6-maze-4x4.yaml                 # here, batched, resumable, W&B offline
#   rfrl sweep recipes/sweeps/fig6-maze-4x4.yaml --backend ray --address auto
#   wandb sweep recipes/sweeps/fig6-maze-4x4.yaml && wandb agent ENTITY/PROJECT/SWEEP_ID
#
# Seeds are a `seed` parameter like any other (int_uniform in a grid = every seed, both ends
# included). The maze-11x11 half of the figure is fig6.yaml.
name: fig6-maze-4x4
project: rfrl
description: "Figure 6: manual resets against the recovery limit N (MSR, maze-4x4)"
program: recipes/train_run.py
method: grid
metric:
  name: final/resets
  goal: minimize
command: ["${env}", "${interpreter}", "${program}", "${args}"]
parameters:
  env:
    value: maze-4x4
  method:
    value: msr
  history_length:
    values: [1, 2, 3, 4, 5, 6, 7]
  max_steps:
    values: [100, 200, 300, 400, 500, 600, 700, 800, 900, 1000]
  episodes:
    value: 150
  total_steps:
    value: 10000
  seed:
    distribution: int_uniform
    min: 0
    max: 49
