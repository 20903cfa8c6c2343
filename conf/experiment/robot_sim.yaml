# @package _global_
# Paper Sec. IV-E in simulation: VERGNet against GR-ConvNet grasping 20 test objects x 10 trials
# under low light (the paper: 94.6 % vs 87.4 % on a UR5), single objects and clutter, and a sweep
# over g. One run is one cell (model_key=vergnet, single, g = 1.5); -m runs the grid:
#   python src/simulate.py experiment=robot_sim ckpts.vergnet=<ckpt> ckpts.grconvnet=<ckpt>
#   python src/simulate.py -m experiment=robot_sim ckpts.vergnet=<ckpt> ckpts.grconvnet=<ckpt>
# Every run uses the same seed: the scenes of trial (object, index) are the same for both models,
# so the cells pair up trial by trial (vergnet.sim.summary.paired_outcomes + exact McNemar).
# The noise (lowlight.noise_std = 0.03) stays fixed while g varies; g = 1.0 is noise alone.
# experiment=robot_sim_cpu: the same at a CPU's size.
experiment_name: robot_sim
model_key: vergnet
ckpts:
  vergnet: null
  grconvnet: null
ckpt_path: ${ckpts.${model_key}}
seed: 0
sim:
  scene: single
  objects: test
  num_objects: 20
  trials_per_object: 10
  clutter_scenes: 20
  workers: 2
lowlight:
  gamma: 1.5
hydra:
  sweeper:
    params:
      model_key: vergnet,grconvnet
      sim.scene: single,clutter
      lowlight.gamma: 1.0,1.2,1.5,1.8
