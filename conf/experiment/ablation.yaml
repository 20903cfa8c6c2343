# @package _global_
# Paper Table III (B_FE ablation) at g = 1.5: the depth-only baseline, the RGB-D baseline and
# RGB-D + B_FE, each over 3 seeds. "Baseline" is VERGNet without its enhancement loss
# (enhancement=off); B_FE turns it on. One cell runs on its own; -m runs the grid:
#   python src/train.py experiment=ablation                       # one cell: RGB-D + B_FE, seed 1
#   python src/train.py experiment=ablation ablation=depth_baseline seed=2     # another cell
#   python src/train.py -m experiment=ablation                    # 3 rows x 3 seeds = 9 runs
#   python src/train.py -m experiment=ablation seed=1,2,3,4,5     # 5 seeds
#   python src/train.py -m experiment=ablation scale=full data=cornell data.root=/data/cornell
# Every row and seed is tested on the same images, so src/report.py pairs them (exact McNemar).
# On the default synthetic data the test set is a separate generated set of 1,000 images (other
# objects than the 300 training images): a CPU-sized ablation that can see a difference of a few
# points (README "Table III on a CPU").
defaults:
  - /ablation: rgbd_bfe         # the row: ablation=depth_baseline | rgbd_baseline | rgbd_bfe
  - override /model: vergnet
  - override /lowlight: g1.5

experiment_name: ablation
seed: 1
synthetic_test_images: 1000   # read by data=synthetic only
hydra:
  sweeper:
    params:
      ablation: depth_baseline,rgbd_baseline,rgbd_bfe
      seed: 1,2,3
