# @package _global_
# Optuna search (hydra-optuna-sweeper, TPE) maximising validation grasp accuracy over the learning
# rate, the loss weights (lambda, mu, alpha, beta, gamma) and the network width:
#   python src/train.py -m hparams_search=optuna                     # CPU, synthetic (minutes per trial)
#   python src/train.py -m hparams_search=optuna scale=full data=cornell data.root=/data/cornell
# Each trial is one train() call; its return value is `optimized_metric`.
defaults:
  - override /hydra/sweeper: optuna

optimized_metric: val/grasp_acc
# Trials are chosen on validation only: each trial's post-fit evaluation scores the VALIDATION split
# (metrics.json, split=val, with its interval), so the search never sees the test set; evaluate
# the winner on test afterwards (python src/eval.py ckpt_path=<best trial>/checkpoints/...).
eval_split: val
experiment_name: hparams_search

hydra:
  mode: MULTIRUN
  sweeper:
    _target_: hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper
    storage: null              # e.g. sqlite:///optuna.db to resume a study or share it
    study_name: vergnet
    n_jobs: 1
    direction: maximize
    n_trials: 20
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: 1234
      n_startup_trials: 5
    params:
      optimizer.lr: tag(log, interval(1e-4, 1e-2))
      loss.lam: interval(0.5, 2.0)
      loss.mu: interval(0.1, 2.0)
      enhancement.exposure_weight: interval(1.0, 20.0)
      enhancement.color_weight: interval(1.0, 10.0)
      enhancement.smoothness_weight: tag(log, interval(100.0, 3200.0))
      width: choice(0.25, 0.5, 1.0)
