# Figure 7 of the paper: MSR's manual resets against the step limit of an episode, on maze-11x11.
# Figure 7 is Figure 6's grid seen along the other axis: the same 3,500 runs (step limit
# 100..1000 x N = 1..7 x 50 seeds, 300 episodes or 20,000 steps a run). The results store
# keys runs by configuration and seed, so after fig6.yaml this sweep computes nothing (and
# tags the runs `sweep:fig7`). The maze-4x4 half is fig6-maze-4x4.yaml.
#
#   rfrl sweep recipes/sweeps/fig7.yaml
#   wandb sweep recipes/sweeps/fig7.yaml && wandb agent ENTITY/PROJECT/SWEEP_ID
name: fig7
project: rfrl
description: "Figure 7: manual resets against the step limit of an episode (MSR, maze-11x11)"
program: recipes/train_run.py
method: grid
metric:
  name: final/resets
  goal: minimize
command: ["${env}", "${interpreter}", "${program}", "${args}"]
parameters:
  env:
    value: maze-11x11
  method:
    value: msr
  max_steps:
    values: [100, 200, 300, 400, 500, 600, 700, 800, 900, 1000]
  history_length:
    values: [1, 2, 3, 4, 5, 6, 7]
  episodes:
    value: 300
  total_steps:
    value: 20000
  seed:
    distribution: int_uniform
    min: 0
    max: 49
