# `python src/eval.py ckpt_path=<run>/checkpoints/<best>.ckpt`: trainer.test with the evaluation
# writer (vergnet/evaluation.py). The checkpoint's own data, low-light and decode settings, changed
# only by what you pass: lowlight.gamma=1.8, lowlight=g1.2, data.eval_crop=image_center, decode=...;
# another data source (data=jacquard data.root=<folder> split=all) keeps the checkpoint's network
# input and takes the data source and crop window from the command line.
# data_from_checkpoint=false takes the composed data config below as it is.
defaults:
  - data: synthetic
  - modality: rgbd
  - lowlight: g1.5
  - metric: default
  - decode: default
  - trainer: default
  - logger: default
  - paths: default
  - hydra: default
  - scale: cpu
  - _self_
  - optional local: default

task_name: eval
ckpt_path: ???
data_from_checkpoint: true
split: test                 # test | val | train (un-augmented view) | all (every image of the folder)
save_panels: true
num_panels: 4
timing_warmup: 5
timing_repeats: 20
experiment_name: default
tags: []
run_name: eval
overwrite: false            # true: write into a non-empty hydra.run.dir
trainer:
  devices: 1                # one process; trainer=ddp evaluates on several (same metrics.json)
  enable_model_summary: false
