# wandb Bayesian search over learning rate, loss weights and width (the Optuna search's space),
# maximising validation grasp accuracy, with Hyperband early termination.
#   wandb sweep sweeps/wandb_bayes.yaml && wandb agent <entity>/vergnet/<sweep id>
program: src/train.py
project: vergnet
method: bayes
metric:
  name: val/grasp_acc
  goal: maximize
early_terminate:
  type: hyperband
  min_iter: 3
parameters:
  optimizer.lr:
    distribution: log_uniform_values
    min: 1.0e-4
    max: 1.0e-2
  loss.lam:
    min: 0.5
    max: 2.0
  loss.mu:
    min: 0.1
    max: 2.0
  enhancement.exposure_weight:
    min: 1.0
    max: 20.0
  enhancement.color_weight:
    min: 1.0
    max: 10.0
  enhancement.smoothness_weight:
    distribution: log_uniform_values
    min: 100.0
    max: 3200.0
  width:
    values: [0.25, 0.5, 1.0]
command:
  - ${env}
  - .venv/bin/python
  - ${program}
  - ${args_no_hyphens}
  - logger.wandb.offline=false
  - test=false
  - experiment_name=wandb_bayes
