# `python src/train.py` with no arguments is the default job: VERGNet, RGB-D, synthetic
# Cornell-format data at g = 1.5, sized for a CPU (conf/scale/cpu.yaml). Every group below can be
# swapped on the command line (model=grconvnet modality=depth lowlight=g1.8 enhancement=off ...).
# The data source is chosen by `data=` alone; `scale=` sets sizes only.
defaults:
  - _self_
  - data: synthetic
  - modality: rgbd
  - lowlight: g1.5
  - model: vergnet
  - enhancement: "on"
  - loss: default
  - optimizer: adam
  - scheduler: cosine
  - metric: default
  - decode: default
  - trainer: default
  - callbacks: default
  - logger: default
  - paths: default
  - hydra: default
  - scale: cpu                 # cpu: half-width nets, 112 px, 10 epochs; full: the papers' sizes
  - experiment: null
  - hparams_search: null       # hparams_search=optuna: conf/hparams_search/optuna.yaml
  - debug: null
  - optional local: default  # conf/local/default.yaml, git-ignored machine-specific overrides

task_name: train
# wandb: runs grouped by experiment, tagged so dashboards can compare along every ablation axis.
tags:
  - "model:${model.name}"
  - "modality:${data.modality}"
  - "lowlight:${lowlight.mode}"
  - "gamma:${lowlight.gamma}"
  - "bfe:${enhancement.enabled}"
  - "seed:${seed}"
run_name: "${model.name}-${data.modality}-g${lowlight.gamma}-bfe_${enhancement.enabled}-s${seed}"
seed: 42
width: 1.0                    # network width multiplier (channels 32 x width); scale=cpu sets 0.5
train: true
test: true                    # test the best checkpoint after fitting
evaluate: true                # then write metrics.json, per_image.csv and panels (src/report.py reads them)
eval_split: test              # the split the post-fit evaluation scores (test | val | all)
experiment_name: default      # set by experiment configs; the wandb group; recorded in metrics.json
ckpt_path: null               # resume: ckpt_path=<run>/checkpoints/last.ckpt
init_from: null               # fine-tune: start from these weights (not the optimiser state)
init_strict: true             # false: allow a partial init_from load (reports what was loaded)
overwrite: false              # true: a run may write into a non-empty run directory
optimized_metric: val/grasp_acc
# What the post-fit / eval.py evaluation writes (vergnet/evaluation.py: EvaluationWriter).
evaluation:
  num_panels: 4               # best.png / worst.png rows (0: none)
  timing_warmup: 5            # batch-1 latency: warm-up calls, then
  timing_repeats: 20          #   the median of this many (robust to background load)
  batch_size: null            # null: data.eval_batch_size or data.batch_size
