# @package _global_
# experiment=robot_sim at a 2-core CPU's size: 20 test objects x 5 trials, 8 clutter scenes
# (each run a few minutes). Same cells, same grid (-m), same pairing.
defaults:
  - robot_sim

experiment_name: robot_sim_cpu
sim:
  trials_per_object: 5
  clutter_scenes: 8
