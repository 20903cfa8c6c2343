# GR-ConvNet's current release, reproducible: as grconvnet_2020 with its later peak picking,
# peak_local_max(min_distance=20, threshold_abs=0.2), and so 20 px of border excluded.
defaults:
  - grconvnet_2020
  - _self_
min_distance: 20
threshold: 0.2
border: 20
