# @package _global_
# Overfit 2 fixed batches: the GRASP loss (train/grasp) must fall towards 0 if the pipeline is
# sound; OverfitCheck logs it and warns when it fell less than 10x. The total loss levels off: the
# enhancement losses have a floor (around 30 with VERGNet + B_FE), so do not read that one.
defaults:
  - override /logger: csv
task_name: debug
trainer:
  max_epochs: 60
  overfit_batches: 2
  check_val_every_n_epoch: 10
data:
  augment:
    rotate90: false
    zoom: [1.0, 1.0]
callbacks:
  overfit_check:
    _target_: vergnet.runs.OverfitCheck
    min_reduction: 10.0
