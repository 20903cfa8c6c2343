# Maps -> grasps (vergnet/decode_config.py: DecodeConfig holds every default and what it means);
# recorded with every result. Peak picking as GR-ConvNet's current release (min_distance 20,
# threshold 0.2, jaw = opening / 2), smoothing our own (cos / sin before atan2, mirrored edges, no
# border excluded); decode=grconvnet / grconvnet_2020 reproduce GR-ConvNet's decoding exactly.
defaults:
  - /schema/decode@_here_
  - _self_
