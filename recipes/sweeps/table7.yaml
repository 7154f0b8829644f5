# Table 7 of the paper: block stacking, manual resets against the recovery limit N and the
# step limit of an episode. The paper varies N = 0..4 at 50 steps and the step limit
# 10/20/50/100 at N = 3; a W&B grid is a product, so this sweep runs the whole grid
# (N x step limit x {msr, rfrl} x 20 seeds = 800 runs), which holds both of the table's
# slices. Budget 200 episodes a run, α 0.2, ε 0.1, γ 0.9: the settings of
# `rfrl reproduce table7`, which shares these runs in the results store.
#
#   rfrl sweep recipes/sweeps/table7.yaml
#   wandb sweep recipes/sweeps/table7.yaml && wandb agent ENTITY/PROJECT/SWEEP_ID
name: table7
project: rfrl
description: "Table 7: block stacking, manual resets against N and the step limit"
program: recipes/train_run.py
method: grid
metric:
  name: final/resets
  goal: minimize
command: ["${env}", "${interpreter}", "${program}", "${args}"]
parameters:
  env:
    value: blocks
  method:
    values: [msr, rfrl]
  history_length:
    values: [0, 1, 2, 3, 4]
  max_steps:
    values: [10, 20, 50, 100]
  alpha:
    value: 0.2
  epsilon:
    value: 0.1
  gamma:
    value: 0.9
  episodes:
    value: 200
  seed:
    distribution: int_uniform
    min: 0
    max: 19
