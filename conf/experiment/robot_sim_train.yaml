# @package _global_
# Training side of the simulated robot experiment (paper Sec. IV-E): VERGNet and GR-ConvNet on the
# simulated dataset (data=sim), low light g = 1.5 as everywhere else.
#   python src/train.py -m experiment=robot_sim_train                 # both models, scale=cpu
#   python src/train.py experiment=robot_sim_train model=grconvnet    # one model
#   python src/train.py -m experiment=robot_sim_train scale=full      # GPU: full width, 50 epochs
# Then: python src/simulate.py -m experiment=robot_sim ckpts.vergnet=<ckpt> ckpts.grconvnet=<ckpt>
defaults:
  - override /data: sim

experiment_name: robot_sim_train
hydra:
  sweeper:
    params:
      model: vergnet,grconvnet
