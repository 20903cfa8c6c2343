# @package _global_
# Paper Fig. 10/11: VERGNet and GR-ConvNet under IoU 0.25/0.30/0.35 x angle 30/25/20 degrees on
# low-light Jacquard at g = 1.2, 1.5, 1.8. Every run's metrics.json carries the whole grid;
# src/report.py draws the heatmaps. One cell runs on its own; -m runs the grid:
#   python src/train.py -m experiment=thresholds data.root=/data/jacquard          # GPU, real data
#   python src/train.py -m experiment=thresholds data=synthetic_jacquard scale=cpu # CPU, synthetic
# A trained checkpoint needs no retraining for another grid:
#   python src/eval.py ckpt_path=... metric.iou_thresholds=[0.25,0.4,0.5]
defaults:
  - override /data: jacquard
  - override /scale: full

experiment_name: thresholds
seed: 1
hydra:
  sweeper:
    params:
      model: vergnet,grconvnet
      lowlight: g1.2,g1.5,g1.8
