# Maps -> grasps (vergnet/grasp_maps.py: DecodeConfig holds every default and what it means);
# recorded with every result. GR-ConvNet's current release: min_distance 20, threshold 0.2,
# jaw = opening / 2.
defaults:
  - /schema/decode@_here_
  - _self_
