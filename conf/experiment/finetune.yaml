# @package _global_
# Fine-tune a trained checkpoint on a small dataset of your own (the paper fine-tunes on 111 real
# low-light images), in Cornell format, with a 10x lower learning rate:
#   python src/train.py experiment=finetune init_from=logs/train/latest/checkpoints/best.ckpt \
#       data.root=/data/my_lowlight_grasps lowlight=none              # real low-light frames
#   python src/train.py experiment=finetune init_from=<ckpt> data=synthetic scale=cpu \
#       synthetic_images=111 data.synthetic.seed=1                    # CPU demo: 111 unseen images
# init_from loads the weights only (a new optimiser and schedule) and takes the network and its
# input settings (model, width, modality, input size) from the checkpoint; naming a different one
# on the command line is refused in one line.
defaults:
  - override /data: cornell
  - override /scale: full

experiment_name: finetune
require_init: true          # init_from=<ckpt> is mandatory here
optimizer:
  lr: 1.0e-4
trainer:
  max_epochs: 20
data:
  split:
    mode: image
    train_fraction: 0.8
    val_fraction: 0.15
