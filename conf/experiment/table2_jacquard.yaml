# @package _global_
# Paper Table II: the models x low-light Jacquard at g = 1.2, 1.5, 1.8 (RGB-D inputs, 300 px).
# (The paper has no AlexNet row for Jacquard; it is included here because it costs one line.)
# One cell runs on its own (VERGNet, g = 1.5, seed 1); -m runs the grid:
#   python src/train.py experiment=table2_jacquard data.root=/data/jacquard          # one cell
#   python src/train.py -m experiment=table2_jacquard data.root=/data/jacquard       # GPU, real data
#   python src/train.py -m experiment=table2_jacquard data=synthetic_jacquard scale=cpu   # CPU
defaults:
  - override /data: jacquard
  - override /scale: full

experiment_name: table2_jacquard
seed: 1
hydra:
  sweeper:
    params:
      model: vergnet,grconvnet,grconvnet2,ggcnn2,alexnet
      lowlight: g1.2,g1.5,g1.8
