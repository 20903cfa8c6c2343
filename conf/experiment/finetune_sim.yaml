# @package _global_
# Paper Sec. IV-E's fine-tuning step in simulation: a trained checkpoint fine-tuned on 111
# simulated low-light images (the paper's number) of the robot experiment's own 20 test objects
# (as the paper fine-tuned on images of the objects it then grasped; new scenes: seed 1, never
# the trials' scenes), darkened online by the lowlight node (g = 1.5), 10x lower learning rate.
#   python src/train.py experiment=finetune_sim init_from=<run>/checkpoints/<best>.ckpt
# Use the scale= (width) of the checkpoint. data.synthetic.objects=train fine-tunes on unseen
# train-split objects instead (no object of the test set seen in training at all).
defaults:
  - override /data: sim

experiment_name: finetune_sim
require_init: true
optimizer:
  lr: 1.0e-4
trainer:
  max_epochs: 20
data:
  root: ${paths.data_dir}/sim
  synthetic:
    num_images: 111
    seed: 1
    objects: test
    num_objects: 20
  split:
    mode: image
    train_fraction: 0.8
    val_fraction: 0.15
