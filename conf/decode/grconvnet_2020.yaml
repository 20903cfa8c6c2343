# GR-ConvNet's first release (2020), reproducible: peak_local_max(min_distance=10,
# threshold_abs=0.02) (its later release changed both, to 20 and 0.2, and with them the published
# numbers), whose default exclude_border (= min_distance) ignores peaks within 10 px of the edge;
# post_process_output smooths Q (sigma 2), the ANGLE map itself after atan2 (sigma 2) and the
# opening (sigma 1) with skimage.filters.gaussian (edge pixels repeated, kernel to 4 sigma).
defaults:
  - default
  - _self_
min_distance: 10
threshold: 0.02
border: 10
angle_smoothing: angle
blur_edge: nearest
blur_truncate: 4.0
