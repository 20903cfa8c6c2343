# The rectangle metric (Jiang et al.): IoU > 0.25 and angle difference < 30 degrees with one ground
# truth (vergnet/metrics/config.py: MetricConfig); the grid of the paper's Fig. 10/11 is always
# computed alongside.
defaults:
  - /schema/metric@_here_
  - _self_
