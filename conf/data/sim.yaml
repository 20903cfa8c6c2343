# The simulated dataset (vergnet.sim.dataset): pybullet scenes of train-split objects seen by a
# D435-like camera (640x480), in Jacquard's layout, each grasp label kept only if it succeeded as a
# simulated grasp. Generated under ${paths.data_dir}/sim/sim-<hash>/ on first use (cached, keyed
# by its parameters: `data.synthetic.generator: sim` dispatches to
# vergnet.sim.dataset:ensure_sim_dataset) and read by the Jacquard reader. Also by hand:
#   python -m vergnet.sim.dataset --out data/sim --num-scenes 300
defaults:
  - jacquard
  - _self_

format: jacquard
root: ${paths.data_dir}/sim
synthetic:
  generator: sim            # vergnet/data/sources.py -> vergnet.sim.dataset:ensure_sim_dataset
  num_images: ${synthetic_images}   # scenes, one image each (the scale preset's size: cpu 300)
  test_images: 0            # keep 0: a generated test set would come from the same (train) split;
                            # the robot experiment (src/simulate.py, test objects) is the test
  seed: 0
  objects: train            # the object-wise split: test objects are the robot experiment's
  num_objects: null         # default: num_images / 3 objects, ~3 views each
  image_size: null          # [height, width]; default the camera's [480, 640]
  candidates: 12            # simulated grasps per image (kept: the successes)
input_size: 224
crop_size: 224              # a Cornell-like window of the 640x480 frame around the object
train_crop: mask_center     # label-free on both sides (the object mask), as a robot crops
eval_crop: mask_center
depth_source: stereo        # the sensor model's depth, as the simulated robot sees it
split:
  mode: object              # one object folder per object: never on both sides
