# @package _global_
# Paper Table I: five models x low-light Cornell at g = 1.2, 1.5, 1.8 (15 cells, RGB-D inputs).
# One cell runs on its own (VERGNet, g = 1.5, seed 1); -m runs the grid:
#   python src/train.py experiment=table1_cornell data.root=/data/cornell            # one cell
#   python src/train.py -m experiment=table1_cornell data.root=/data/cornell         # 15 runs, GPU
#   python src/train.py -m experiment=table1_cornell data.root=/data/cornell seed=1,2,3
#   python src/train.py -m experiment=table1_cornell data=synthetic scale=cpu        # CPU, synthetic
# Then: python src/report.py runs=[logs/train/multiruns/<dir>] out=reports/table1
defaults:
  - override /data: cornell
  - override /scale: full

experiment_name: table1_cornell
seed: 1
hydra:
  sweeper:
    params:
      model: vergnet,grconvnet,grconvnet2,ggcnn2,alexnet
      lowlight: g1.2,g1.5,g1.8
